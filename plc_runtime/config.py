"""The cell configuration: YAML in, frozen and validated objects out.

Owns the schema of a cell file (``configs/cell.yaml`` and friends), the checks that need more
than one key (a warning field must be larger than its protective field, ...) and the
summary that ``plc-runtime check`` prints. Errors name the file, the key path and the rule;
the generic machinery lives in ``schema.py``.

Cell frame: origin on the floor below the centre of the robot base, x pointing from the robot
into the monitored area (the way a person approaches), y to the robot's left, z up. The
quadrants are split by the line y = ``area.centre_y_m``: ``left`` is y >= centre, ``right`` is
y < centre.
"""

from __future__ import annotations

import dataclasses
import ipaddress
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from plc_runtime import geometry
from plc_runtime.schema import ConfigError, apply_overrides, build, read_yaml, rule

Quadrant = Literal["left", "right"]
QUADRANTS: tuple[Quadrant, Quadrant] = ("left", "right")
Mode = Literal["proposed", "traditional", "autonomous"]


@dataclass(frozen=True, slots=True)
class CellInfo:
    name: str = field(default="cell", metadata=rule(doc="A name for reports"))
    mode: Mode = field(
        default="proposed", metadata=rule(doc="proposed | traditional | autonomous (DESIGN 5)")
    )


@dataclass(frozen=True, slots=True)
class ScanConfig:
    period_s: float = field(default=0.002, metadata=rule(gt=0, le=1.0, doc="PLC scan period"))
    watchdog_s: float = field(
        default=0.050, metadata=rule(gt=0, doc="A scan executing longer than this trips the watchdog")
    )
    watchdog_sensitivity: int = field(
        default=10, metadata=rule(ge=1, doc="This many consecutive overruns trip the watchdog")
    )
    spin_s: float = field(
        default=0.0003, metadata=rule(ge=0, doc="Real-time mode: busy-wait this long before each deadline")
    )
    switch_interval_s: float = field(
        default=0.0002, metadata=rule(gt=0, doc="sys.setswitchinterval for the daemon (GIL hand-over)")
    )
    realtime_priority: int = field(
        default=0,
        metadata=rule(ge=0, le=99, doc="SCHED_FIFO priority of the scan thread, 0 = normal scheduling"),
    )


@dataclass(frozen=True, slots=True)
class RtdeConfig:
    host: str = field(default="127.0.0.1", metadata=rule(doc="Bind address of the RTDE server"))
    port: int = field(default=30004, metadata=rule(ge=0, le=65535, doc="TCP port (0 = any free port)"))
    controller_version: tuple[int, int, int, int] = field(
        default=(3, 15, 0, 0), metadata=rule(doc="major, minor, bugfix, build reported by 'v'")
    )
    base_rate_hz: float = field(
        default=125.0, metadata=rule(gt=0, le=1000, doc="Controller cycle (125 CB3, 500 e-Series)")
    )
    max_connections: int = field(default=8, metadata=rule(ge=1, doc="More connections are refused at once"))
    allowed_clients: tuple[str, ...] = field(
        default=("127.0.0.0/8", "::1/128"), metadata=rule(doc="Client address allow-list (CIDR)")
    )
    idle_timeout_s: float = field(
        default=10.0,
        metadata=rule(gt=0, doc="Close a connection that sets up no recipe (O or I) within this time"),
    )
    send_buffer_s: float = field(
        default=1.0,
        metadata=rule(gt=0, doc="Close a client whose unsent output exceeds this many seconds of its stream"),
    )
    max_packages_per_s: int = field(
        default=2000,
        metadata=rule(ge=1, doc="A client sending more packages a second is read slower (TCP backpressure)"),
    )


def rtde_problems(rtde: RtdeConfig, source: str) -> list[str]:
    """Rules of the rtde section that a field's bounds cannot say."""
    problems: list[str] = []
    for i, part in enumerate(rtde.controller_version):
        if not 0 <= part <= 0xFFFFFFFF:
            problems.append(f"{source}: rtde.controller_version[{i}]: must be in 0..4294967295, got {part}")
    if rtde.controller_version[0] < 3:
        major = rtde.controller_version[0]
        problems.append(f"{source}: rtde.controller_version: major must be >= 3, got {major}")
    for i, network in enumerate(rtde.allowed_clients):
        try:
            ipaddress.ip_network(network, strict=False)
        except ValueError:
            problems.append(
                f"{source}: rtde.allowed_clients[{i}]: must be an IP address or CIDR network, got {network!r}"
            )
    return problems


@dataclass(frozen=True, slots=True)
class Pose2D:
    x_m: float = field(default=0.0, metadata=rule(doc="Position in the cell frame"))
    y_m: float = field(default=0.0, metadata=rule(doc="Position in the cell frame"))
    yaw_rad: float = field(default=0.0, metadata=rule(doc="Heading about z (0 = looking along +x)"))


@dataclass(frozen=True, slots=True)
class RobotBase:
    x_m: float = field(default=0.0, metadata=rule(doc="Robot base axis in the cell frame"))
    y_m: float = field(default=0.0, metadata=rule(doc="Robot base axis in the cell frame"))
    z_m: float = field(default=0.8, metadata=rule(ge=0, doc="Height of the robot base above the floor"))
    yaw_rad: float = field(default=0.0, metadata=rule(doc="Rotation of the UR base frame about z"))


