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

from dataclasses import dataclass, field
from typing import Literal

from plc_runtime.config.schema import rule

Quadrant = Literal["left", "right"]


QUADRANTS: tuple[Quadrant, Quadrant] = ("left", "right")


Mode = Literal["proposed", "traditional", "autonomous", "pfl", "quadrants"]


@dataclass(frozen=True, slots=True)
class DividerConfig:
    """A fixed partition on the line between the quadrants (docs/safety.md "Split line")."""

    height_m: float = field(
        default=0.0, metadata=rule(ge=0, le=10.0, doc="Top of the partition above the floor; 0 = no divider")
    )


PlanePart = Literal["tool", "wrist", "elbow"]
PlaneCondition = Literal["always", "left_occupied", "right_occupied"]
ALL_MODES: tuple[Mode, ...] = ("proposed", "traditional", "autonomous", "pfl", "quadrants")


@dataclass(frozen=True, slots=True)
class SafetyPlaneConfig:
    """A safety plane the robot's controller enforces (plc_runtime/robot/planes.py, docs/safety.md)."""

    name: str = field(metadata=rule(doc="A name for journals and check"))
    point_m: tuple[float, float, float] = field(metadata=rule(doc="A point of the plane, robot base frame"))
    normal: tuple[float, float, float] = field(
        metadata=rule(doc="Normal towards the side the arm may be on, robot base frame (not zero)")
    )
    limits: tuple[PlanePart, ...] = field(
        default=("tool", "wrist", "elbow"),
        metadata=rule(doc="Parts of the arm kept on the allowed side: tool (with payload), wrist, elbow"),
    )
    active_when: PlaneCondition = field(
        default="always",
        metadata=rule(doc="always | left_occupied | right_occupied (the quadrant's zone is danger)"),
    )
    modes: tuple[Mode, ...] = field(
        default=ALL_MODES,
        metadata=rule(doc="The cell modes (cell.mode) the plane belongs to; in others it is not configured"),
    )


@dataclass(frozen=True, slots=True)
class CellInfo:
    name: str = field(default="cell", metadata=rule(doc="A name for reports"))
    mode: Mode = field(
        default="proposed",
        metadata=rule(doc="proposed | traditional | autonomous | pfl | quadrants (docs/kpi.md)"),
    )
    divider: DividerConfig = field(default_factory=DividerConfig)


@dataclass(frozen=True, slots=True)
class ScanConfig:
    period_s: float = field(default=0.002, metadata=rule(gt=0, le=1.0, doc="PLC scan period"))
    watchdog_s: float = field(
        default=0.050, metadata=rule(gt=0, le=10, doc="A scan executing longer than this trips the watchdog")
    )
    watchdog_sensitivity: int = field(
        default=10, metadata=rule(ge=1, le=1_000_000, doc="This many consecutive overruns trip the watchdog")
    )
    spin_s: float = field(
        default=0.0003, metadata=rule(ge=0, doc="Real-time mode: busy-wait this long before each deadline")
    )
    switch_interval_s: float = field(
        default=0.0002, metadata=rule(gt=0, doc="sys.setswitchinterval for the daemon (GIL hand-over)")
    )
    realtime_priority: int = field(
        default=0,
        metadata=rule(
            ge=0,
            le=99,
            doc="SCHED_FIFO priority of the scan thread when it is the daemon's main thread "
            "(scan.process false), 0 = normal scheduling",
        ),
    )
    process: bool = field(
        default=True,
        metadata=rule(
            doc="Run the scan in a process of its own, the image in shared memory (docs/architecture.md); "
            "false: on the daemon's main thread"
        ),
    )
    process_priority: int = field(
        default=10,
        metadata=rule(
            ge=0,
            le=99,
            doc="SCHED_FIFO priority of the scan process (scan.process), 0 = normal scheduling; "
            "where refused, normal (the daemon says so at start)",
        ),
    )
    cpu: int = field(
        default=-1,
        metadata=rule(ge=-1, le=1023, doc="The CPU the scan process is pinned to, -1 = any"),
    )


