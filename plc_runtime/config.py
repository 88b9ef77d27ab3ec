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

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from plc_runtime.schema import ConfigError, apply_overrides, build, read_yaml, rule

Quadrant = Literal["left", "right"]
QUADRANTS: tuple[Quadrant, Quadrant] = ("left", "right")
Mode = Literal["proposed", "traditional", "autonomous"]


@dataclass(frozen=True, slots=True)
class CellInfo:
    name: str = field(default="cell", metadata=rule(doc="A name for reports"))
    mode: Mode = field(default="proposed", metadata=rule(doc="proposed | traditional | autonomous (DESIGN 5)"))


@dataclass(frozen=True, slots=True)
class ScanConfig:
    period_s: float = field(default=0.002, metadata=rule(gt=0, le=1.0, doc="PLC scan period"))
    watchdog_s: float = field(
        default=0.050, metadata=rule(gt=0, doc="A scan executing longer than this trips the watchdog")
    )
    watchdog_sensitivity: int = field(
        default=3, metadata=rule(ge=1, doc="This many consecutive overruns trip the watchdog")
    )
    spin_s: float = field(
        default=0.0003, metadata=rule(ge=0, doc="Real-time mode: busy-wait this long before each deadline")
    )
    switch_interval_s: float = field(
        default=0.0002, metadata=rule(gt=0, doc="sys.setswitchinterval for the daemon (GIL hand-over)")
    )
    realtime_priority: int = field(
        default=0, metadata=rule(ge=0, le=99, doc="SCHED_FIFO priority of the scan thread, 0 = normal scheduling")
    )