@dataclass(frozen=True, slots=True, kw_only=True)
class RobotConfig:
    model: Literal["ur5", "ur5e"] = field(default="ur5", metadata=rule(doc="Kinematic model"))
    reach_m: float = field(default=0.85, metadata=rule(gt=0, doc="Datasheet reach from the base axis"))
    tool_length_m: float = field(
        default=0.15, metadata=rule(ge=0, doc="Tool (gripper) length beyond the flange")
    )
    base: RobotBase = field(default_factory=RobotBase)
    # Required, no default: the field sizing (ISO 13855 T) depends on them, so a cell must say.
    reaction_time_s: float = field(
        metadata=rule(ge=0, doc="Robot's own reaction to a stop signal (ISO 13855 T); required")
    )
    stopping_time_s: float = field(
        metadata=rule(ge=0, doc="Robot's stopping time from full speed (ISO 13855 T); required")
    )
    working_quadrant: Quadrant = field(
        default="left", metadata=rule(doc="The robot's quadrant while no robot client reports one")
    )
    # -- the robot client's arm (plc_runtime/robot/, docs/robot.md) --
    tcp_offset_m: tuple[float, float, float] = field(
        default=(0.0, 0.0, 0.15), metadata=rule(doc="TCP in the flange frame (x, y, z), as UR's set_tcp")
    )
    tcp_rotation_rad: tuple[float, float, float] = field(
        default=(0.0, 0.0, 0.0), metadata=rule(doc="TCP rotation in the flange frame (rotation vector)")
    )
    payload_kg: float = field(default=1.0, metadata=rule(ge=0, le=5.0, doc="Gripper and part, at the TCP"))
    home_q_rad: tuple[float, float, float, float, float, float] = field(
        default=(3.14159265, -1.57079633, 1.57079633, -1.57079633, -1.57079633, 0.0),
        metadata=rule(doc="Joint positions at start-up (and reported until a robot client connects)"),
    )
    joint_speed_limits_rad_s: tuple[float, float, float, float, float, float] = field(
        default=(3.14159265,) * 6, metadata=rule(doc="Joint speed limits (180 deg/s is the arm's own)")
    )
    joint_acceleration_limits_rad_s2: tuple[float, float, float, float, float, float] = field(
        default=(15.0,) * 6, metadata=rule(doc="Joint acceleration limits")
    )
    category_1_deceleration_mps2: float = field(
        default=6.0, metadata=rule(gt=0, doc="TCP deceleration of a category 1 stop (then brakes)")
    )
    category_2_deceleration_mps2: float = field(
        default=5.0, metadata=rule(gt=0, doc="TCP deceleration of a category 2 stop and of any slow-down")
    )
    speed_up_acceleration_mps2: float = field(
        default=2.0, metadata=rule(gt=0, doc="TCP acceleration when the applied fraction rises")
    )
    standstill_speed_rad_s: float = field(
        default=0.01,
        metadata=rule(gt=0, doc="Every joint slower than this = arm at standstill (status bit 1)"),
    )
    client_watchdog_s: float = field(
        default=0.0,
        metadata=rule(ge=0, doc="No data package for this long = link lost; 0 = max(3 RTDE periods, 0.1 s)"),
    )


@dataclass(frozen=True, slots=True)
class ControlConfig:
    """The robot client's velocity laws (DESIGN 5, docs/robot.md)."""

    task_space: Literal["position_and_axis", "pose"] = field(
        default="position_and_axis",
        metadata=rule(
            doc="pose = 6-D task; position_and_axis = 5-D, the rotation about the tool axis left to the "
            "null space"
        ),
    )
    kp_per_s2: tuple[float, float, float, float, float, float] = field(
        default=(2500.0,) * 6, metadata=rule(doc="PD position gains K_p per joint")
    )
    kd_per_s: tuple[float, float, float, float, float, float] = field(
        default=(100.0,) * 6,
        metadata=rule(doc="PD velocity gains K_d per joint (2 sqrt(K_p) = critically damped)"),
    )
    path_gain_per_s: float = field(
        default=20.0,
        metadata=rule(ge=0, doc="Feedback of the Cartesian path error into eq. 5 (closed-loop IK)"),
    )
    damping_max: float = field(default=0.05, metadata=rule(gt=0, doc="Damping lambda of J+ at a singularity"))
    manipulability_threshold: float = field(
        default=0.01, metadata=rule(gt=0, doc="Below this manipulability sqrt(det(J J')) the damping grows")
    )
    null_space_gain: float = field(default=1.0, metadata=rule(ge=0, doc="k_0 of the null-space term"))
    null_space_objective: Literal["energy", "joint_limits"] = field(
        default="energy",
        metadata=rule(
            doc="w(q): energy = gravity torques (motor currents); joint_limits = distance from the limits"
        ),
    )
    lyapunov_tolerance: float = field(
        default=1e-9,
        metadata=rule(ge=0, doc="Relative rise of V over one step that still counts as rounding"),
    )
    violation_hold_s: float = field(
        default=0.1, metadata=rule(ge=0, doc="A Lyapunov violation stays reported (status bit 0) this long")
    )


