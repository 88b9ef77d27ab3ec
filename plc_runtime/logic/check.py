"""The cell check behind ``plc-runtime check``: does the configured cell meet its minimum distances?

Owns which checks a cell gets and every term each prints: ISO 13855 for each scanner's
protective field (the pass criterion), the seed paper's own MSD rule as a second check, the
ISO/TS 15066 protective separation distances of the scanner path and of the camera loop (for
information), and SF_SafetyRequest's monitoring time against the robot's stopping performance.
Pure: a config in, results out; ``commands/check.py`` prints them.

Geometry (cell frame of config.py): the hazard zone is the robot's envelope, a circle of radius
reach + tool around the base axis; a scanner's protective field covers its quadrant's strip of
the corridor (the rectangle shorthand, from ``area.near_x_m`` to ``near_x_m + depth_m``, or the
polygons of its field sets). The distance checked is the shortest from where a person walking in
is first detected (the field's boundary inside the corridor, not on its guarded walls, its robot
side or the split line) to the envelope. The check assumes the corridor's open end is the only
access (the cell's other sides guarded); docs/safety.md says what that leaves out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from plc_runtime.config.cell import CellConfig, ScannerConfig
from plc_runtime.config.fields import scanner_field_sets
from plc_runtime.logic.camera import reaction_time_s as camera_reaction_time_s
from plc_runtime.logic.distances import (
    K_WALK_MM_S,
    Iso13855Distance,
    StoppingModel,
    horizontal_intrusion_mm,
    horizontal_minimum_distance,
    largest_passing_time_s,
    separation_terms,
    stopping_performance_s,
    stopping_time_at_s,
)

MODELS: tuple[StoppingModel, ...] = ("braking", "constant_speed")


@dataclass(frozen=True, slots=True)
class CheckResult:
    title: str
    lines: tuple[str, ...]
    passed: bool
    verdict: str
    informative: bool = False  # printed, never fails the cell


def stopping_parts(cfg: CellConfig, scanner: ScannerConfig) -> list[tuple[str, float]]:
    """T of ISO 13855 for a scanner: its response, 2 scans, 1 RTDE period, the robot's reaction and stop."""
    return [
        ("scanner response", scanner.response_time_s),
        ("2 scan periods", 2.0 * cfg.scan.period_s),
        ("1 RTDE period", 1.0 / cfg.rtde.base_rate_hz),
        ("robot reaction", cfg.robot.reaction_time_s),
        ("robot stopping", cfg.robot.stopping_time_s),
    ]


_ON_EDGE_M = 0.01  # an edge whose ends are this close to the robot side, a wall or the split line


def entry_edges(
    cfg: CellConfig, scanner: ScannerConfig
) -> list[tuple[tuple[float, float], tuple[float, float]]]:
    """Where a person walking in from the corridor's open end first enters the protective field.

    The edges of every protective polygon of every field set (cell frame), without those that
    lie along the robot side of the corridor, along its guarded side walls or along the line
    that splits the quadrants: for the rectangle shorthand, the field's outer edge across the strip.
    """
    area = cfg.area
    half = area.width_m / 2.0

    def along_excluded_line(a: tuple[float, float], b: tuple[float, float]) -> bool:
        robot_side = all(p[0] <= area.near_x_m + _ON_EDGE_M for p in (a, b))
        left_wall = all(p[1] >= area.centre_y_m + half - _ON_EDGE_M for p in (a, b))
        right_wall = all(p[1] <= area.centre_y_m - half + _ON_EDGE_M for p in (a, b))
        split = all(abs(p[1] - area.centre_y_m) <= _ON_EDGE_M for p in (a, b))
        return robot_side or left_wall or right_wall or split

    edges = []
    for field_set in scanner_field_sets(scanner, area):
        for polygon in field_set.protective_fields:
            points = polygon.points_m
            for i, a in enumerate(points):
                b = points[(i + 1) % len(points)]
                if not along_excluded_line(a, b):
                    edges.append((a, b))
    return edges


