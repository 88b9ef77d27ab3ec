"""The emulated controller: a value of the exact type for every name, inputs with masks honoured."""

from __future__ import annotations

import math
import re
import struct

import pytest

from plc_runtime.image import SafetyMode
from plc_runtime.rtde import registers, variables
from plc_runtime.rtde.controller import CONSTANTS, ControllerState, CycleView, RobotSample
from tests.conftest import ROOT
from tests.rtde.support import image

RANGES = {
    "UINT8": (0, 255),
    "UINT32": (0, 2**32 - 1),
    "UINT64": (0, 2**64 - 1),
    "INT32": (-(2**31), 2**31 - 1),
}


def view(**kwargs: object) -> CycleView:
    return CycleView(image(**kwargs), 42.5, RobotSample(), 250)  # type: ignore[arg-type]


def read(controller: ControllerState, *names: str) -> list[object]:
    return controller.values(controller.getters(names), view())


def _check_type(type_name: str, value: object) -> None:
    if type_name == "BOOL":
        assert isinstance(value, bool)
    elif type_name == "DOUBLE":
        assert isinstance(value, float)
    elif type_name in RANGES:
        low, high = RANGES[type_name]
        assert isinstance(value, int) and not isinstance(value, bool) and low <= value <= high
    else:
        assert isinstance(value, tuple) and len(value) == variables.TYPE_LENGTHS[type_name]
        element = "DOUBLE" if type_name.endswith("D") else ("UINT32" if "UINT" in type_name else "INT32")
        for item in value:
            _check_type(element, item)
    struct.pack(">" + variables.TYPE_FORMATS[type_name], *(value if isinstance(value, tuple) else (value,)))


def test_every_readable_name_of_the_catalogue_gets_a_value_of_its_exact_type() -> None:
    controller = ControllerState()
    readable = [v for v in variables.catalogue().values() if v.readable]
    assert len(readable) == 244 + 162  # rtde_variables.csv: outputs and input read-backs
    for variable, value in zip(readable, read(controller, *(v.name for v in readable)), strict=True):
        _check_type(variable.type, value)


def test_the_catalogue_is_the_reference_table() -> None:
    reference = ROOT.parent / "shared" / "reference" / "rtde_variables.csv"
    if not reference.exists():
        pytest.skip("the steering repository's shared/ is not beside this checkout")
    ours = (ROOT / "plc_runtime" / "rtde" / "variables.csv").read_text()
    assert sorted(ours.splitlines()) == sorted(reference.read_text().splitlines())


def test_every_constant_is_listed_in_docs_rtde_md() -> None:
    text = (ROOT / "docs" / "rtde.md").read_text()
    for name in CONSTANTS:
        assert re.search(rf"`{name}`", text), f"docs/rtde.md does not list the constant {name}"


def test_live_values_come_from_the_image_the_inputs_and_the_cycle() -> None:
    controller = ControllerState()
    names = (
        "timestamp",
        "control_step",
        "speed_scaling",
        "safety_mode",
        "safety_status_bits",
        registers.OUT_SAFE_FRACTION,
        registers.OUT_STOP,
        "target_speed_fraction",
    )
    stopped = view(fraction=0.0, mode=SafetyMode.SAFEGUARD_STOP)
    values = controller.values(controller.getters(names), stopped)
    assert values == [42.5, 250, 0.0, 5, (1 << 4) | (1 << 10), 0.0, True, 1.0]


def test_speed_slider_needs_mask_1_and_refuses_nan_and_inf_and_clamps_the_rest() -> None:
    controller = ControllerState()
    names = ("speed_slider_mask", "speed_slider_fraction")
    assert controller.apply(names, (0, 0.3)) == [] and controller.inputs.speed_slider == 1.0
    assert controller.apply(names, (1, 0.3)) == [] and controller.inputs.speed_slider == 0.3
    for bad in (math.nan, math.inf, -math.inf):
        (notice,) = controller.apply(names, (1, bad))
        assert "speed_slider_fraction: must be finite" in notice and controller.inputs.speed_slider == 0.3
    assert "clamped" in controller.apply(names, (1, 7.0))[0] and controller.inputs.speed_slider == 1.0
    assert "clamped" in controller.apply(names, (1, -1.0))[0] and controller.inputs.speed_slider == 0.0
    assert read(controller, "target_speed_fraction") == [0.0]


def test_digital_outputs_change_only_the_masked_bits() -> None:
    controller = ControllerState()
    controller.apply(("standard_digital_output_mask", "standard_digital_output"), (0b0110, 0b1111))
    controller.apply(("configurable_digital_output_mask", "configurable_digital_output"), (0x02, 0xFF))
    controller.apply(("tool_digital_output_mask", "tool_digital_output"), (0xFF, 0b10))
    controller.apply(("standard_digital_output_mask", "standard_digital_output"), (0b0010, 0b0000))
    bits, configurable = read(
        controller, "actual_digital_output_bits", "actual_configurable_digital_output_bits"
    )
    assert bits == 0b0100 | 0x02 << 8 | 0b10 << 16
    assert configurable == 0x02


def test_analog_outputs_honour_the_mask_so_garbage_in_the_other_channel_is_ignored() -> None:
    controller = ControllerState()
    names = (
        "standard_analog_output_mask",
        "standard_analog_output_type",
        "standard_analog_output_0",
        "standard_analog_output_1",
    )
    assert controller.apply(names, (0b10, 0b10, 6.9e-310, 0.25)) == []  # as ur_rtde sends it
    assert read(controller, "standard_analog_output0", "standard_analog_output1", "analog_io_types") == [
        0.0,
        0.25,
        0b1000,
    ]
    notices = controller.apply(names, (0b11, 0b00, math.nan, 2.0))
    assert len(notices) == 2
    assert read(controller, "standard_analog_output0", "standard_analog_output1", "analog_io_types") == [
        0.0,
        1.0,
        0,
    ]


def test_registers_read_back_at_once_and_the_scan_gets_a_new_inputs_object() -> None:
    controller = ControllerState()
    before = controller.scan_inputs
    controller.apply(
        (
            "input_int_register_24",
            "input_double_register_24",
            "input_bit_register_64",
            "input_bit_register_100",
        ),
        (5, 0.5, True, True),
    )
    after = controller.scan_inputs
    assert (
        after is not before and before.heartbeat == 0 and before.reset_edges == 0
    )  # replaced, never mutated
    assert (after.heartbeat, after.q_rad[0], after.reset, after.reset_edges) == (5, 0.5, True, 1)
    assert read(
        controller,
        "input_int_register_24",
        "input_double_register_24",
        "input_bit_register_100",
        "input_bit_registers0_to_31",
    ) == [5, 0.5, True, 0]
    controller.apply(("input_bit_register_64",), (False,))
    controller.apply(("input_bit_register_64",), (True,))
    assert controller.scan_inputs.reset_edges == 2  # a pulse shorter than a scan is still counted
    controller.apply(("input_bit_registers32_to_63",), (0x80000001,))
    assert read(controller, "input_bit_registers32_to_63") == [0x80000001]


def test_external_force_torque_becomes_the_tcp_force_and_non_finite_is_refused() -> None:
    controller = ControllerState()
    controller.apply(("external_force_torque",), ((3.0, 4.0, 0.0, 0.1, 0.2, 0.3),))
    assert read(controller, "actual_TCP_force", "tcp_force_scalar") == [(3.0, 4.0, 0.0, 0.1, 0.2, 0.3), 5.0]
    assert controller.apply(("external_force_torque",), ((math.nan,) * 6,))
    assert read(controller, "tcp_force_scalar") == [5.0]