@dataclass(frozen=True, slots=True)
class Point3:
    x_m: float = field(metadata=rule(doc="Cell frame"))
    y_m: float = field(metadata=rule(doc="Cell frame"))
    z_m: float = field(metadata=rule(doc="Cell frame, above the floor"))


@dataclass(frozen=True, slots=True)
class BinConfig:
    part: str = field(metadata=rule(doc="The part sorted into this bin"))
    at: Point3


@dataclass(frozen=True, slots=True)
class QuadrantTask:
    pick: Point3
    handover: Point3
    bins: tuple[BinConfig, ...] = field(metadata=rule(doc="One bin per part type"))


@dataclass(frozen=True, slots=True)
class PartConfig:
    name: str = field(metadata=rule(doc="Part name (the stent gun: gear, pawl, spring, cover)"))
    count: int = field(default=1, metadata=rule(ge=1, doc="Parts of this type per unit"))


@dataclass(frozen=True, slots=True)
class AssemblyStep:
    name: str = field(metadata=rule(doc="Assembly operation (autonomous mode only)"))
    duration_s: float = field(metadata=rule(gt=0, doc="How long the robot takes for it"))


def _default_quadrant(side: float) -> QuadrantTask:
    def point(x: float, y: float, z: float = 0.82) -> Point3:
        return Point3(x, side * y, z)

    return QuadrantTask(
        pick=point(0.50, 0.20),
        handover=point(0.68, 0.16, 0.86),
        bins=(
            BinConfig("gear", point(0.36, 0.34)),
            BinConfig("pawl", point(0.50, 0.38)),
            BinConfig("spring", point(0.64, 0.32)),
            BinConfig("cover", point(0.34, 0.16)),
        ),
    )


@dataclass(frozen=True, slots=True)
class TaskConfig:
    """The seed's sorting task (plc_runtime/robot/task.py): pick, sort into bins, hand over, per quadrant."""

    units: int = field(default=0, metadata=rule(ge=0, doc="Units to complete, then hold; 0 = keep cycling"))
    parts: tuple[PartConfig, ...] = field(
        default=(
            PartConfig("gear", 2),
            PartConfig("pawl", 1),
            PartConfig("spring", 1),
            PartConfig("cover", 2),
        ),
        metadata=rule(doc="Parts per unit (stent gun)"),
    )
    left: QuadrantTask = field(default_factory=lambda: _default_quadrant(1.0))
    right: QuadrantTask = field(default_factory=lambda: _default_quadrant(-1.0))
    nominal_speed_mps: float = field(
        default=1.0, metadata=rule(gt=0, doc="Cruise TCP speed of transfer moves")
    )
    approach_speed_mps: float = field(
        default=0.25, metadata=rule(gt=0, doc="Cruise TCP speed down to and up from a point")
    )
    acceleration_mps2: float = field(default=2.5, metadata=rule(gt=0, doc="Trapezoidal profile acceleration"))
    approach_height_m: float = field(
        default=0.08, metadata=rule(gt=0, doc="Transfers run this high above the points")
    )
    grasp_dwell_s: float = field(default=0.4, metadata=rule(ge=0, doc="Gripper closing time"))
    release_dwell_s: float = field(default=0.3, metadata=rule(ge=0, doc="Gripper opening time"))
    avoid_occupied_quadrants: bool = field(
        default=True,
        metadata=rule(doc="At each job, work in the quadrant with the calmer zone (the seed's point)"),
    )
    assembly: tuple[AssemblyStep, ...] = field(
        default=(
            AssemblyStep("gear_train", 20.0),
            AssemblyStep("pawls_and_springs", 25.0),
            AssemblyStep("covers", 15.0),
        ),
        metadata=rule(doc="Autonomous mode: the robot assembles each unit at the hand-over point"),
    )


@dataclass(frozen=True, slots=True)
class SpeedsConfig:
    full_tcp_mps: float = field(
        default=1.0, metadata=rule(gt=0, doc="Full TCP speed; every fraction is of it")
    )
    normal_fraction: float = field(
        default=1.0, metadata=rule(ge=0, le=1, doc="U(d) in the normal zone (V_f)")
    )
    warning_fraction: float = field(
        default=0.5, metadata=rule(ge=0, le=1, doc="U(d) in the warning zone (V_c)")
    )
    danger_fraction: float = field(
        default=0.0, metadata=rule(ge=0, le=1, doc="U(d) in the danger zone (V_s)")
    )


@dataclass(frozen=True, slots=True)
class AreaConfig:
    near_x_m: float = field(default=0.0, metadata=rule(doc="Edge of the monitored area on the robot side"))
    length_m: float = field(default=4.5, metadata=rule(gt=0, doc="Extent of the monitored area along x"))
    width_m: float = field(default=0.9, metadata=rule(gt=0, doc="Extent across; each quadrant gets half"))
    centre_y_m: float = field(default=0.0, metadata=rule(doc="The line that splits left from right"))


@dataclass(frozen=True, slots=True)
class FieldConfig:
    depth_m: float = field(metadata=rule(gt=0, doc="Field extent along x from area.near_x_m"))


@dataclass(frozen=True, slots=True)
class PolygonConfig:
    points_m: tuple[tuple[float, float], ...] = field(
        metadata=rule(doc="Corners [x, y] in order (3 or more, not self-intersecting)")
    )
    frame: Literal["cell", "scanner"] = field(
        default="cell", metadata=rule(doc="cell: corners in the cell frame; scanner: relative to the mount")
    )