def _nearest_on_segment(
    a: tuple[float, float], b: tuple[float, float], x_m: float, y_m: float
) -> tuple[float, float, float]:
    (ax, ay), (bx, by) = a, b
    dx, dy = bx - ax, by - ay
    length2 = dx * dx + dy * dy
    u = 0.0 if length2 == 0.0 else min(1.0, max(0.0, ((x_m - ax) * dx + (y_m - ay) * dy) / length2))
    px, py = ax + u * dx, ay + u * dy
    return (math.hypot(px - x_m, py - y_m), px, py)


def nearest_entry(
    cfg: CellConfig, scanner: ScannerConfig, x_m: float, y_m: float
) -> tuple[float, float, float]:
    """(distance, x, y) of the entry point nearest to the point (x_m, y_m)."""
    edges = entry_edges(cfg, scanner)
    if not edges:
        return (0.0, x_m, y_m)  # a field with no entry edge inside the corridor protects nothing
    return min(_nearest_on_segment(a, b, x_m, y_m) for a, b in edges)


def envelope_m(cfg: CellConfig) -> float:
    return cfg.robot.reach_m + cfg.robot.tool_length_m


def edge_to_point_m(cfg: CellConfig, scanner: ScannerConfig, x_m: float, y_m: float) -> float:
    """Shortest distance from a point to where a person walking in enters the protective field."""
    return nearest_entry(cfg, scanner, x_m, y_m)[0]


def _entry_text(cfg: CellConfig, scanner: ScannerConfig, x_m: float, y_m: float) -> str:
    _, x, y = nearest_entry(cfg, scanner, x_m, y_m)
    return f"({x:.3f}, {y:.3f}) m"


def available_distance_m(cfg: CellConfig, scanner: ScannerConfig) -> float:
    """From the protective field's outer edge to the hazard zone's boundary (the envelope)."""
    base = cfg.robot.base
    return edge_to_point_m(cfg, scanner, base.x_m, base.y_m) - envelope_m(cfg)


def _ms(seconds: float) -> str:
    return f"{seconds * 1e3:.0f} ms"


def _t_line(parts: list[tuple[str, float]], total_s: float) -> str:
    return "T = " + " + ".join(f"{_ms(s)} {label}" for label, s in parts) + f" = {_ms(total_s)}"


def _verdict(distance: Iso13855Distance, available_mm: float, stopping_s: float) -> tuple[bool, str]:
    passed = not distance.problems and distance.s_mm <= available_mm + 1e-6
    others_s = distance.t_s - stopping_s
    largest_t = largest_passing_time_s(available_mm, distance.k_mm_s, distance.c_mm, distance.z_mm)
    largest_stop = largest_t - others_s
    if largest_stop >= 0.0:
        stop_text = f"robot.stopping_time_s up to {largest_stop:.3f} s would pass"
    else:
        fixed_mm = distance.c_mm + distance.z_mm + distance.k_mm_s * others_s
        stop_text = (
            f"no stopping time passes: C + Z + K x (T without the robot's stop) = {fixed_mm:.0f} mm "
            f"alone exceed the {available_mm:.0f} mm available"
        )
    if distance.problems:
        return False, "FAIL  " + "; ".join(distance.problems)
    if passed:
        return True, f"PASS  margin {available_mm - distance.s_mm:.0f} mm; {stop_text}"
    return False, f"FAIL  short by {distance.s_mm - available_mm:.0f} mm; {stop_text}"


