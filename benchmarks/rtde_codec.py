"""RTDE codec throughput: encode + decode of ur_rtde's 58-variable default data package.

Compares the codec (one precompiled struct per recipe, a generated single-call pack, an
itemgetter regroup) with a straightforward baseline measured in the same run: one
``struct.pack`` / ``struct.unpack`` per field. Prints packages per second and the ratio.
"""

from __future__ import annotations

import argparse
import struct
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from benchmarks.common import machine, table  # noqa: E402
from plc_runtime.image import OutputImage, SafetyMode, Zone  # noqa: E402
from plc_runtime.rtde import codec, variables  # noqa: E402
from plc_runtime.rtde.controller import ControllerState, CycleView, RobotSample  # noqa: E402

# ur_rtde 1.6.5 RTDEReceiveInterface default recipe for controller 5.15 (docs/rtde.md)
DEFAULT_RECIPE = (
    "timestamp,target_q,target_qd,target_qdd,target_current,target_moment,actual_q,actual_qd,actual_current,"
    "joint_control_output,actual_TCP_pose,actual_TCP_speed,actual_TCP_force,target_TCP_pose,target_TCP_speed,"
    "actual_digital_input_bits,joint_temperatures,actual_execution_time,robot_mode,joint_mode,safety_mode,"
    "actual_tool_accelerometer,speed_scaling,target_speed_fraction,actual_momentum,actual_main_voltage,"
    "actual_robot_voltage,actual_robot_current,actual_joint_voltage,actual_digital_output_bits,runtime_state,"
    "standard_analog_input0,standard_analog_input1,standard_analog_output0,standard_analog_output1,"
    "robot_status_bits,safety_status_bits,ft_raw_wrench,payload,payload_cog,payload_inertia,output_int_register_2,"
    + ",".join(f"output_int_register_{i}" for i in range(12, 20))
    + ","
    + ",".join(f"output_double_register_{i}" for i in range(12, 20))
).split(",")


def baseline_codec(types: list[str]) -> tuple[Callable[[list[Any]], bytes], Callable[[bytes], list[Any]]]:
    """One struct per field, packed and unpacked one by one: what a first implementation does."""
    fields = [struct.Struct(">" + variables.TYPE_FORMATS[t]) for t in types]
    vector = [t in variables.TYPE_LENGTHS for t in types]

    def encode(values: list[Any]) -> bytes:
        out = b"\x01"
        for field_struct, is_vector, value in zip(fields, vector, values, strict=True):
            out += field_struct.pack(*value) if is_vector else field_struct.pack(value)
        return struct.pack(">HB", len(out) + 3, ord("U")) + out

    def decode(package: bytes) -> list[Any]:
        offset, values = 4, []
        for field_struct, is_vector in zip(fields, vector, strict=True):
            item = field_struct.unpack_from(package, offset)
            values.append(item if is_vector else item[0])
            offset += field_struct.size
        return values

    return encode, decode


def rate(function: Callable[[], object], duration_s: float) -> float:
    count, start = 0, time.perf_counter()
    while True:
        for _ in range(1000):
            function()
        count += 1000
        elapsed = time.perf_counter() - start
        if elapsed >= duration_s:
            return count / elapsed


def best_rates(
    functions: dict[str, Callable[[], object]], duration_s: float, rounds: int = 5
) -> dict[str, float]:
    """Each function measured in turn, ``rounds`` times: the best round of each (timeit's advice on a
    shared machine, where other load only ever slows a round down)."""
    best = dict.fromkeys(functions, 0.0)
    for _ in range(rounds):
        for name, function in functions.items():
            best[name] = max(best[name], rate(function, duration_s / rounds))
    return best


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--duration",
        type=float,
        default=10.0,
        help="seconds per measurement, split over 5 rounds (default 10)",
    )
    args = parser.parse_args()
    types = [variables.output_type(n) or "" for n in DEFAULT_RECIPE]
    recipe = codec.Recipe.of(DEFAULT_RECIPE, types)
    controller = ControllerState()
    image = OutputImage(0, 0.0, 1.0, False, -1, SafetyMode.NORMAL, (Zone.NORMAL, Zone.NORMAL), 0)
    view = CycleView(image, 42.0, RobotSample(), 0)
    getters = controller.getters(DEFAULT_RECIPE)
    values = controller.values(getters, view)
    package = codec.encode_data(recipe, 2, values)
    base_encode, base_decode = baseline_codec(types)
    assert base_encode(values) == package and tuple(base_decode(package)) == recipe.unpack(package, 4)

    def ours() -> object:
        return recipe.unpack(codec.encode_data(recipe, 2, values), 4)

    def baseline() -> object:
        return base_decode(base_encode(values))

    def build_and_encode() -> object:
        return codec.encode_data(recipe, 2, controller.values(getters, view))

    rates = best_rates(
        {
            "ours": ours,
            "baseline": baseline,
            "encode": lambda: codec.encode_data(recipe, 2, values),
            "decode": lambda: recipe.unpack(package, 4),
            "build": build_and_encode,
        },
        args.duration,
    )
    ours_rate, base_rate, encode_rate, decode_rate, build_rate = rates.values()
    print(f"machine: {machine()}")
    print(f"recipe: ur_rtde 5.15 default, {len(DEFAULT_RECIPE)} variables, {len(package)} bytes per package")
    print(
        table(
            ["what", "packages/s", "us/package", "vs baseline"],
            [
                ["baseline: per-field struct pack + unpack", round(base_rate), 1e6 / base_rate, "1.0x"],
                [
                    "codec: encode + decode",
                    round(ours_rate),
                    1e6 / ours_rate,
                    f"{ours_rate / base_rate:.1f}x",
                ],
                ["codec: encode only", round(encode_rate), 1e6 / encode_rate, "-"],
                ["codec: decode only", round(decode_rate), 1e6 / decode_rate, "-"],
                [
                    "server: 58 getters + encode (one cycle, one recipe)",
                    round(build_rate),
                    1e6 / build_rate,
                    "-",
                ],
            ],
        )
    )
    print(f"target >= 100000 packages/s encode + decode: {'met' if ours_rate >= 100_000 else 'MISSED'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