@dataclass(frozen=True, slots=True)
class FieldSetConfig:
    """One switchable field set: 1-3 protective fields (one OSSD pair each), 0-2 warning fields."""

    protective_fields: tuple[PolygonConfig, ...] = field(
        metadata=rule(doc="1 to 3 protective fields; field i drives OSSD pair i")
    )
    warning_fields: tuple[PolygonConfig, ...] = field(
        default=(), metadata=rule(doc="0 to 2 warning fields; field j drives warning output j")
    )
    name: str = field(default="", metadata=rule(doc="A name for reports; its switch input is its index"))


@dataclass(frozen=True, slots=True)
class ScannerConfig:
    """A safety laser scanner (PSENscan-like). Fields are the rectangle shorthand (``protective_field`` and
    ``warning_field`` over the scanner's quadrant) or ``field_sets`` of polygons, not both."""

    name: str = field(metadata=rule(doc="Unique name; journal causes and traces use it"))
    quadrant: Quadrant = field(metadata=rule(doc="The quadrant whose zone this scanner's fields decide"))
    protective_field: FieldConfig | None = field(
        default=None, metadata=rule(doc="Shorthand: a rectangle over the quadrant's half of the area (set 0)")
    )
    warning_field: FieldConfig | None = field(
        default=None, metadata=rule(doc="Shorthand: the warning rectangle of field set 0")
    )
    mount: Pose2D = field(default_factory=Pose2D)
    height_m: float = field(default=0.4, metadata=rule(ge=0, le=1.0, doc="Scan plane above the floor (H)"))
    response_time_s: float = field(default=0.062, metadata=rule(gt=0, doc="OSSD response time"))
    resolution_m: float = field(default=0.07, metadata=rule(gt=0, doc="Detection capability d"))
    field_sets: tuple[FieldSetConfig, ...] = field(
        default=(), metadata=rule(doc="Switchable field sets of polygons; the PLC selects one by index")
    )
    opening_angle_deg: float = field(
        default=275.0, metadata=rule(gt=0, le=360, doc="Scanned angle, centred on the mount's heading")
    )
    range_m: float = field(default=5.5, metadata=rule(gt=0, doc="Protective (safety) field range"))
    warning_range_m: float = field(default=40.0, metadata=rule(gt=0, doc="Warning field range"))
    frame_period_s: float = field(default=0.030, metadata=rule(gt=0, le=1.0, doc="One revolution, one frame"))
    multiple_evaluation: int = field(
        default=2, metadata=rule(ge=1, doc="Frames in a row an object must be seen before an output goes OFF")
    )
    switch_over_delay_s: float = field(
        default=0.120, metadata=rule(ge=0, doc="A new field set is watched this long after its switch input")
    )
    test_pulse_period_s: float = field(
        default=0.040, metadata=rule(gt=0, doc="Self-test pulse interval of an OSSD channel while it is high")
    )
    test_pulse_width_s: float = field(
        default=0.0003, metadata=rule(gt=0, doc="Length of a self-test pulse (the safe input card hides it)")
    )


@dataclass(frozen=True, slots=True)
class Pose3D:
    x_m: float = field(default=0.0, metadata=rule(doc="Position in the cell frame"))
    y_m: float = field(default=0.0, metadata=rule(doc="Position in the cell frame"))
    z_m: float = field(default=0.0, metadata=rule(doc="Height above the floor"))
    yaw_rad: float = field(default=0.0, metadata=rule(doc="Rotation about z (0 = looking along +x)"))
    pitch_rad: float = field(default=0.0, metadata=rule(doc="Tilt down from horizontal (positive = down)"))