def iso13855_check(cfg: CellConfig, scanner: ScannerConfig) -> CheckResult:
    parts = stopping_parts(cfg, scanner)
    t_s = stopping_performance_s(parts)
    safety = cfg.safety
    z_mm = (safety.supplement_general_m + safety.supplement_reflection_m) * 1e3
    height_mm, resolution_mm = scanner.height_m * 1e3, scanner.resolution_m * 1e3
    distance = horizontal_minimum_distance(t_s, height_mm, resolution_mm, z_mm)
    available_mm = available_distance_m(cfg, scanner) * 1e3
    h_min_mm = max(0.0, 15.0 * (resolution_mm - 50.0))
    lines = [
        _t_line(parts, t_s),
        distance.k_rule,
        f"{distance.c_rule}; H = {height_mm:.0f} mm, d = {resolution_mm:.0f} mm: needs "
        f"{h_min_mm:.0f} <= H <= 1000 mm",
        f"Z = {safety.supplement_general_m * 1e3:.0f} mm general + "
        f"{safety.supplement_reflection_m * 1e3:.0f} mm "
        f"reflection = {z_mm:.0f} mm",
        f"S = K T + C + Z = {distance.k_mm_s * t_s:.0f} + {distance.c_mm:.0f} + {z_mm:.0f} = "
        f"{distance.s_mm:.0f} mm",
        f"configured: protective field entered at "
        f"{_entry_text(cfg, scanner, cfg.robot.base.x_m, cfg.robot.base.y_m)} nearest the robot, "
        f"hazard zone boundary {envelope_m(cfg):.3f} m from the base axis "
        f"({cfg.robot.reach_m:g} m reach + {cfg.robot.tool_length_m:g} m "
        f"tool): {available_mm:.0f} mm",
        *(f"note: {note}" for note in distance.notes),
    ]
    passed, verdict = _verdict(distance, available_mm, cfg.robot.stopping_time_s)
    return CheckResult(
        f"ISO 13855 minimum distance, {scanner.name} ({scanner.quadrant} quadrant), horizontal field, "
        "parallel approach",
        tuple(lines),
        passed,
        verdict,
    )


def seed_rule_check(cfg: CellConfig, scanner: ScannerConfig) -> CheckResult:
    """The seed's MSD = K T + C + delta, from the TCP of the fully extended arm to the warning field's
    inner edge (= the protective field's outer edge); delta = the uncertainties of person and robot."""
    parts = stopping_parts(cfg, scanner)
    t_s = stopping_performance_s(parts)
    safety = cfg.safety
    delta_mm = (
        safety.supplement_general_m + safety.supplement_reflection_m + safety.robot_position_uncertainty_m
    ) * 1e3
    distance = horizontal_minimum_distance(t_s, scanner.height_m * 1e3, scanner.resolution_m * 1e3, delta_mm)
    base = cfg.robot.base
    tcp_x = base.x_m + envelope_m(cfg)  # the arm stretched out along +x, towards the person
    available_mm = edge_to_point_m(cfg, scanner, tcp_x, base.y_m) * 1e3
    lines = [
        _t_line(parts, t_s),
        f"K = {distance.k_mm_s:.0f} mm/s, C = {distance.c_mm:.0f} mm (as ISO 13855)",
        f"delta = {(safety.supplement_general_m + safety.supplement_reflection_m) * 1e3:.0f} mm "
        "person (scanner) "
        f"+ {safety.robot_position_uncertainty_m * 1e3:.0f} mm robot = {delta_mm:.0f} mm",
        f"MSD = K T + C + delta = {distance.k_mm_s * t_s:.0f} + {distance.c_mm:.0f} + {delta_mm:.0f} = "
        f"{distance.s_mm:.0f} mm",
        f"configured: extended TCP at x = {tcp_x:.3f} m, warning field inner edge at "
        f"{_entry_text(cfg, scanner, tcp_x, base.y_m)}: {available_mm:.0f} mm",
    ]
    passed, verdict = _verdict(distance, available_mm, cfg.robot.stopping_time_s)
    return CheckResult(
        f"seed rule (MSD, Katyara et al. eq. 1), {scanner.name}", tuple(lines), passed, verdict
    )


