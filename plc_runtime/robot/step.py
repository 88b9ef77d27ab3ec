"""The robot client's one step: a data package's values in, the input registers' values out.

The same object obeys the scan over a socket (``client.py``) and in lockstep
(``sim/lockstep.py``): it reads the safety and speed outputs (docs/robot.md: a stop is
``safety_mode`` not NORMAL or REDUCED, or the stop bit, or ``speed_scaling`` 0; its category
comes in output int register 38), runs the task and the control laws for the time the
package's ``timestamp`` says has passed, and returns q, qd, V, the seed's V, the heartbeat,
the target quadrant and the status bits in the order of ``INPUT_NAMES``. No I/O, no clock.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import pinocchio as pin

from plc_runtime.config.cell import CellConfig
from plc_runtime.config.schema import ConfigError
from plc_runtime.image import SafetyMode, speed_level
from plc_runtime.robot import linalg
from plc_runtime.robot.control import (
    ArmController,
    ControlGains,
    FloatArray,
    LyapunovMonitor,
    SpeedRamp,
    StepReport,
    commanded_fraction,
    cross,
    damped_inverse,
)
from plc_runtime.robot.planes import PART_NAMES, PlaneGuard
from plc_runtime.robot.task import Placement, SortingTask, StationPolicy
from plc_runtime.robot.ur5 import ARMS, ArmModel
from plc_runtime.rtde import registers as reg

OUTPUT_NAMES: tuple[str, ...] = (
    "timestamp",
    "speed_scaling",
    "target_speed_fraction",
    "safety_mode",
    reg.OUT_STOP,
    reg.OUT_STOP_CATEGORY,
    reg.OUT_ZONE_LEFT,
    reg.OUT_ZONE_RIGHT,
)
INPUT_NAMES: tuple[str, ...] = (
    *reg.IN_Q,
    *reg.IN_QD,
    reg.IN_LYAPUNOV_V,
    reg.IN_LYAPUNOV_V_SEED,
    reg.IN_HEARTBEAT,
    reg.IN_TARGET_QUADRANT,
    reg.IN_ROBOT_STATUS,
)
_RUNNING_MODES = (int(SafetyMode.NORMAL), int(SafetyMode.REDUCED))
_INT32_MAX = 2**31 - 1


def clear_cell_package(timestamp_s: float) -> dict[str, Any]:
    """The values of ``OUTPUT_NAMES`` a clear cell at full speed sends (a dry run, tests, benchmarks)."""
    return {
        "timestamp": timestamp_s,
        "speed_scaling": 1.0,
        "target_speed_fraction": 1.0,
        "safety_mode": int(SafetyMode.NORMAL),
        reg.OUT_STOP: False,
        reg.OUT_STOP_CATEGORY: -1,
        reg.OUT_ZONE_LEFT: 0,
        reg.OUT_ZONE_RIGHT: 0,
    }


def arm_model(cfg: CellConfig) -> ArmModel:
    """The pin model of the cell's arm with its TCP and payload (client and daemon build the same)."""
    robot = cfg.robot
    return ArmModel(ARMS[robot.model], robot.tcp_offset_m, robot.tcp_rotation_rad, robot.payload_kg)


def stop_category(values: Mapping[str, Any]) -> int:
    """-1 while the robot may move; else the category to stop with (1 or 2).

    The category register decides; a stop whose register says neither 1 nor 2 is taken as
    category 1, the harder stop.
    """
    mode = values.get("safety_mode", 0)
    scaling = values.get("speed_scaling", 0.0)
    stopped = mode not in _RUNNING_MODES or bool(values.get(reg.OUT_STOP, True)) or not scaling > 0.0
    if not stopped:
        return -1
    category = values.get(reg.OUT_STOP_CATEGORY, 1)
    return category if category in (1, 2) else 1


def commanded_level(commanded: float, category: int, full_fraction: float) -> str:
    """The speed level of what the robot applies: the scan's rule, with a stop category as stopped and
    a tolerance for the fraction's floating-point product."""
    if category in (1, 2):
        return "stopped"
    return speed_level(commanded, full_fraction - 1e-9)


def _solve_tool_down(model: ArmModel, q0: FloatArray, target: FloatArray, rotation: FloatArray) -> float:
    """Closed-loop IK from ``q0`` with the tool axis held: the position error it ends at (m)."""
    q = q0.copy()
    error = np.inf
    for _ in range(300):
        tcp, jacobian = model.tcp_jacobian(q)
        linear = target - tcp.translation
        angular = cross(tcp.rotation[:, 2], rotation[:, 2])
        error = float(np.linalg.norm(linear))
        if error < 1e-4 and np.linalg.norm(angular) < 1e-4:
            break
        q = np.clip(
            q + damped_inverse(jacobian, 0.01) @ np.concatenate((linear, angular)),
            model.lower_rad,
            model.upper_rad,
        )
    return error