@dataclass(frozen=True, slots=True)
class CameraConfig:
    """The depth camera: the device (issue 5 owns these keys) and its secondary speed loop (issue 4)."""

    enabled: bool = field(default=True, metadata=rule(doc="False: no camera in the cell, no camera bound"))
    # -- the device --
    mount: Pose3D = field(
        default_factory=lambda: Pose3D(x_m=-0.5, y_m=0.0, z_m=2.1, yaw_rad=0.0, pitch_rad=0.6)
    )
    rate_hz: float = field(default=30.0, metadata=rule(gt=0, doc="Skeleton frame rate"))
    latency_s: float = field(default=0.05, metadata=rule(ge=0, doc="Capture to frame delivery"))
    # -- the secondary loop (DESIGN 5) --
    warning_distance_m: float = field(
        default=1.2, metadata=rule(gt=0, doc="Inside this distance the fraction is at most V_c x k_s(d)")
    )
    stop_distance_m: float = field(default=0.3, metadata=rule(ge=0, doc="k_s(d) reaches 0 here"))
    cap: float = field(
        default=0.3, metadata=rule(ge=0, le=1, doc="Inside the warning distance: at most this fraction")
    )
    intrusion_m: float = field(
        default=0.1, metadata=rule(ge=0, doc="C of the ISO/TS 15066 bound for the camera")
    )
    measured_human_speed: bool = field(
        default=False, metadata=rule(doc="Use the measured approach speed of the closest joints, not 1.6 m/s")
    )
    human_speed_floor_mps: float = field(
        default=0.3, metadata=rule(ge=0, doc="Lowest human speed used when measured_human_speed is on")
    )
    stale_action: Literal["cap", "stop"] = field(
        default="cap", metadata=rule(doc="A stale or invalid frame caps at V_c (cap) or stops (stop)")
    )
    # -- the device (continued) --
    horizontal_fov_deg: float = field(default=87.0, metadata=rule(gt=0, lt=180, doc="Field of view, across"))
    vertical_fov_deg: float = field(default=58.0, metadata=rule(gt=0, lt=180, doc="Field of view, up-down"))
    min_range_m: float = field(default=0.3, metadata=rule(ge=0, doc="Nearer joints are not tracked"))
    max_range_m: float = field(default=6.0, metadata=rule(gt=0, doc="Farther joints are not tracked"))
    noise_m: float = field(
        default=0.02, metadata=rule(ge=0, doc="Joint noise (std per axis) at 2 m; grows with distance^2")
    )
    dropout_probability: float = field(
        default=0.0, metadata=rule(ge=0, lt=1, doc="Chance that a frame is lost (seeded per frame)")
    )
    # -- the secondary loop (continued) --
    max_frame_age_s: float = field(
        default=0.15, metadata=rule(gt=0, doc="A skeleton frame older than this (capture to scan) is stale")
    )
    min_valid_joints: int = field(
        default=8,
        metadata=rule(ge=1, le=32, doc="Some but fewer valid joints than this: invalid (none = nobody)"),
    )
    human_speed_mps: float = field(
        default=1.6, metadata=rule(gt=0, doc="v_h of the ISO/TS 15066 bound when the speed is not measured")
    )
    position_uncertainty_m: float = field(
        default=0.05, metadata=rule(ge=0, doc="Z_d of the TS 15066 bound: camera joint position tolerance")
    )
    stopping_model: Literal["braking", "constant_speed"] = field(
        default="braking",
        metadata=rule(doc="S_s of the TS 15066 bound: constant deceleration, or full speed for all of T_s"),
    )


@dataclass(frozen=True, slots=True)
class SafetyConfig:
    """The safety program's parameters (issue 4): restart behaviour, monitoring times, ISO supplements."""

    restart: Literal["automatic", "manual"] = field(
        default="automatic", metadata=rule(doc="After a zone stop: restart when clear, or wait for Reset")
    )
    start_reset: bool = field(default=True, metadata=rule(doc="S_StartReset: come up running when clear"))
    discrepancy_s: float = field(
        default=0.1, metadata=rule(gt=0, doc="SF_Equivalent DiscrepancyTime of each OSSD pair")
    )
    test_pulse_timeout_s: float = field(
        default=0.15, metadata=rule(gt=0, doc="An OSSD channel high this long without test pulses is a fault")
    )
    max_frame_age_s: float = field(
        default=0.15, metadata=rule(gt=0, doc="A scanner frame older than this is stale (= field occupied)")
    )
    field_set_timeout_s: float = field(
        default=0.12, metadata=rule(gt=0, doc="Longest a scanner may report another field set than commanded")
    )
    estop_present: bool = field(
        default=True, metadata=rule(doc="The cell has a dual-channel e-stop (Activate)")
    )
    estop_discrepancy_s: float = field(
        default=0.2, metadata=rule(gt=0, doc="SF_Equivalent DiscrepancyTime of the e-stop's two contacts")
    )
    robot_link_timeout_s: float = field(
        default=0.2, metadata=rule(gt=0, doc="Heartbeat older than this: robot link lost (after the first)")
    )
    stop_monitoring_s: float = field(
        default=1.0, metadata=rule(gt=0, doc="SF_SafetyRequest MonitoringTime: commanded stop to standstill")
    )
    supplement_general_m: float = field(
        default=0.1, metadata=rule(ge=0, doc="ISO 13855 supplement Z: scanner tolerance (Z_T / Z_G)")
    )
    supplement_reflection_m: float = field(
        default=0.0, metadata=rule(ge=0, doc="ISO 13855 supplement Z: reflective surfaces nearby (Z_R)")
    )
    robot_position_uncertainty_m: float = field(
        default=0.01, metadata=rule(ge=0, doc="Z_r of ISO/TS 15066: uncertainty of the robot's position")
    )


@dataclass(frozen=True, slots=True)
class JournalConfig:
    path: str = field(default="out/journal.jsonl", metadata=rule(doc="Append-only journal (JSON lines)"))