def _separation_line(
    label: str,
    fraction: float,
    cfg: CellConfig,
    v_h_mps: float,
    t_r_s: float,
    c_m: float,
    z_d_m: float,
    model: StoppingModel,
) -> str:
    full = cfg.speeds.full_tcp_mps
    v_r = fraction * full
    t_s_s = stopping_time_at_s(v_r, full, cfg.robot.stopping_time_s, model)
    terms = separation_terms(
        v_r, v_h_mps, t_r_s, t_s_s, c_m, z_d_m, cfg.safety.robot_position_uncertainty_m, model
    )
    return (
        f"{label} v_r = {v_r:.2f} m/s, {model}: T_s = {t_s_s:.3f} s, "
        f"S_h {terms.s_h_m:.3f} + S_r {terms.s_r_m:.3f}"
        f" + S_s {terms.s_s_m:.3f} + C {terms.c_m:.3f} + Z_d {terms.z_d_m:.3f} + Z_r {terms.z_r_m:.3f}"
        f" = S_p {terms.total_m:.3f} m"
    )


def scanner_separation_info(cfg: CellConfig, scanner: ScannerConfig) -> CheckResult:
    t_r_s = (
        scanner.response_time_s
        + 2.0 * cfg.scan.period_s
        + 1.0 / cfg.rtde.base_rate_hz
        + cfg.robot.reaction_time_s
    )
    c_m = horizontal_intrusion_mm(scanner.height_m * 1e3, scanner.resolution_m * 1e3)[0] / 1e3
    z_d_m = cfg.safety.supplement_general_m + cfg.safety.supplement_reflection_m
    v_h = K_WALK_MM_S / 1e3  # the ISO 13855 walking speed
    lines = [
        f"T_r = {t_r_s:.3f} s (scanner, 2 scans, RTDE, robot reaction), T_s = "
        f"{cfg.robot.stopping_time_s:.3f} s from full speed, v_h = {v_h} m/s, C = {c_m:.3f} m"
    ]
    for label, fraction in (("V_f", cfg.speeds.normal_fraction), ("V_c", cfg.speeds.warning_fraction)):
        for model in MODELS:
            lines.append(_separation_line(label, fraction, cfg, v_h, t_r_s, c_m, z_d_m, model))
    lines.append(
        "measured from the robot's moving part where it is; the ISO 13855 distance above is measured from "
        "the envelope, which already holds the robot's own travel S_r + S_s"
    )
    return CheckResult(
        f"ISO/TS 15066 protective separation, {scanner.name} path",
        tuple(lines),
        True,
        "INFO",
        informative=True,
    )


def camera_separation_info(cfg: CellConfig) -> CheckResult:
    camera = cfg.camera
    t_r_s = camera_reaction_time_s(cfg)
    z_d_m = camera.position_uncertainty_m
    lines = [
        f"T_r = {t_r_s:.3f} s ({1 / camera.rate_hz:.3f} frame + {camera.latency_s:.3f} latency + 2 scans "
        f"+ RTDE + robot reaction), C = camera.intrusion_m {camera.intrusion_m:.3f} m, "
        f"v_h = {camera.human_speed_mps} m/s"
        + (" (or measured, at least the floor)" if camera.measured_human_speed else ""),
    ]
    for label, fraction in (
        ("standing", 0.0),
        ("V_c", cfg.speeds.warning_fraction),
        ("V_f", cfg.speeds.normal_fraction),
    ):
        lines.append(
            _separation_line(
                label,
                fraction,
                cfg,
                camera.human_speed_mps,
                t_r_s,
                camera.intrusion_m,
                z_d_m,
                camera.stopping_model,
            )
        )
    lines.append(
        f"camera.enabled = {str(camera.enabled).lower()}; the loop bounds the fraction to the speed whose "
        "S_p fits the measured distance"
    )
    return CheckResult(
        "ISO/TS 15066 protective separation, camera loop", tuple(lines), True, "INFO", informative=True
    )