def unreachable_points(cfg: CellConfig, model: ArmModel, tolerance_m: float = 1e-3) -> list[str]:
    """Task points the arm cannot reach with the tool pointing down: closed-loop IK from home, and
    from home with the base joint turned by a quarter and a half turn either way (a straight IK path
    from home may run into the singular base axis on the way to a point the arm reaches)."""
    placement = Placement.of(cfg.robot.base)
    home = np.array(cfg.robot.home_q_rad)
    rotation = model.tcp(home).rotation
    task = SortingTask(cfg, placement.to_cell(model.tcp(home).translation), rotation)
    seeds = [home] + [home + np.array([turn, 0, 0, 0, 0, 0]) for turn in np.pi * np.array([0.5, -0.5, 1, -1])]
    seeds = [seed for seed in seeds if model.lower_rad[0] <= seed[0] <= model.upper_rad[0]]
    problems: list[str] = []
    for key, point_cell in task.all_points_cell_m():
        target = placement.to_base(point_cell)
        error = np.inf
        for seed in seeds:
            error = min(error, _solve_tool_down(model, seed, target, rotation))
            if error <= tolerance_m:
                break
        if error > tolerance_m:
            problems.append(
                f"{cfg.source}: {key}: not reachable by the {cfg.robot.model} from robot.home_q_rad "
                f"with the tool "
                f"pointing down (closest {error:.3f} m away)"
            )
    return problems