@dataclass(frozen=True, slots=True, kw_only=True)
class CellConfig:
    scanners: tuple[ScannerConfig, ...] = field(metadata=rule(doc="The safety laser scanners"))
    cell: CellInfo = field(default_factory=CellInfo)
    scan: ScanConfig = field(default_factory=ScanConfig)
    rtde: RtdeConfig = field(default_factory=RtdeConfig)
    robot: RobotConfig = field(metadata=rule(doc="The robot: model, placement, stopping performance, arm"))
    speeds: SpeedsConfig = field(default_factory=SpeedsConfig)
    area: AreaConfig = field(default_factory=AreaConfig)
    safety: SafetyConfig = field(default_factory=SafetyConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    journal: JournalConfig = field(default_factory=JournalConfig)
    source: str = field(
        default="", metadata=rule(internal=True, doc="Set by the loader: the file it came from")
    )
    control: ControlConfig = field(default_factory=ControlConfig)
    task: TaskConfig = field(default_factory=TaskConfig)

    def scanner_index(self, name: str) -> int:
        return [s.name for s in self.scanners].index(name)


def shorthand_rectangle(area: AreaConfig, quadrant: Quadrant, depth_m: float) -> tuple[geometry.Point, ...]:
    """The rectangle shorthand: the quadrant's half of the area, ``near_x_m`` to ``near_x_m + depth_m``."""
    half = area.width_m / 2.0
    y_min, y_max = (
        (area.centre_y_m, area.centre_y_m + half)
        if quadrant == "left"
        else (area.centre_y_m - half, area.centre_y_m)
    )
    return geometry.rectangle(area.near_x_m, area.near_x_m + depth_m, y_min, y_max)


def _in_cell(polygon: PolygonConfig, mount: Pose2D) -> PolygonConfig:
    if polygon.frame == "cell":
        return polygon
    return PolygonConfig(geometry.to_frame(polygon.points_m, mount.x_m, mount.y_m, mount.yaw_rad), "cell")


def scanner_field_sets(scanner: ScannerConfig, area: AreaConfig) -> tuple[FieldSetConfig, ...]:
    """The scanner's field sets with every polygon in the cell frame; the shorthand is field set 0."""
    if scanner.field_sets:
        return tuple(
            FieldSetConfig(
                tuple(_in_cell(p, scanner.mount) for p in fs.protective_fields),
                tuple(_in_cell(p, scanner.mount) for p in fs.warning_fields),
                fs.name,
            )
            for fs in scanner.field_sets
        )
    protective = scanner.protective_field.depth_m if scanner.protective_field is not None else 0.0
    warning = scanner.warning_field.depth_m if scanner.warning_field is not None else 0.0
    return (
        FieldSetConfig(
            (PolygonConfig(shorthand_rectangle(area, scanner.quadrant, protective)),),
            (PolygonConfig(shorthand_rectangle(area, scanner.quadrant, warning)),),
            "shorthand",
        ),
    )


def _outside_view(scanner: ScannerConfig, polygon: PolygonConfig, range_m: float) -> geometry.Point | None:
    """The first boundary point of a (cell-frame) polygon the scanner cannot see, or None."""
    mount = scanner.mount
    half_angle = math.radians(scanner.opening_angle_deg) / 2.0
    for x, y in geometry.boundary_samples(polygon.points_m):
        distance = math.hypot(x - mount.x_m, y - mount.y_m)
        if distance < 1e-9:
            continue
        bearing = geometry.bearing(mount.x_m, mount.y_m, mount.yaw_rad, x, y)
        if distance > range_m + 1e-9 or abs(bearing) > half_angle + 1e-9:
            return (x, y)
    return None


def _polygon_problems(where: str, polygon: PolygonConfig) -> list[str]:
    points = polygon.points_m
    if len(points) < 3:
        return [f"{where}.points_m: must list at least 3 corners, got {len(points)}"]
    if not geometry.is_simple(points):
        return [f"{where}.points_m: must not cross itself"]
    if geometry.area(points) <= 1e-9:
        return [f"{where}.points_m: must enclose an area, got corners on one line"]
    return []


def _scanner_problems(scanner: ScannerConfig, area: AreaConfig, where: str) -> list[str]:
    problems: list[str] = []
    shorthand = scanner.protective_field is not None or scanner.warning_field is not None
    if scanner.field_sets and shorthand:
        return [f"{where}.field_sets: give either field_sets or protective_field/warning_field, not both"]
    if not scanner.field_sets:
        for key in ("protective_field", "warning_field"):
            if getattr(scanner, key) is None:
                problems.append(f"{where}.{key}: missing key (or give field_sets)")
        if problems:
            return problems
        assert scanner.protective_field is not None and scanner.warning_field is not None
        if scanner.warning_field.depth_m <= scanner.protective_field.depth_m:
            problems.append(
                f"{where}.warning_field.depth_m: must be larger than protective_field.depth_m "
                f"({scanner.protective_field.depth_m:g}), got {scanner.warning_field.depth_m:g}"
            )
        if scanner.warning_field.depth_m > area.length_m:
            problems.append(
                f"{where}.warning_field.depth_m: must fit in area.length_m ({area.length_m:g}), "
                f"got {scanner.warning_field.depth_m:g}"
            )
    for s, field_set in enumerate(scanner.field_sets):
        set_where = f"{where}.field_sets[{s}]"
        if not 1 <= len(field_set.protective_fields) <= 3:
            problems.append(
                f"{set_where}.protective_fields: must list 1 to 3 fields (one OSSD pair each), "
                f"got {len(field_set.protective_fields)}"
            )
        if len(field_set.warning_fields) > 2:
            problems.append(
                f"{set_where}.warning_fields: must list at most 2 fields, got {len(field_set.warning_fields)}"
            )
        for key in ("protective_fields", "warning_fields"):
            for f, polygon in enumerate(getattr(field_set, key)):
                problems += _polygon_problems(f"{set_where}.{key}[{f}]", polygon)
    if problems:
        return problems
    for s, field_set in enumerate(scanner_field_sets(scanner, area)):
        for key, range_m, range_key in (
            ("protective_fields", scanner.range_m, "range_m"),
            ("warning_fields", scanner.warning_range_m, "warning_range_m"),
        ):
            for f, polygon in enumerate(getattr(field_set, key)):
                point = _outside_view(scanner, polygon, range_m)
                if point is None:
                    continue
                if scanner.field_sets:
                    key_path = f"{where}.field_sets[{s}].{key}[{f}]"
                else:
                    key_path = f"{where}.{key[:-1]}.depth_m"
                problems.append(
                    f"{key_path}: must lie within the scanner's view (opening_angle_deg "
                    f"{scanner.opening_angle_deg:g}, {range_key} {range_m:g} from the mount), "
                    f"got a point at ({point[0]:.3f}, {point[1]:.3f})"
                )
    minimum_s = scanner.multiple_evaluation * scanner.frame_period_s
    if scanner.response_time_s < minimum_s - 1e-12:
        problems.append(
            f"{where}.response_time_s: must be >= multiple_evaluation x frame_period_s ({minimum_s:g}), "
            f"got {scanner.response_time_s:g}"
        )
    if scanner.test_pulse_width_s >= scanner.test_pulse_period_s / 2.0:
        problems.append(
            f"{where}.test_pulse_width_s: must be < test_pulse_period_s / 2 "
            f"({scanner.test_pulse_period_s / 2.0:g}), got {scanner.test_pulse_width_s:g}"
        )
    return problems


def _cross_checks(cfg: CellConfig, source: str) -> list[str]:
    problems: list[str] = []
    names = [s.name for s in cfg.scanners]
    for i, scanner in enumerate(cfg.scanners):
        where = f"{source}: scanners[{i}]"
        if names.count(scanner.name) > 1:
            problems.append(
                f"{where}.name: must be unique, {scanner.name!r} is used {names.count(scanner.name)} times"
            )
        problems += _scanner_problems(scanner, cfg.area, where)
    camera = cfg.camera
    if camera.max_range_m <= camera.min_range_m:
        problems.append(
            f"{source}: camera.max_range_m: must be larger than camera.min_range_m ({camera.min_range_m:g}), "
            f"got {camera.max_range_m:g}"
        )
    if not cfg.scanners:
        problems.append(f"{source}: scanners: must list at least one scanner")
    for quadrant in QUADRANTS:
        if cfg.scanners and not any(s.quadrant == quadrant for s in cfg.scanners):
            problems.append(f"{source}: scanners: no scanner guards the {quadrant} quadrant")
    if cfg.scan.watchdog_s <= cfg.scan.period_s:
        problems.append(
            f"{source}: scan.watchdog_s: must be larger than scan.period_s ({cfg.scan.period_s:g}), "
            f"got {cfg.scan.watchdog_s:g}"
        )
    speeds = cfg.speeds
    if not speeds.danger_fraction <= speeds.warning_fraction <= speeds.normal_fraction:
        problems.append(
            f"{source}: speeds: must satisfy danger_fraction <= warning_fraction <= normal_fraction, got "
            f"{speeds.danger_fraction:g} / {speeds.warning_fraction:g} / {speeds.normal_fraction:g}"
        )
    problems.extend(_safety_cross_checks(cfg, source))
    problems += rtde_problems(cfg.rtde, source)
    problems += _robot_checks(cfg, source)
    return problems


def _robot_checks(cfg: CellConfig, source: str) -> list[str]:
    """The robot client's keys that must agree with each other and with the cell's safety sizing."""
    problems: list[str] = []
    robot = cfg.robot
    offset = math.sqrt(sum(v * v for v in robot.tcp_offset_m))
    if offset > robot.tool_length_m + 1e-9:
        problems.append(
            f"{source}: robot.tcp_offset_m: must lie within robot.tool_length_m ({robot.tool_length_m:g}) "
            f"of the flange (the fields are sized for that tool), got {offset:g} m"
        )
    for key in ("category_1_deceleration_mps2", "category_2_deceleration_mps2"):
        needed = cfg.speeds.full_tcp_mps / robot.stopping_time_s if robot.stopping_time_s > 0 else math.inf
        value = getattr(robot, key)
        if value < needed:
            problems.append(
                f"{source}: robot.{key}: must stop from speeds.full_tcp_mps within robot.stopping_time_s "
                f"(needs >= {needed:.3g}), got {value:g}"
            )
    for key in ("joint_speed_limits_rad_s", "joint_acceleration_limits_rad_s2"):
        for i, value in enumerate(getattr(robot, key)):
            if not value > 0:
                problems.append(f"{source}: robot.{key}[{i}]: must be > 0, got {value:g}")
    for key in ("kp_per_s2", "kd_per_s"):
        for i, value in enumerate(getattr(cfg.control, key)):
            if not value > 0:
                problems.append(f"{source}: control.{key}[{i}]: must be > 0, got {value:g}")
    task = cfg.task
    names = [p.name for p in task.parts]
    if not names:
        problems.append(f"{source}: task.parts: must list at least one part")
    for i, name in enumerate(names):
        if names.count(name) > 1:
            problems.append(
                f"{source}: task.parts[{i}].name: must be unique, {name!r} is used {names.count(name)} times"
            )
    for quadrant in QUADRANTS:
        work: QuadrantTask = getattr(task, quadrant)
        binned = [b.part for b in work.bins]
        for name in names:
            if name not in binned:
                problems.append(f"{source}: task.{quadrant}.bins: no bin for part {name!r}")
        points = [("pick", work.pick), ("handover", work.handover)]
        points += [(f"bins[{i}].at", b.at) for i, b in enumerate(work.bins)]
        for key, point in points:
            if quadrant_of_y(cfg, point.y_m) != quadrant:
                problems.append(
                    f"{source}: task.{quadrant}.{key}.y_m: must lie in the {quadrant} quadrant "
                    f"(split at area.centre_y_m = {cfg.area.centre_y_m:g}), got {point.y_m:g}"
                )
    return problems


def _safety_cross_checks(cfg: CellConfig, source: str) -> list[str]:
    """Rules between the safety program's keys and the rest of the cell."""
    problems: list[str] = []
    camera = cfg.camera
    if camera.stop_distance_m >= camera.warning_distance_m:
        problems.append(
            f"{source}: camera.stop_distance_m: must be smaller than camera.warning_distance_m "
            f"({camera.warning_distance_m:g}), got {camera.stop_distance_m:g}"
        )
    if camera.enabled:
        newest_s = camera.latency_s + 1.0 / camera.rate_hz
        if camera.max_frame_age_s <= newest_s:
            problems.append(
                f"{source}: camera.max_frame_age_s: must be larger than "
                f"camera.latency_s + 1 / camera.rate_hz "
                f"({newest_s:g}: the age of the newest frame), got {camera.max_frame_age_s:g}"
            )
    period_s = cfg.scan.period_s
    for key in (
        "discrepancy_s",
        "test_pulse_timeout_s",
        "max_frame_age_s",
        "field_set_timeout_s",
        "estop_discrepancy_s",
        "robot_link_timeout_s",
        "stop_monitoring_s",
    ):
        value = getattr(cfg.safety, key)
        if value <= period_s:
            problems.append(
                f"{source}: safety.{key}: must be larger than scan.period_s ({period_s:g}), got {value:g}"
            )
    return problems


def load_cell(path: str | Path, overrides: Sequence[str] = ()) -> CellConfig:
    """Read, override, validate. Raises ConfigError with every problem found."""
    path = Path(path)
    source = str(path)
    raw = read_yaml(path)
    if raw is None:
        raise ConfigError([f"{source}: the file is empty"])
    raw = apply_overrides(raw, overrides, source)
    cfg = dataclasses.replace(build(CellConfig, raw, source), source=source)
    problems = _cross_checks(cfg, source)
    if problems:
        raise ConfigError(problems)
    return cfg


def quadrant_of_y(cfg: CellConfig, y_m: float) -> Quadrant:
    return "left" if y_m >= cfg.area.centre_y_m else "right"


def summary_lines(cfg: CellConfig) -> list[str]:
    """What ``plc-runtime check`` prints about a valid config."""
    area = cfg.area
    version = ".".join(str(v) for v in cfg.rtde.controller_version)
    lines = [
        f"cell {cfg.cell.name!r} ({cfg.source}), mode {cfg.cell.mode}",
        f"scan period {cfg.scan.period_s * 1e3:g} ms, watchdog {cfg.scan.watchdog_s * 1e3:g} ms "
        f"x{cfg.scan.watchdog_sensitivity}",
        f"robot {cfg.robot.model}, reach {cfg.robot.reach_m:g} m + tool {cfg.robot.tool_length_m:g} m, "
        f"reaction {cfg.robot.reaction_time_s * 1e3:g} ms, stopping {cfg.robot.stopping_time_s * 1e3:g} ms, "
        f"working quadrant {cfg.robot.working_quadrant}",
        f"rtde {cfg.rtde.host}:{cfg.rtde.port}, controller {version}, {cfg.rtde.base_rate_hz:g} Hz",
        f"speeds full {cfg.speeds.full_tcp_mps:g} m/s; fractions normal {cfg.speeds.normal_fraction:g}, "
        f"warning {cfg.speeds.warning_fraction:g}, danger {cfg.speeds.danger_fraction:g}",
        f"area x {area.near_x_m:g}..{area.near_x_m + area.length_m:g} m, width {area.width_m:g} m, "
        f"split at y = {area.centre_y_m:g} m",
        "quadrants:",
    ]
    for quadrant in QUADRANTS:
        guards = [s for s in cfg.scanners if s.quadrant == quadrant]
        lines.append(f"  {quadrant}: " + ", ".join(s.name for s in guards))
    lines.append("fields:")
    for s in cfg.scanners:
        lines.append(
            f"  {s.name}: {_fields_summary(s, area)}, plane {s.height_m:g} m, "
            f"response {s.response_time_s * 1e3:g} ms"
        )
    return lines


def _fields_summary(scanner: ScannerConfig, area: AreaConfig) -> str:
    if scanner.protective_field is not None and scanner.warning_field is not None:
        return (
            f"protective {area.near_x_m:g}..{area.near_x_m + scanner.protective_field.depth_m:g} m, "
            f"warning ..{area.near_x_m + scanner.warning_field.depth_m:g} m"
        )
    sets = scanner_field_sets(scanner, area)
    described = (
        f"{i}: {len(fs.protective_fields)} protective, {len(fs.warning_fields)} warning"
        for i, fs in enumerate(sets)
    )
    return f"{len(sets)} field sets (" + "; ".join(described) + ")"
