"""Rules of a cell file that need more than one key (a warning field larger than its
protective field, fields the scanner can see, ...); each problem names the file and key path.
"""

from __future__ import annotations

import ipaddress
import math

from plc_runtime import geometry
from plc_runtime.config.cell import (
    QUADRANTS,
    AreaConfig,
    CellConfig,
    OpcUaConfig,
    PolygonConfig,
    QuadrantTask,
    RtdeConfig,
    ScannerConfig,
    quadrant_of_y,
)
from plc_runtime.config.fields import outside_view, scanner_field_sets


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


def opcua_problems(opcua: OpcUaConfig, source: str) -> list[str]:
    """Basic256Sha256 needs a certificate and its key; ``None`` takes neither (no half-set security)."""
    problems: list[str] = []
    secure = opcua.security_policy != "None"
    for key in ("certificate_path", "private_key_path"):
        given = bool(getattr(opcua, key))
        if secure and not given:
            policy = opcua.security_policy
            problems.append(f"{source}: opcua.{key}: missing (security_policy {policy} needs it)")
        elif given and not secure:
            problems.append(
                f"{source}: opcua.{key}: given, but opcua.security_policy is 'None' "
                "(set it to Basic256Sha256, or remove the path)"
            )
    return problems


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
                point = outside_view(scanner, polygon, range_m)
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


def _plane_problems(cfg: CellConfig, source: str) -> list[str]:
    """robot.safety_planes: unique names, a normal that is a direction, at least one part limited."""
    problems: list[str] = []
    names = [plane.name for plane in cfg.robot.safety_planes]
    for i, plane in enumerate(cfg.robot.safety_planes):
        where = f"{source}: robot.safety_planes[{i}]"
        if names.count(plane.name) > 1:
            problems.append(
                f"{where}.name: must be unique, {plane.name!r} is used {names.count(plane.name)} times"
            )
        if not math.isfinite(sum(v * v for v in plane.normal)) or sum(v * v for v in plane.normal) < 1e-12:
            problems.append(f"{where}.normal: must be a direction (not zero), got {list(plane.normal)}")
        if not plane.limits:
            problems.append(f"{where}.limits: must name at least one of tool, wrist, elbow")
        elif len(set(plane.limits)) != len(plane.limits):
            problems.append(f"{where}.limits: names a part twice: {list(plane.limits)}")
    return problems


def cross_checks(cfg: CellConfig, source: str) -> list[str]:
    problems: list[str] = []
    names = [s.name for s in cfg.scanners]
    for i, scanner in enumerate(cfg.scanners):
        where = f"{source}: scanners[{i}]"
        if names.count(scanner.name) > 1:
            problems.append(
                f"{where}.name: must be unique, {scanner.name!r} is used {names.count(scanner.name)} times"
            )
        problems += _scanner_problems(scanner, cfg.area, where)
    problems += _plane_problems(cfg, source)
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
    if 0 < cfg.scan.process_priority <= cfg.rtde.loop_priority:
        problems.append(
            f"{source}: rtde.loop_priority: must be below scan.process_priority "
            f"({cfg.scan.process_priority}), got {cfg.rtde.loop_priority}"
        )
    speeds = cfg.speeds
    if not speeds.danger_fraction <= speeds.warning_fraction <= speeds.normal_fraction:
        problems.append(
            f"{source}: speeds: must satisfy danger_fraction <= warning_fraction <= normal_fraction, got "
            f"{speeds.danger_fraction:g} / {speeds.warning_fraction:g} / {speeds.normal_fraction:g}"
        )
    problems.extend(_safety_cross_checks(cfg, source))
    problems += rtde_problems(cfg.rtde, source)
    problems += opcua_problems(cfg.opcua, source)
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