@dataclass(frozen=True, slots=True)
class RtdeConfig:
    host: str = field(default="127.0.0.1", metadata=rule(doc="Bind address of the RTDE server"))
    port: int = field(default=30004, metadata=rule(ge=0, le=65535, doc="TCP port (0 = any free port)"))
    controller_version: tuple[int, int, int, int] = field(
        default=(3, 15, 0, 0), metadata=rule(doc="major, minor, bugfix, build reported by 'v'")
    )
    base_rate_hz: float = field(default=125.0, metadata=rule(gt=0, le=1000, doc="Controller cycle (125 CB3, 500 e-Series)"))
    max_connections: int = field(default=8, metadata=rule(ge=1, doc="More connections are refused"))
    allowed_clients: tuple[str, ...] = field(
        default=("127.0.0.0/8", "::1/128"), metadata=rule(doc="Client address allow-list (CIDR)")
    )
    idle_timeout_s: float = field(
        default=10.0, metadata=rule(gt=0, doc="Close a connection that completes no setup within this time")
    )
    send_buffer_s: float = field(
        default=1.0, metadata=rule(gt=0, doc="Close a client whose unread output exceeds this much data")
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


@dataclass(frozen=True, slots=True)
class RobotConfig:
    model: Literal["ur5", "ur5e"] = field(default="ur5", metadata=rule(doc="Kinematic model"))
    reach_m: float = field(default=0.85, metadata=rule(gt=0, doc="Datasheet reach from the base axis"))
    tool_length_m: float = field(default=0.15, metadata=rule(ge=0, doc="Tool (gripper) length beyond the flange"))
    base: RobotBase = field(default_factory=RobotBase)
    reaction_time_s: float = field(
        default=0.05, metadata=rule(ge=0, doc="Robot's own reaction to a stop signal (ISO 13855 T)")
    )
    stopping_time_s: float = field(
        default=0.30, metadata=rule(ge=0, doc="Robot's stopping time from full speed (ISO 13855 T)")
    )
    working_quadrant: Quadrant = field(
        default="left", metadata=rule(doc="The robot's quadrant while no robot client reports one")
    )


@dataclass(frozen=True, slots=True)
class SpeedsConfig:
    full_tcp_mps: float = field(default=1.0, metadata=rule(gt=0, doc="Full TCP speed; every fraction is of it"))
    normal_fraction: float = field(default=1.0, metadata=rule(ge=0, le=1, doc="U(d) in the normal zone (V_f)"))
    warning_fraction: float = field(default=0.5, metadata=rule(ge=0, le=1, doc="U(d) in the warning zone (V_c)"))
    danger_fraction: float = field(default=0.0, metadata=rule(ge=0, le=1, doc="U(d) in the danger zone (V_s)"))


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
class ScannerConfig:
    name: str = field(metadata=rule(doc="Unique name; journal causes and traces use it"))
    quadrant: Quadrant = field(metadata=rule(doc="The quadrant whose zone this scanner's fields decide"))
    protective_field: FieldConfig
    warning_field: FieldConfig
    mount: Pose2D = field(default_factory=Pose2D)
    height_m: float = field(default=0.4, metadata=rule(ge=0, le=1.0, doc="Scan plane above the floor (H)"))
    response_time_s: float = field(default=0.062, metadata=rule(gt=0, doc="OSSD response time"))
    resolution_m: float = field(default=0.07, metadata=rule(gt=0, doc="Detection capability d"))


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
    mount: Pose3D = field(default_factory=lambda: Pose3D(x_m=2.5, y_m=0.0, z_m=2.2, yaw_rad=3.14159, pitch_rad=0.6))
    rate_hz: float = field(default=30.0, metadata=rule(gt=0, doc="Skeleton frame rate"))
    latency_s: float = field(default=0.05, metadata=rule(ge=0, doc="Capture to frame delivery"))
    # -- the secondary loop (DESIGN 5) --
    warning_distance_m: float = field(
        default=1.2, metadata=rule(gt=0, doc="Inside this distance the fraction is at most V_c x k_s(d)")
    )
    stop_distance_m: float = field(default=0.3, metadata=rule(ge=0, doc="k_s(d) reaches 0 here"))
    cap: float = field(default=0.3, metadata=rule(ge=0, le=1, doc="Inside the warning distance: at most this fraction"))
    intrusion_m: float = field(default=0.1, metadata=rule(ge=0, doc="C of the ISO/TS 15066 bound for the camera"))
    measured_human_speed: bool = field(
        default=False, metadata=rule(doc="Use the measured approach speed of the closest joints, not 1.6 m/s")
    )
    human_speed_floor_mps: float = field(
        default=0.3, metadata=rule(ge=0, doc="Lowest human speed used when measured_human_speed is on")
    )
    stale_action: Literal["cap", "stop"] = field(
        default="cap", metadata=rule(doc="A stale or invalid frame caps at V_c (cap) or stops (stop)")
    )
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


@dataclass(frozen=True, slots=True)
class CellConfig:
    scanners: tuple[ScannerConfig, ...] = field(metadata=rule(doc="The safety laser scanners"))
    cell: CellInfo = field(default_factory=CellInfo)
    scan: ScanConfig = field(default_factory=ScanConfig)
    rtde: RtdeConfig = field(default_factory=RtdeConfig)
    robot: RobotConfig = field(default_factory=RobotConfig)
    speeds: SpeedsConfig = field(default_factory=SpeedsConfig)
    area: AreaConfig = field(default_factory=AreaConfig)
    safety: SafetyConfig = field(default_factory=SafetyConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    journal: JournalConfig = field(default_factory=JournalConfig)
    source: str = field(default="", metadata=rule(doc="Set by the loader: the file it came from"))

    def scanner_index(self, name: str) -> int:
        return [s.name for s in self.scanners].index(name)


def _cross_checks(cfg: CellConfig, source: str) -> list[str]:
    problems: list[str] = []
    names = [s.name for s in cfg.scanners]
    for i, scanner in enumerate(cfg.scanners):
        where = f"{source}: scanners[{i}]"
        if names.count(scanner.name) > 1:
            problems.append(f"{where}.name: must be unique, {scanner.name!r} is used {names.count(scanner.name)} times")
        if scanner.warning_field.depth_m <= scanner.protective_field.depth_m:
            problems.append(
                f"{where}.warning_field.depth_m: must be larger than protective_field.depth_m "
                f"({scanner.protective_field.depth_m:g}), got {scanner.warning_field.depth_m:g}"
            )
        if scanner.warning_field.depth_m > cfg.area.length_m:
            problems.append(
                f"{where}.warning_field.depth_m: must fit in area.length_m ({cfg.area.length_m:g}), "
                f"got {scanner.warning_field.depth_m:g}"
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
    major = cfg.rtde.controller_version[0]
    if major < 3:
        problems.append(f"{source}: rtde.controller_version: major must be >= 3, got {major}")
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
    for key in ("discrepancy_s", "test_pulse_timeout_s", "max_frame_age_s", "field_set_timeout_s",
                "estop_discrepancy_s", "robot_link_timeout_s", "stop_monitoring_s"):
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
    if isinstance(raw, dict):
        raw = dict(raw, source=source)
    cfg = build(CellConfig, raw, source)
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
            f"  {s.name}: protective {area.near_x_m:g}..{area.near_x_m + s.protective_field.depth_m:g} m, "
            f"warning ..{area.near_x_m + s.warning_field.depth_m:g} m, plane {s.height_m:g} m, "
            f"response {s.response_time_s * 1e3:g} ms"
        )
    return lines