@dataclass(frozen=True, slots=True)
class RolesConfig:
    robot: tuple[str, ...] = field(
        default=(),
        metadata=rule(doc="Addresses (CIDR) whose connections get the robot role; else by token"),
    )
    operator: tuple[str, ...] = field(
        default=(),
        metadata=rule(doc="Addresses (CIDR) whose connections get the operator role; else by token"),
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
    loop_priority: int = field(
        default=5,
        metadata=rule(
            ge=0,
            le=98,
            doc="SCHED_FIFO priority of the daemon's RTDE loop thread (it also serves the plant "
            "interfaces) when the scan has its own process; below scan.process_priority; 0 = normal",
        ),
    )
    max_connections: int = field(
        default=10,
        metadata=rule(ge=1, le=1024, doc="Connections at once, reserved slots included; more are refused"),
    )
    reserved_slots: int = field(
        default=2,
        metadata=rule(
            ge=0, le=64, doc="Of max_connections, kept for connections with a role (robot link, operator)"
        ),
    )
    allowed_clients: tuple[str, ...] = field(
        default=("127.0.0.0/8", "::1/128"), metadata=rule(doc="Client address allow-list (CIDR)")
    )
    idle_timeout_s: float = field(
        default=10.0,
        metadata=rule(
            gt=0,
            le=3600,
            doc="Close a client with no recipe by then; evict an observer idle this long for a newcomer",
        ),
    )
    send_buffer_s: float = field(
        default=1.0,
        metadata=rule(
            gt=0, le=60, doc="Close a client whose unsent output exceeds this many seconds of its stream"
        ),
    )
    roles: RolesConfig = field(default_factory=RolesConfig)
    max_bytes_per_s: int = field(
        default=1_000_000,
        metadata=rule(
            ge=1024, le=100_000_000, doc="A client sending more bytes a second is throttled, then closed"
        ),
    )
    max_setups_per_s: int = field(
        default=50,
        metadata=rule(
            ge=1, le=10_000, doc="A client sending more O / I setups a second is throttled, then closed"
        ),
    )
    max_packages_per_s: int = field(
        default=2000,
        metadata=rule(
            ge=1, le=100_000, doc="A client sending more packages a second is read slower (TCP backpressure)"
        ),
    )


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
    # -- the arm's capsules (docs/safety.md "Distances over the whole arm") --
    tool_radius_m: float = field(
        default=0.05,
        metadata=rule(ge=0, le=1.0, doc="Radius of the tool's capsule, flange to TCP (docs/safety.md 3.1)"),
    )
    payload_radius_m: float = field(
        default=0.05,
        metadata=rule(ge=0, le=1.0, doc="Radius of the payload's sphere at the TCP (docs/safety.md 3.1)"),
    )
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
    # -- the robot controller's safety planes (plc_runtime/robot/planes.py) --
    safety_planes: tuple[SafetyPlaneConfig, ...] = field(
        default=(), metadata=rule(doc='Planes the arm may not cross (docs/safety.md "Safety planes")')
    )
    wrist_radius_m: float = field(
        default=0.045,
        metadata=rule(
            ge=0, le=1.0, doc="A safety plane's sphere at the wrist (UR5 wrist housing, docs/safety.md 3.1)"
        ),
    )
    elbow_radius_m: float = field(
        default=0.06,
        metadata=rule(
            ge=0, le=1.0, doc="A safety plane's sphere at the elbow (UR5 elbow housing, docs/safety.md 3.1)"
        ),
    )


@dataclass(frozen=True, slots=True)
class ControlConfig:
    """The robot client's velocity laws (docs/robot.md)."""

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
    x_m: float = field(metadata=rule(doc="Position in the cell frame"))
    y_m: float = field(metadata=rule(doc="Position in the cell frame"))
    z_m: float = field(metadata=rule(ge=0, doc="Height above the floor"))

    def tuple(self) -> tuple[float, float, float]:
        return (self.x_m, self.y_m, self.z_m)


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
    transit: tuple[Point3, ...] = field(
        default=(),
        metadata=rule(
            doc="Via points (cell frame) from the left quadrant to the right, reversed the other way; "
            "none = straight across (docs/robot.md)"
        ),
    )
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
class PsenscanConfig:
    """Where a ``type: psenscan`` scanner is on the network (docs/psenscan.md)."""

    ip: str = field(
        default="",
        metadata=rule(doc="The scanner's IPv4 address (empty: 127.0.0.2 for the first scanner, .3 next)"),
    )
    control_port: int = field(
        default=3000, metadata=rule(ge=1, le=65535, doc="The scanner's UDP port for start / stop requests")
    )
    data_port: int = field(
        default=2000,
        metadata=rule(ge=1, le=65535, doc="The scanner's UDP port its monitoring frames come from"),
    )
    host_ip: str = field(
        default="",
        metadata=rule(doc="This host's address the start request names (empty: the one that reaches ip)"),
    )
    host_data_port: int = field(
        default=0,
        metadata=rule(ge=0, le=65535, doc="This host's UDP port for monitoring frames (0: any free one)"),
    )


def psenscan_ip(cfg: PsenscanConfig, index: int) -> str:
    """The scanner's address: the configured one, or the loopback default of the ``index``-th scanner."""
    return cfg.ip or f"127.0.0.{2 + index}"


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
    type: Literal["simulated", "psenscan"] = field(
        default="simulated",
        metadata=rule(doc="simulated: the device model sees the scenario; psenscan: one on the network"),
    )
    psenscan: PsenscanConfig = field(default_factory=PsenscanConfig)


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
    # -- the secondary loop (docs/safety.md) --
    warning_distance_m: float = field(
        default=1.2, metadata=rule(gt=0, doc="Inside this distance the fraction is at most V_c x k_s(d)")
    )
    stop_distance_m: float = field(default=0.3, metadata=rule(ge=0, doc="k_s(d) reaches 0 here"))
    cap: float = field(
        default=0.3, metadata=rule(ge=0, le=1, doc="Inside the warning distance: at most this fraction")
    )
    hysteresis_m: float = field(
        default=0.05,
        metadata=rule(ge=0, doc="Once inside the warning distance, the bound holds until d >= warning + it"),
    )
    intrusion_m: float = field(
        default=0.1, metadata=rule(ge=0, doc="C of the ISO/TS 15066 bound for the camera")
    )
    joint_radius_m: float = field(
        default=0.05,
        metadata=rule(
            ge=0, le=0.5, doc="Each skeleton joint is a sphere of this radius for d (docs/safety.md 3.1)"
        ),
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
class OpcUaConfig:
    """Security of the OPC UA server that ``--opcua URL`` turns on (docs/opcua.md, "Security")."""

    security_policy: Literal["None", "Basic256Sha256"] = field(
        default="None",
        metadata=rule(doc="None: no security (keep it on loopback); Basic256Sha256: the only policy offered"),
    )
    security_mode: Literal["Sign", "SignAndEncrypt"] = field(
        default="SignAndEncrypt",
        metadata=rule(doc="With Basic256Sha256: messages signed, or signed and encrypted"),
    )
    certificate_path: str = field(
        default="", metadata=rule(readable_file=True, doc="The server's certificate (PEM or DER)")
    )
    private_key_path: str = field(
        default="",
        metadata=rule(readable_file=True, doc="The certificate's RSA private key, unencrypted (PEM or DER)"),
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
    opcua: OpcUaConfig = field(default_factory=OpcUaConfig)

    def scanner_index(self, name: str) -> int:
        return [s.name for s in self.scanners].index(name)


def quadrant_of_y(cfg: CellConfig, y_m: float) -> Quadrant:
    return "left" if y_m >= cfg.area.centre_y_m else "right"