class RobotStep:
    """The robot client: its arm, its task, its heartbeat; ``step(values)`` once per data package."""

    def __init__(self, cfg: CellConfig, check_reach: bool = True, stations: StationPolicy | None = None):
        self.cfg = cfg
        robot, control = cfg.robot, cfg.control
        self.model = arm_model(cfg)
        if check_reach:
            problems = unreachable_points(cfg, self.model)
            if problems:
                raise ConfigError(problems)
        self.period_s = 1.0 / cfg.rtde.base_rate_hz
        self.placement = Placement.of(robot.base)
        gains = ControlGains(
            kp_per_s2=np.array(control.kp_per_s2),
            kd_per_s=np.array(control.kd_per_s),
            path_gain_per_s=control.path_gain_per_s,
            damping_max=control.damping_max,
            manipulability_threshold=control.manipulability_threshold,
            null_space_gain=control.null_space_gain,
            objective=control.null_space_objective,
            task_space=control.task_space,
            speed_limits_rad_s=np.array(robot.joint_speed_limits_rad_s),
            acceleration_limits_rad_s2=np.array(robot.joint_acceleration_limits_rad_s2),
            standstill_rad_s=robot.standstill_speed_rad_s,
        )
        ramp = SpeedRamp(
            cfg.speeds.full_tcp_mps,
            robot.category_1_deceleration_mps2,
            robot.category_2_deceleration_mps2,
            robot.speed_up_acceleration_mps2,
        )
        monitor = LyapunovMonitor(control.lyapunov_tolerance, control.violation_hold_s)
        home = np.array(robot.home_q_rad)
        self.arm = ArmController(self.model, gains, ramp, home, monitor)
        start = self.model.tcp(home)
        self.task = SortingTask(cfg, self.placement.to_cell(start.translation), start.rotation, stations)
        self.heartbeat = 0
        self.steps = 0
        self.t_s = 0.0
        self.commanded = 0.0
        self.category = 1
        self.report: StepReport | None = None
        self.tcp_cell_m: FloatArray = self.placement.to_cell(start.translation)
        self.tcp_speed_mps = 0.0
        self.time_at_level_s: dict[str, float] = {"full": 0.0, "reduced": 0.0, "stopped": 0.0}
        self._last_timestamp: float | None = None
        self.planes = PlaneGuard(cfg)
        self._parts_m = self._parts(self.model.tcp(self.arm.q)) if self.planes.enabled else {}

    @property
    def watchdog_s(self) -> float:
        """No fresh data package for this long = link lost (default max(3 RTDE periods, 0.1 s))."""
        configured = self.cfg.robot.client_watchdog_s
        return configured if configured > 0 else max(3 * self.period_s, 0.1)

    def _dt(self, values: Mapping[str, Any]) -> float:
        timestamp = values.get("timestamp")
        previous, self._last_timestamp = self._last_timestamp, timestamp
        if not isinstance(timestamp, float) or previous is None:
            return self.period_s
        dt = timestamp - previous
        # A skipped package means more time has passed; a non-monotonic stamp is not trusted.
        return dt if 0.0 < dt <= 1.0 else self.period_s

    def step(self, values: Mapping[str, Any]) -> tuple[Any, ...]:
        """One control step for one data package; returns the input values (``INPUT_NAMES`` order)."""
        dt = self._dt(values)
        category = stop_category(values)
        commanded = commanded_fraction(
            float(values.get("speed_scaling", 0.0)), float(values.get("target_speed_fraction", 0.0))
        )
        zones = (int(values.get(reg.OUT_ZONE_LEFT, 0)), int(values.get(reg.OUT_ZONE_RIGHT, 0)))
        self._advance(commanded, category, zones, dt)
        return self.inputs()

    def hold_without_link(self, duration_s: float) -> None:
        """No controller: stop (category 1, the harder one) and hold for ``duration_s`` of arm time."""
        steps = max(1, round(duration_s / self.period_s))
        for _ in range(steps):
            self._advance(0.0, 1, (0, 0), self.period_s)

    def _parts(self, tcp: pin.SE3) -> dict[str, np.ndarray]:
        """TCP, wrist and elbow in the base frame, the parts a safety plane limits, from the joint
        frames of the forward kinematics that gave ``tcp``."""
        return dict(zip(PART_NAMES, self.model.points_of_frames(tcp), strict=True))

    def _advance(self, commanded: float, category: int, zones: tuple[int, int], dt: float) -> None:
        planes = self.planes
        if planes.tripped is not None:
            commanded, category = 0.0, 1  # the robot's own protective stop holds the arm
        setpoint = self.task.setpoint(zones)
        q_before = self.arm.q.copy()
        report = self.report = self.arm.step(setpoint, commanded, category, dt)
        path_dt_s = report.path_rate * dt
        # One forward kinematics at the new joints: the TCP's pose and Jacobian, and the joint
        # frames the safety planes' parts come from.
        placement, jacobian = self.model.tcp_jacobian(self.arm.q)
        if planes.enabled:
            parts = self._parts(placement)
            if planes.supervise(zones, self._parts_m, parts, self.tcp_speed_mps):
                # The safety controller does not let the arm cross: it stops where it was.
                self.arm.hold_at(q_before)
                path_dt_s = 0.0
                placement, jacobian = self.model.tcp_jacobian(self.arm.q)
                parts = self._parts(placement)
            self._parts_m = parts
        self.tcp_cell_m = self.placement.to_cell(placement.translation)
        self.task.advance(path_dt_s)
        self.commanded, self.category = commanded, category
        self.steps += 1
        self.t_s += dt
        self.heartbeat = self.heartbeat + 1 if self.heartbeat < _INT32_MAX else 1
        self.tcp_speed_mps = linalg.norm(jacobian[:3] @ self.arm.qd)
        self.time_at_level_s[commanded_level(commanded, category, self.cfg.speeds.normal_fraction)] += dt

    def status_bits(self) -> int:
        report = self.report
        bits = 0
        if report is not None and report.violation:
            bits |= reg.ROBOT_STATUS_LYAPUNOV_VIOLATION
        if report is None or report.standstill:
            bits |= reg.ROBOT_STATUS_STANDSTILL
        if self.planes.tripped is not None:
            bits |= reg.ROBOT_STATUS_PROTECTIVE_STOP
        return bits

    def inputs(self) -> tuple[Any, ...]:
        report = self.report
        v, v_seed = (report.lyapunov_v, report.lyapunov_v_seed) if report is not None else (0.0, 0.0)
        return (
            *self.arm.q.tolist(),
            *self.arm.qd.tolist(),
            v,
            v_seed,
            self.heartbeat,
            self.task.target_quadrant,
            self.status_bits(),
        )

    def quadrant(self) -> str:
        return "left" if self.tcp_cell_m[1] >= self.cfg.area.centre_y_m else "right"

    def status_line(self) -> str:
        x, y, z = self.tcp_cell_m
        progress = self.task.progress
        level = commanded_level(self.commanded, self.category, self.cfg.speeds.normal_fraction)
        return (
            f"t {self.t_s:7.2f} s  tcp ({x:5.2f}, {y:5.2f}, {z:4.2f}) m  quadrant {self.quadrant():<5}  "
            f"speed {self.arm.applied_fraction:4.2f} ({level})  {self.tcp_speed_mps:4.2f} m/s  "
            f"job {progress.job:<14} "
            f"parts {progress.parts_sorted}  units {progress.units_done}"
        )

    def summary_lines(self) -> list[str]:
        progress = self.task.progress
        levels = ", ".join(f"{name} {seconds:.1f} s" for name, seconds in self.time_at_level_s.items())
        monitor = self.arm.monitor
        return [
            f"robot steps {self.steps}, {self.t_s:.1f} s of arm time; parts sorted {progress.parts_sorted}, "
            f"units done {progress.units_done}",
            f"time at each speed level: {levels}",
            f"lyapunov violations {monitor.violations}",
            f"safety plane protective stops {self.planes.trips}",
        ]
