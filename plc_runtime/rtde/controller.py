"""The emulated controller's state: what clients wrote, and the value of every readable variable.

Owns the input side (registers, speed slider, digital and analog outputs, masks honoured) and
the output side (one getter per catalogue name, reading the latest scan's OutputImage, the
robot mirror and the inputs). A data package is built from one ``CycleView``: one image, one
uptime, one robot sample, so every field of a package comes from the same snapshot.

It is transport-free: the asyncio server and the lockstep simulation both drive it. The scan
reads ``scan_inputs``, an immutable object replaced (never mutated) after every input package.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from plc_runtime.image import OutputImage, SafetyMode
from plc_runtime.rtde import registers as reg
from plc_runtime.rtde import variables

UPTIME_ORIGIN_S = 42.0  # above 40 s so URCL's boot check passes at once (rtde.md P15)
HOME_Q = (0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0)
HOME_TCP_POSE = (-0.4869, -0.1091, 0.4319, -2.2214, -2.2214, 0.0)  # UR5 tool0 at HOME_Q, UR base frame
HOME_ELBOW = (0.0, 0.0, 0.5142)  # UR5 elbow joint at HOME_Q: d1 + |a2| straight above the base

# Plausible constants for quantities the runtime does not model: a UR5 standing at HOME_Q,
# powered, with a 1 kg tool. docs/rtde.md lists every one; every other readable name the
# runtime has no live value for gets its type's zero (no acceleration, no wrench, no encoder).
CONSTANTS: dict[str, Any] = {
    "robot_mode": 7,  # RUNNING
    "joint_mode": (253,) * 6,  # JOINT_RUNNING_MODE
    "tool_mode": 253,
    "joint_temperatures": (32.0, 33.5, 33.0, 35.0, 35.5, 36.0),
    "target_current": (0.0, -1.4, -1.4, -0.1, 0.0, 0.0),  # holding the arm against gravity
    "actual_current": (0.0, -1.4, -1.4, -0.1, 0.0, 0.0),
    "joint_control_output": (0.0, -1.4, -1.4, -0.1, 0.0, 0.0),
    "actual_current_window": (0.5,) * 6,
    "target_moment": (0.0, -18.0, -17.5, -0.5, 0.0, 0.0),
    "actual_current_as_torque": (0.0, -18.0, -17.5, -0.5, 0.0, 0.0),
    "actual_main_voltage": 48.0,
    "actual_robot_voltage": 48.0,
    "actual_robot_current": 0.9,
    "actual_joint_voltage": (47.8,) * 6,
    "actual_execution_time": 0.3,
    "target_execution_time": 0.3,
    "actual_tool_accelerometer": (0.0, 0.0, 9.81),
    "target_gravity": (0.0, 0.0, -9.82),
    "tool_temperature": 31.0,
    "tool_output_voltage": 24,
    "io_current": 0.2,
    "payload": 1.0,
    "payload_cog": (0.0, 0.0, 0.05),
    "payload_inertia": (0.001, 0.001, 0.001, 0.0, 0.0, 0.0),
}


def safety_status_bits(mode: SafetyMode) -> int:
    """UR safety_status_bits consistent with safety_mode (rtde.md 7.5)."""
    value = int(mode)
    bits = 0
    if 1 <= value <= 7:
        bits |= 1 << (value - 1)
    elif value in (8, 9):
        bits |= 1 << value
    if bits & ((1 << 5) | (1 << 6)):
        bits |= 1 << 7
    if mode not in (SafetyMode.NORMAL, SafetyMode.REDUCED):
        bits |= 1 << 10
    return bits


@dataclass(frozen=True, slots=True)
class RtdeInputs:
    """What the scan takes from RTDE at the start of each scan (replaced whole, never mutated)."""

    reset: bool = False
    reset_edges: int = 0
    stop_request: bool = False
    heartbeat: int = 0
    heartbeat_changes: int = 0
    target_quadrant: int = 0
    robot_status: int = 0
    q_rad: tuple[float, ...] = (0.0,) * 6
    qd_rad_s: tuple[float, ...] = (0.0,) * 6
    lyapunov_v: float = 0.0
    lyapunov_v_seed: float = 0.0
    command_source: str = "rtde"  # who last changed Reset or the stop request: "rtde" or "hmi"


@dataclass(frozen=True, slots=True)
class RobotSample:
    """The robot as the controller reports it: joints, TCP and elbow, all from one sample."""

    q: tuple[float, ...] = HOME_Q
    qd: tuple[float, ...] = (0.0,) * 6
    tcp_pose: tuple[float, ...] = HOME_TCP_POSE
    tcp_speed: tuple[float, ...] = (0.0,) * 6
    running: bool = False
    elbow_position: tuple[float, ...] = HOME_ELBOW
    elbow_velocity: tuple[float, ...] = (0.0,) * 3


@dataclass(slots=True)
class CycleView:
    """Everything one data package is built from: one image, one uptime, one robot sample."""

    image: OutputImage
    uptime_s: float
    robot: RobotSample
    cycle: int = 0  # controller cycles since start: control_step


@dataclass
class InputState:
    """What clients wrote, as the controller keeps it (inputs keep their last value)."""

    int_registers: list[int] = field(default_factory=lambda: [0] * 48)
    double_registers: list[float] = field(default_factory=lambda: [0.0] * 48)
    bit_registers: int = 0  # bits 0..127
    speed_slider: float = 1.0
    standard_digital: int = 0
    configurable_digital: int = 0
    tool_digital: int = 0
    analog_output: list[float] = field(default_factory=lambda: [0.0, 0.0])
    analog_output_type: int = 0  # bit i: output i is 0 = current (mA), 1 = voltage (V)
    external_force_torque: tuple[float, ...] = (0.0,) * 6


Getter = Callable[[CycleView], Any]


def _constant(value: Any) -> Getter:
    return lambda view: value


def _item(values: list[Any], index: int) -> Getter:
    return lambda view: values[index]


def _bit(state: InputState, index: int) -> Getter:
    return lambda view: bool(state.bit_registers >> index & 1)


_DIGITAL_OUTPUTS = (
    ("standard_digital_output", "standard_digital", 0xFF),
    ("configurable_digital_output", "configurable_digital", 0xFF),
    ("tool_digital_output", "tool_digital", 0b11),
)


class ControllerState:
    """Input registers and outputs of the emulated controller, shared by all connections."""

    def __init__(self, constants: Mapping[str, Any] | None = None) -> None:
        # the catalogue's constants, with the cell's own where it has them (tcp_offset, payload)
        self.constants = {**CONSTANTS, **(constants or {})}
        self.inputs = InputState()
        self.scan_inputs = RtdeInputs()
        self.robot = RobotSample()
        self._getters: dict[str, Getter] = self._build_getters()
        # told every new RtdeInputs (the daemon copies them into the scan process's shared memory)
        self.on_inputs: Callable[[RtdeInputs], None] | None = None

    # -- input side -------------------------------------------------------------------------
    def apply(
        self, names: Sequence[str], values: Sequence[Any], source: str = "rtde", operator: bool = True
    ) -> list[str]:
        """Apply one input data package (masks honoured); return notices for refused values.

        ``source`` names who wrote it ("rtde", or "hmi" for the HMI's buttons): the journal's
        command lines carry it.

        A refused value (NaN / inf where a number is needed) leaves its output unchanged; the
        rest of the package still applies. The stop request (``input_bit_register_65``) is a
        latch shared by every connection: TRUE from anyone sets it, FALSE clears it only from
        a writer with the operator role (``operator``), and a Reset edge clears it.
        """
        notices: list[str] = []
        state = self.inputs
        by_name = dict(zip(names, values, strict=True))
        if by_name.get("speed_slider_mask") == 1 and "speed_slider_fraction" in by_name:
            fraction = by_name["speed_slider_fraction"]
            if not math.isfinite(fraction):
                notices.append(f"speed_slider_fraction: must be finite, got {fraction!r}; slider unchanged")
            else:
                if not 0.0 <= fraction <= 1.0:
                    notices.append(f"speed_slider_fraction: must be in [0, 1], got {fraction!r}; clamped")
                state.speed_slider = min(1.0, max(0.0, fraction))
        for prefix, attribute, width in _DIGITAL_OUTPUTS:
            if prefix + "_mask" in by_name and prefix in by_name:
                mask = by_name[prefix + "_mask"] & width
                old = getattr(state, attribute)
                setattr(state, attribute, (old & ~mask) | (by_name[prefix] & mask))
        analog_mask = by_name.get("standard_analog_output_mask", 0) & 0b11
        for channel in (0, 1):
            bit = 1 << channel
            if not analog_mask & bit:
                continue  # ur_rtde sends garbage in the channel it does not select
            if "standard_analog_output_type" in by_name:
                kinds = by_name["standard_analog_output_type"]
                state.analog_output_type = (state.analog_output_type & ~bit) | (kinds & bit)
            key = f"standard_analog_output_{channel}"
            if key in by_name:
                value = by_name[key]
                if math.isfinite(value):
                    if not 0.0 <= value <= 1.0:
                        notices.append(f"{key}: must be a ratio in [0, 1], got {value!r}; clamped")
                    state.analog_output[channel] = min(1.0, max(0.0, value))
                else:
                    notices.append(f"{key}: must be finite, got {value!r}; output unchanged")
        if "external_force_torque" in by_name:
            wrench = tuple(by_name["external_force_torque"])
            if all(math.isfinite(v) for v in wrench):
                state.external_force_torque = wrench
            else:
                notices.append(f"external_force_torque: must be finite, got {wrench!r}; unchanged")
        registers_touched = False
        for name, value in by_name.items():
            if name.startswith("input_int_register_"):
                state.int_registers[int(name[19:])] = value
                registers_touched = True
            elif name.startswith("input_double_register_"):
                state.double_registers[int(name[22:])] = value
                registers_touched = True
            elif name == reg.IN_STOP_REQUEST:
                if value or operator:
                    stop_bit = 1 << 65
                    bits = state.bit_registers
                    state.bit_registers = (bits | stop_bit) if value else (bits & ~stop_bit)
                elif state.bit_registers >> 65 & 1:  # an observer's FALSE withdraws nothing
                    notices.append(f"{name}: FALSE needs the operator role; the stop stays requested")
                registers_touched = True
            elif name.startswith("input_bit_register_"):
                bit = 1 << int(name[19:])
                state.bit_registers = (state.bit_registers | bit) if value else (state.bit_registers & ~bit)
                registers_touched = True
            elif name == "input_bit_registers0_to_31":
                state.bit_registers = (state.bit_registers & ~0xFFFFFFFF) | value
            elif name == "input_bit_registers32_to_63":
                state.bit_registers = (state.bit_registers & ~(0xFFFFFFFF << 32)) | (value << 32)
        if registers_touched:
            self._publish_scan_inputs(source)
        return notices

    def _publish_scan_inputs(self, source: str = "rtde") -> None:
        state, previous = self.inputs, self.scan_inputs
        bits = state.bit_registers
        reset = bool(bits >> 64 & 1)
        if reset and not previous.reset:  # a Reset edge also releases the stop request
            state.bit_registers = bits = bits & ~(1 << 65)
        heartbeat = state.int_registers[24]
        doubles = state.double_registers
        self.scan_inputs = inputs = RtdeInputs(
            reset=reset,
            reset_edges=previous.reset_edges + (1 if reset and not previous.reset else 0),
            stop_request=bool(bits >> 65 & 1),
            heartbeat=heartbeat,
            heartbeat_changes=previous.heartbeat_changes + (1 if heartbeat != previous.heartbeat else 0),
            target_quadrant=state.int_registers[25],
            robot_status=state.int_registers[26],
            q_rad=tuple(doubles[24:30]),
            qd_rad_s=tuple(doubles[30:36]),
            lyapunov_v=doubles[36],
            lyapunov_v_seed=doubles[37],
            # the source sticks until the operator bits change again (a heartbeat does not take it)
            command_source=source
            if (reset, bool(bits >> 65 & 1)) != (previous.reset, previous.stop_request)
            else previous.command_source,
        )
        if self.on_inputs is not None:
            self.on_inputs(inputs)

    # -- output side ------------------------------------------------------------------------
    def getters(self, names: Sequence[str]) -> list[Getter]:
        """One getter per name (every readable catalogue name has one)."""
        return [self._getters[name] for name in names]

    def values(self, getters: Sequence[Getter], view: CycleView) -> list[Any]:
        """The values of one data package, all from ``view``."""
        return [get(view) for get in getters]

    def _build_getters(self) -> dict[str, Getter]:
        state = self.inputs
        g: dict[str, Getter] = {}
        for name, variable in variables.catalogue().items():
            if not variable.readable:
                continue
            constants = self.constants
            constant = constants[name] if name in constants else variables.zero_value(variable.type)
            g[name] = _constant(constant)
        power_w = self.constants["actual_robot_voltage"] * self.constants["actual_robot_current"]
        g["timestamp"] = lambda v: v.uptime_s
        g["control_step"] = lambda v: v.cycle
        g["speed_scaling"] = lambda v: v.image.safe_fraction
        g["target_speed_fraction"] = lambda v: state.speed_slider
        g["safety_mode"] = lambda v: int(v.image.safety_mode)
        g["safety_status"] = lambda v: int(v.image.safety_mode)
        g["safety_status_bits"] = lambda v: safety_status_bits(v.image.safety_mode)
        g["runtime_state"] = lambda v: 2 if v.robot.running else 1
        g["robot_status_bits"] = lambda v: 0b11 if v.robot.running else 0b01
        g["actual_q"] = g["target_q"] = lambda v: v.robot.q
        g["actual_qd"] = g["target_qd"] = lambda v: v.robot.qd
        g["actual_TCP_pose"] = g["target_TCP_pose"] = lambda v: v.robot.tcp_pose
        g["actual_TCP_speed"] = g["target_TCP_speed"] = lambda v: v.robot.tcp_speed
        g["elbow_position"] = lambda v: v.robot.elbow_position
        g["elbow_velocity"] = lambda v: v.robot.elbow_velocity
        # With ft_rtde_input_enable a controller takes the TCP wrench from external_force_torque.
        g["actual_TCP_force"] = lambda v: state.external_force_torque
        g["tcp_force_scalar"] = lambda v: math.hypot(*state.external_force_torque[:3])
        g["actual_robot_energy_consumed"] = lambda v: power_w * v.uptime_s
        g["actual_digital_output_bits"] = lambda v: (
            state.standard_digital | state.configurable_digital << 8 | state.tool_digital << 16
        )
        g["actual_configurable_digital_output_bits"] = lambda v: state.configurable_digital
        g["standard_analog_output0"] = lambda v: state.analog_output[0]
        g["standard_analog_output1"] = lambda v: state.analog_output[1]
        g["analog_io_types"] = lambda v: state.analog_output_type << 2  # bits 2-3: the outputs
        g["input_bit_registers0_to_31"] = lambda v: state.bit_registers & 0xFFFFFFFF
        g["input_bit_registers32_to_63"] = lambda v: state.bit_registers >> 32 & 0xFFFFFFFF
        for i in range(48):
            g[f"input_int_register_{i}"] = _item(state.int_registers, i)
            g[f"input_double_register_{i}"] = _item(state.double_registers, i)
        for i in range(64, 128):
            g[f"input_bit_register_{i}"] = _bit(state, i)
        g[reg.OUT_ZONE_LEFT] = lambda v: int(v.image.zones[0])
        g[reg.OUT_ZONE_RIGHT] = lambda v: int(v.image.zones[1])
        g[reg.OUT_STOP_CATEGORY] = lambda v: v.image.stop_category
        g[reg.OUT_FAULT_BITS] = lambda v: v.image.fault_bits
        g[reg.OUT_ROBOT_QUADRANT] = lambda v: v.image.robot_quadrant
        g[reg.OUT_FIRST_DIAG] = lambda v: v.image.first_failing_diag
        g[reg.OUT_SAFE_FRACTION] = lambda v: v.image.safe_fraction
        g[reg.OUT_K_S] = lambda v: v.image.k_s
        g[reg.OUT_CLOSEST_DISTANCE] = lambda v: min(v.image.closest_distance_m, 1e9)
        g[reg.OUT_REQUIRED_SP] = lambda v: v.image.required_sp_m
        g[reg.OUT_LYAPUNOV_V] = lambda v: v.image.lyapunov_v
        g[reg.OUT_STOP] = lambda v: v.image.stop
        return g