def monitoring_check(cfg: CellConfig) -> CheckResult:
    needed_s = (
        cfg.robot.reaction_time_s
        + cfg.robot.stopping_time_s
        + 1.0 / cfg.rtde.base_rate_hz
        + 2 * cfg.scan.period_s
    )
    have_s = cfg.safety.stop_monitoring_s
    lines = (
        f"robot reaction {_ms(cfg.robot.reaction_time_s)} + stopping {_ms(cfg.robot.stopping_time_s)} + "
        f"1 RTDE period + 2 scans = {_ms(needed_s)}; safety.stop_monitoring_s = {_ms(have_s)}",
    )
    if have_s >= needed_s:
        return CheckResult(
            "SF_SafetyRequest monitoring time", lines, True, f"PASS  margin {_ms(have_s - needed_s)}"
        )
    return CheckResult(
        "SF_SafetyRequest monitoring time",
        lines,
        False,
        f"FAIL  a robot that stops as configured would raise stop_monitoring; needs >= {needed_s:.3f} s",
    )


def runtime_latency_info(cfg: CellConfig, scanner: ScannerConfig) -> CheckResult:
    """ISO 13855 again with this soft runtime's own worst-case logic latency instead of the PLC's.

    The counted check takes 2 scan periods: the logic latency of the safety PLC the runtime
    stands for. This runtime itself, on a general-purpose OS, only bounds a scan by its
    watchdog: an input change may wait for a scan that runs to just below ``scan.watchdog_s``
    and then be read by another that does too, so 1 period + 2 x the watchdog (a hung scan is
    stopped by the RTDE server's stall fallback within about the same). Not safety-rated either
    way; shown so a user sees what the mirror itself would need as the logic in the loop.
    """
    parts = stopping_parts(cfg, scanner)
    logic_s = cfg.scan.period_s + 2.0 * cfg.scan.watchdog_s
    parts = [
        ("1 scan period + 2 x scan.watchdog_s", logic_s) if label == "2 scan periods" else (label, s)
        for label, s in parts
    ]
    t_s = stopping_performance_s(parts)
    safety = cfg.safety
    z_mm = (safety.supplement_general_m + safety.supplement_reflection_m) * 1e3
    distance = horizontal_minimum_distance(t_s, scanner.height_m * 1e3, scanner.resolution_m * 1e3, z_mm)
    available_mm = available_distance_m(cfg, scanner) * 1e3
    _, verdict = _verdict(distance, available_mm, cfg.robot.stopping_time_s)
    lines = (
        _t_line(parts, t_s),
        f"S = K T + C + Z = {distance.k_mm_s * t_s:.0f} + {distance.c_mm:.0f} + {z_mm:.0f} = "
        f"{distance.s_mm:.0f} mm,"
        f" available {available_mm:.0f} mm",
        "the counted check takes the modelled safety PLC's 2 scan periods; this is the soft runtime's own "
        "bound on a general-purpose OS (docs/safety.md)",
        # informative: no PASS / FAIL words that a script reading the counted verdicts would catch
        "with this latency: "
        + verdict.replace("FAIL  short by", "would be short by")
        .replace("PASS  margin", "would pass by")
        .replace("s would pass", "s would fit"),
    )
    return CheckResult(
        f"ISO 13855 with this runtime's own logic latency, {scanner.name}",
        lines,
        True,
        "INFO",
        informative=True,
    )


def cell_checks(cfg: CellConfig) -> list[CheckResult]:
    results: list[CheckResult] = []
    for scanner in cfg.scanners:
        results.append(iso13855_check(cfg, scanner))
    for scanner in cfg.scanners:
        results.append(seed_rule_check(cfg, scanner))
    results.append(monitoring_check(cfg))
    for scanner in cfg.scanners:
        results.append(scanner_separation_info(cfg, scanner))
    results.append(camera_separation_info(cfg))
    results += [runtime_latency_info(cfg, scanner) for scanner in cfg.scanners]
    return results


def report_lines(results: list[CheckResult]) -> list[str]:
    lines: list[str] = []
    for result in results:
        lines.append(result.title)
        lines.extend(f"  {line}" for line in result.lines)
        lines.append(f"  {result.verdict}")
    counted = [r for r in results if not r.informative]
    failed = [r for r in counted if not r.passed]
    if failed:
        lines.append(f"result: FAIL ({len(failed)} of {len(counted)} checks failed)")
    else:
        lines.append(f"result: PASS ({len(counted)} checks)")
    return lines
