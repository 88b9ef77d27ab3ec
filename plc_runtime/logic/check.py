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
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from plc_runtime.config.cell import CellConfig, Quadrant, ScannerConfig
from plc_runtime.config.fields import scanner_field_sets
from plc_runtime.logic.camera import reaction_time_s as camera_reaction_time_s
from plc_runtime.logic.camera import separation_rows
from plc_runtime.logic.capsules import Capsules, closest_m, columns_of
from plc_runtime.logic.distances import (
    K_HAND_MM_S,
    K_WALK_MM_S,
    S_HAND_LIMIT_MM,
    Iso13855Distance,
    SeparationModel,
    SeparationTerms,
    StoppingModel,
    approach_speed_mps,
    horizontal_intrusion_mm,
    horizontal_minimum_distance,
    largest_passing_time_s,
    normal_approach_distance_mm,
    stopping_performance_s,
)
from plc_runtime.logic.reach import reach_across_mm
from plc_runtime.logic.split_region import active_while_occupied, part_regions
from plc_runtime.logic.stopping import ZONE_STOP_CATEGORY, GoverningStop, StoppingTable, governing_stop

MODELS: tuple[StoppingModel, ...] = ("braking", "constant_speed")


@dataclass(frozen=True, slots=True)
class CheckResult:
    title: str
    lines: tuple[str, ...]
    passed: bool
    verdict: str
    informative: bool = False  # printed, never fails the cell
    # machine-readable (check --json): what was checked, where, the two distances, every term
    name: str = ""
    quadrant: Quadrant | None = None
    required_mm: float | None = None
    available_mm: float | None = None
    terms: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def info(cls, title: str, lines: tuple[str, ...], **machine: Any) -> CheckResult:
        """An informative result: printed as INFO, never failing the cell."""
        return cls(title, lines, True, "INFO", informative=True, **machine)


def full_stop(cfg: CellConfig, table: StoppingTable | None, speed_mps: float | None = None) -> GoverningStop:
    """The zone stop (category 2) at ``speed_mps`` (default: full speed) that every distance takes:
    the larger of ``robot.stopping_time_s`` (scaled, braking) and the measured table's row."""
    full = cfg.speeds.full_tcp_mps
    speed = full if speed_mps is None else speed_mps
    return governing_stop(table, speed, full, cfg.robot.stopping_time_s, "braking", ZONE_STOP_CATEGORY)


def stopping_parts(
    cfg: CellConfig, scanner: ScannerConfig, table: StoppingTable | None = None
) -> list[tuple[str, float]]:
    """T of ISO 13855 for a scanner: its response, 2 scans, 1 RTDE period, the robot's reaction and stop
    (from full speed: the larger of the specified and the measured stopping time)."""
    stop = full_stop(cfg, table)
    return [
        ("scanner response", scanner.response_time_s),
        ("2 scan periods", 2.0 * cfg.scan.period_s),
        ("1 RTDE period", 1.0 / cfg.rtde.base_rate_hz),
        ("robot reaction", cfg.robot.reaction_time_s),
        (f"robot stopping ({stop.governs})", stop.time_s),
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


def _verdict(
    distance: Iso13855Distance, available_mm: float, stopping_s: float, governs: str = "specified"
) -> tuple[bool, str]:
    passed = not distance.problems and distance.s_mm <= available_mm + 1e-6
    others_s = distance.t_s - stopping_s
    largest_t = largest_passing_time_s(available_mm, distance.k_mm_s, distance.c_mm, distance.z_mm)
    largest_stop = largest_t - others_s
    if largest_stop >= 0.0:
        stop_text = f"robot.stopping_time_s up to {largest_stop:.3f} s would pass"
        if governs == "measured":
            stop_text = (
                f"the measured stop ({stopping_s:.3f} s) governs; "
                f"a stop of up to {largest_stop:.3f} s would pass"
            )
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


def iso13855_check(
    cfg: CellConfig, scanner: ScannerConfig, table: StoppingTable | None = None
) -> CheckResult:
    parts = stopping_parts(cfg, scanner, table)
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
    passed, verdict = _verdict(distance, available_mm, parts[-1][1], _governs(parts))
    return CheckResult(
        f"ISO 13855 minimum distance, {scanner.name} ({scanner.quadrant} quadrant), horizontal field, "
        "parallel approach",
        tuple(lines),
        passed,
        verdict,
        name="iso13855",
        quadrant=scanner.quadrant,
        required_mm=distance.s_mm,
        available_mm=available_mm,
        terms=_iso_terms(distance, parts),
    )


def _governs(parts: list[tuple[str, float]]) -> str:
    return "measured" if parts[-1][0].endswith("(measured)") else "specified"


def _iso_terms(distance: Iso13855Distance, parts: list[tuple[str, float]]) -> dict[str, Any]:
    return {
        "T_s": distance.t_s,
        "T_parts_s": dict(parts),
        "K_mm_s": distance.k_mm_s,
        "C_mm": distance.c_mm,
        "Z_mm": distance.z_mm,
        "S_mm": distance.s_mm,
    }


def seed_rule_check(
    cfg: CellConfig, scanner: ScannerConfig, table: StoppingTable | None = None
) -> CheckResult:
    """The seed's MSD = K T + C + delta, from the TCP of the fully extended arm to the warning field's
    inner edge (= the protective field's outer edge); delta = the uncertainties of person and robot."""
    parts = stopping_parts(cfg, scanner, table)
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
    passed, verdict = _verdict(distance, available_mm, parts[-1][1], _governs(parts))
    return CheckResult(
        f"seed rule (MSD, Katyara et al. eq. 1), {scanner.name}",
        tuple(lines),
        passed,
        verdict,
        name="seed_rule",
        quadrant=scanner.quadrant,
        required_mm=distance.s_mm,
        available_mm=available_mm,
        terms=_iso_terms(distance, parts),
    )


def separation_at(
    cfg: CellConfig,
    fraction: float,
    v_h_mps: float,
    t_r_s: float,
    c_m: float,
    z_d_m: float,
    model: StoppingModel,
    table: StoppingTable | None,
) -> SeparationTerms:
    """The terms of S_p at a fraction of full speed, T_s and S_s the larger of specified and measured."""
    full = cfg.speeds.full_tcp_mps
    v_r = fraction * full
    separation = SeparationModel(
        t_r_s, full, cfg.robot.stopping_time_s, c_m, z_d_m, model, rows=separation_rows(table)
    )
    t_s_s, s_s_m = separation.stop_at(v_r)
    return SeparationTerms(
        v_r,
        v_h_mps,
        t_r_s,
        t_s_s,
        v_h_mps * (t_r_s + t_s_s),
        v_r * t_r_s,
        s_s_m,
        c_m,
        z_d_m,
        cfg.safety.robot_position_uncertainty_m,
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
    table: StoppingTable | None = None,
    hand_rule: bool = False,
) -> str:
    terms = separation_at(cfg, fraction, v_h_mps, t_r_s, c_m, z_d_m, model, table)
    speed_note = ""
    if hand_rule:
        # ISO 13855's normal approach: 2.0 m/s where S_p is 500 mm or less, the given speed beyond
        hand = separation_at(cfg, fraction, approach_speed_mps(0.0, v_h_mps), t_r_s, c_m, z_d_m, model, table)
        if hand.total_m <= 0.5:
            terms, speed_note = hand, f", v_h = {hand.v_h_mps:.1f} m/s (S_p <= 500 mm)"
        else:
            speed_note = f", v_h = {v_h_mps:.1f} m/s (S_p with 2.0 m/s > 500 mm)"
    v_r, t_s_s = terms.v_r_mps, terms.t_s_s
    return (
        f"{label} v_r = {v_r:.2f} m/s, {model}{speed_note}: T_s = {t_s_s:.3f} s, "
        f"S_h {terms.s_h_m:.3f} + S_r {terms.s_r_m:.3f}"
        f" + S_s {terms.s_s_m:.3f} + C {terms.c_m:.3f} + Z_d {terms.z_d_m:.3f} + Z_r {terms.z_r_m:.3f}"
        f" = S_p {terms.total_m:.3f} m"
    )


def scanner_separation_info(
    cfg: CellConfig, scanner: ScannerConfig, table: StoppingTable | None = None
) -> CheckResult:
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
        f"{full_stop(cfg, table).time_s:.3f} s from full speed, v_h = {v_h} m/s, C = {c_m:.3f} m"
    ]
    for label, fraction in (("V_f", cfg.speeds.normal_fraction), ("V_c", cfg.speeds.warning_fraction)):
        for model in MODELS:
            lines.append(_separation_line(label, fraction, cfg, v_h, t_r_s, c_m, z_d_m, model, table))
    lines.append(
        "measured from the robot's moving part where it is; the ISO 13855 distance above is measured from "
        "the envelope, which already holds the robot's own travel S_r + S_s"
    )
    return CheckResult.info(
        f"ISO/TS 15066 protective separation, {scanner.name} path",
        tuple(lines),
        name="separation_scanner",
        quadrant=scanner.quadrant,
    )


def camera_separation_info(cfg: CellConfig, table: StoppingTable | None = None) -> CheckResult:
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
                table,
                hand_rule=True,
            )
        )
    lines.append(arm_distance_line(cfg))
    lines.append(
        f"camera.enabled = {str(camera.enabled).lower()}; the loop bounds the fraction to the speed whose "
        "S_p fits the measured distance"
    )
    return CheckResult.info(
        "ISO/TS 15066 protective separation, camera loop",
        tuple(lines),
        name="separation_camera",
    )


def arm_distance_line(cfg: CellConfig) -> str:
    """What d is (docs/safety.md 3.1), with one pair worked out by the camera's own function: a joint
    0.3 m straight below the TCP, against the payload's sphere there."""
    robot, joint_radius_m = cfg.robot, cfg.camera.joint_radius_m
    tcp = np.zeros(3)
    payload = Capsules.of(np.array([[tcp, tcp]]), np.array([robot.payload_radius_m]))
    example_m = closest_m(columns_of(np.array([[0.0, 0.0, -0.3]])), payload, joint_radius_m)
    return (
        f"d = closest pair over the arm's capsules (links, tool r {robot.tool_radius_m:g} m, payload r "
        f"{robot.payload_radius_m:g} m) and each valid joint as a sphere of r {joint_radius_m:g} m: "
        f"a joint 0.3 m below the TCP is d = 0.3 - {robot.payload_radius_m:g} - {joint_radius_m:g} = "
        f"{example_m:.3f} m"
    )


def monitoring_check(cfg: CellConfig, table: StoppingTable | None = None) -> CheckResult:
    stop = full_stop(cfg, table)
    needed_s = cfg.robot.reaction_time_s + stop.time_s + 1.0 / cfg.rtde.base_rate_hz + 2 * cfg.scan.period_s
    have_s = cfg.safety.stop_monitoring_s
    lines = (
        f"robot reaction {_ms(cfg.robot.reaction_time_s)} + stopping {_ms(stop.time_s)} ({stop.governs}) + "
        f"1 RTDE period + 2 scans = {_ms(needed_s)}; safety.stop_monitoring_s = {_ms(have_s)}",
    )
    machine: dict[str, Any] = {
        "name": "stop_monitoring",
        "required_mm": None,
        "available_mm": None,
        "terms": {"needed_s": needed_s, "stop_monitoring_s": have_s, "stopping_governs": stop.governs},
    }
    if have_s >= needed_s:
        return CheckResult(
            "SF_SafetyRequest monitoring time",
            lines,
            True,
            f"PASS  margin {_ms(have_s - needed_s)}",
            **machine,
        )
    return CheckResult(
        "SF_SafetyRequest monitoring time",
        lines,
        False,
        f"FAIL  a robot that stops as configured would raise stop_monitoring; needs >= {needed_s:.3f} s",
        **machine,
    )


def runtime_latency_info(
    cfg: CellConfig, scanner: ScannerConfig, table: StoppingTable | None = None
) -> CheckResult:
    """ISO 13855 again with this soft runtime's own worst-case logic latency instead of the PLC's.

    The counted check takes 2 scan periods: the logic latency of the safety PLC the runtime
    stands for. This runtime itself, on a general-purpose OS, only bounds a scan by its
    watchdog: an input change may wait for a scan that runs to just below ``scan.watchdog_s``
    and then be read by another that does too, so 1 period + 2 x the watchdog (a hung scan is
    stopped by the RTDE server's stall fallback within about the same). Not safety-rated either
    way; shown so a user sees what the mirror itself would need as the logic in the loop.
    """
    parts = stopping_parts(cfg, scanner, table)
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
    _, verdict = _verdict(distance, available_mm, parts[-1][1], _governs(parts))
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
    return CheckResult.info(
        f"ISO 13855 with this runtime's own logic latency, {scanner.name}",
        lines,
        name="runtime_latency",
        quadrant=scanner.quadrant,
    )


def _other(quadrant: Quadrant) -> Quadrant:
    return "right" if quadrant == "left" else "left"


def robot_extent_into_m(cfg: CellConfig, quadrant: Quadrant) -> float:
    """How far across the split line into ``quadrant`` the robot can be while that quadrant is occupied:
    the farthest-reaching part (tool with payload, wrist, elbow), its envelope cut by the safety planes
    active then (logic/split_region.py). Positive: that far into the quadrant; negative: short of it."""
    return max(region.extent_m for region in part_regions(cfg, quadrant))


SPLIT_LINE_MODES = ("proposed", "quadrants")  # the robot works on while a quadrant is occupied
_NO_SPLIT_LINE = {
    "traditional": "any occupied protective field stops the robot: nothing moves while a quadrant is "
    "occupied",
    "pfl": "the robot works beside the person under power and force limiting (the pfl section below), "
    "not kept away by the split line",
    "autonomous": "nobody works in the cell while the robot does",
}


def split_line_not_applicable(cfg: CellConfig, quadrant: Quadrant) -> CheckResult:
    """The split line outside the quadrant modes: shown, not counted."""
    return CheckResult.info(
        f"split line, {quadrant} quadrant occupied (not applicable in mode {cfg.cell.mode})",
        (f"cell.mode {cfg.cell.mode}: {_NO_SPLIT_LINE[cfg.cell.mode]}",),
        name="split_line",
        quadrant=quadrant,
    )


DIVIDER_MIN_MM = (
    1000.0  # ISO 13857: a structure lower than this does not restrain the body; it is stepped over
)


def split_line_check(cfg: CellConfig, quadrant: Quadrant, table: StoppingTable | None = None) -> CheckResult:
    """ISO 13855 S = K T + C across the split line for a person in ``quadrant`` (docs/safety.md).

    The line is an entry edge: a person in the quadrant reaches across it (C: ISO 13857's reach, or
    the reach over ``cell.divider``), or steps across it into the other quadrant, which its
    scanner sees only after its response. T: the quadrant's scanner response, 2 scans, 1 RTDE period,
    the robot's reaction and its stop from the speed it may have while the quadrant is occupied (the
    normal fraction: in ``proposed`` the robot works on in the other quadrant). K: ISO 13855's rule
    for an approach normal to the line (2000 mm/s where S <= 500 mm, else 1600 mm/s). Available: from
    the line to where the arm can be while the quadrant is occupied, every part (tool with payload,
    wrist, elbow) in its envelope cut by the safety planes active then (logic/split_region.py).

    A divider of 1000 mm or more is a fixed guard: nobody steps across it, and the hand reaching over
    it meets planes already in force (they are active within T_plane of the person's detection, long
    before the person can walk from the field's edge to the robot); T is what remains of T_plane
    when the person arrives, normally 0, and C is ISO 13857's reach over the divider."""
    scanners = [scanner for scanner in cfg.scanners if scanner.quadrant == quadrant]
    response_s = max((scanner.response_time_s for scanner in scanners), default=0.0)
    speed_mps = cfg.speeds.full_tcp_mps * cfg.speeds.normal_fraction
    stop = full_stop(cfg, table, speed_mps)
    regions = part_regions(cfg, quadrant)
    hazard_top_mm = max(region.top_m for region in regions) * 1e3
    divider_mm = cfg.cell.divider.height_m * 1e3
    parts = [
        (f"{quadrant} scanner response", response_s),
        ("2 scan periods", 2.0 * cfg.scan.period_s),
        ("1 RTDE period", 1.0 / cfg.rtde.base_rate_hz),
        ("robot reaction", cfg.robot.reaction_time_s),
        (f"robot stopping from {speed_mps:.2f} m/s ({stop.governs})", stop.time_s),
    ]
    t_s = chain_s = stopping_performance_s(parts)
    c_mm, c_rule = reach_across_mm(hazard_top_mm, divider_mm)
    if divider_mm >= DIVIDER_MIN_MM:
        # A fixed guard: the person cannot cross the line, only reach over it, against planes that
        # are in force T_plane after their detection; K T counts only the part of T_plane that is
        # left when they can first be at the robot's envelope (none when the field check passes).
        t_plane_s = t_s - stop.time_s
        arrival_s = min((available_distance_m(cfg, s) for s in scanners), default=0.0) * 1e3 / K_WALK_MM_S
        residual_s = max(0.0, t_plane_s - arrival_s)
        k_mm_s = K_HAND_MM_S if K_HAND_MM_S * residual_s + c_mm <= S_HAND_LIMIT_MM else K_WALK_MM_S
        s_mm = k_mm_s * residual_s + c_mm
        t_s = residual_s
        k_rule = (
            f"the divider ({divider_mm:.0f} mm >= {DIVIDER_MIN_MM:.0f} mm) is a fixed guard: the person "
            f"reaches "
            f"over it, nobody crosses it (ISO 13857); the safety planes are in force T_plane = "
            f"{t_plane_s * 1e3:.0f} ms (all of T but the stop) after the person's detection, who needs "
            f"{arrival_s * 1e3:.0f} ms from the protective field's edge to the envelope at 1600 mm/s: "
            f"T = max(0, T_plane - that) = {residual_s * 1e3:.0f} ms, K = {k_mm_s:.0f} mm/s"
        )
    else:
        s_mm, k_mm_s, k_rule = normal_approach_distance_mm(t_s, c_mm)
    s_line = f"S = K T + C = {k_mm_s * t_s:.0f} + {c_mm:.0f} = {s_mm:.0f} mm"
    extent_m = robot_extent_into_m(cfg, quadrant)
    available_mm = -extent_m * 1e3
    other = _other(quadrant)
    governing = max(regions, key=lambda region: region.extent_m)
    lines = [
        f"split line y = {cfg.area.centre_y_m:.3f} m, a person in the {quadrant} quadrant, the robot working "
        f"in the {other}",
        _t_line(parts, chain_s),
        f"C = {c_mm:.0f} mm: {c_rule}",
        k_rule,
        s_line,
    ]
    for region in regions:
        limited = ", ".join(region.planes) if region.planes else "no safety plane"
        where = "into" if region.extent_m > 0 else "short of"
        lines.append(
            f"{region.part} (radius {region.radius_m * 1e3:.0f} mm, reach {region.reach_m:.3f} m, "
            f"{limited}): "
            f"{abs(region.extent_m) * 1e3:.0f} mm {where} the {quadrant} quadrant, top {region.top_m:.2f} m"
        )
    lines.append(f"the {governing.part} governs: available {available_mm:.0f} mm")
    passed = s_mm <= available_mm + 1e-6
    verdict = (
        f"PASS  margin {available_mm - s_mm:.0f} mm"
        if passed
        else f"FAIL  short by {s_mm - available_mm:.0f} mm"
    )
    return CheckResult(
        f"split line, {quadrant} quadrant occupied (ISO 13855 / ISO 13857, safety planes)",
        tuple(lines),
        passed,
        verdict,
        name="split_line",
        quadrant=quadrant,
        required_mm=s_mm,
        available_mm=available_mm,
        terms={
            "T_s": t_s,
            "T_chain_s": chain_s,
            "T_parts_s": dict(parts),
            "K_mm_s": k_mm_s,
            "C_mm": c_mm,
            "S_mm": s_mm,
            "hazard_top_mm": hazard_top_mm,
            "divider_mm": divider_mm,
            "robot_extent_mm": extent_m * 1e3,
            "governing_part": governing.part,
            "part_extent_mm": {region.part: region.extent_m * 1e3 for region in regions},
            "planes": [plane.name for plane in active_while_occupied(cfg, quadrant)],
            "stopping_governs": stop.governs,
        },
    )


def stopping_table_info(cfg: CellConfig, table: StoppingTable) -> CheckResult:
    """The measured table, and which of specified and measured governs at full speed."""
    lines = ["category  speed m/s  time s  distance m   (measured from the robot model, monotone in speed)"]
    for row in table.rows:
        lines.append(f"{row.category:>8}  {row.speed_mps:9.2f}  {row.time_s:6.3f}  {row.distance_m:10.4f}")
    stop = full_stop(cfg, table)
    collaborative = full_stop(cfg, table, cfg.speeds.full_tcp_mps * cfg.speeds.warning_fraction)
    lines.append(
        f"zone stop (category {ZONE_STOP_CATEGORY}) from full speed: specified robot.stopping_time_s "
        f"{stop.specified_time_s:.3f} s, measured {stop.measured_time_s:.3f} s: the {stop.governs} governs"
    )
    lines.append(
        f"at V_c = {warning_speed_mps(cfg):.2f} m/s: specified (braking) "
        f"{collaborative.specified_time_s:.3f} s, "
        f"measured {collaborative.measured_time_s:.3f} s: the {collaborative.governs} governs"
    )
    return CheckResult.info(
        "Stopping table (ISO 10218-1 Annex B), the robot model with its payload",
        tuple(lines),
        name="stopping_table",
    )


def warning_speed_mps(cfg: CellConfig) -> float:
    """The TCP speed of the warning zone (full speed x speeds.warning_fraction)."""
    return cfg.speeds.full_tcp_mps * cfg.speeds.warning_fraction


def cell_checks(cfg: CellConfig, table: StoppingTable | None = None) -> list[CheckResult]:
    """Every check of the cell; ``table`` is the measured stopping table (``robot/stopping.py``)."""
    results: list[CheckResult] = []
    if table is not None:
        results.append(stopping_table_info(cfg, table))
    for scanner in cfg.scanners:
        results.append(iso13855_check(cfg, scanner, table))
    for scanner in cfg.scanners:
        results.append(seed_rule_check(cfg, scanner, table))
    results.append(monitoring_check(cfg, table))
    quadrants = sorted({scanner.quadrant for scanner in cfg.scanners}, key=("left", "right").index)
    for quadrant in quadrants:
        if cfg.cell.mode in SPLIT_LINE_MODES:
            results.append(split_line_check(cfg, quadrant, table))
        else:
            results.append(split_line_not_applicable(cfg, quadrant))
    for scanner in cfg.scanners:
        results.append(scanner_separation_info(cfg, scanner, table))
    results.append(camera_separation_info(cfg, table))
    results += [runtime_latency_info(cfg, scanner, table) for scanner in cfg.scanners]
    return results


def json_report(results: list[CheckResult], table: StoppingTable | None) -> dict[str, Any]:
    """``check --json``: the verdicts and the stopping table, machine-readable (docs/safety.md)."""
    counted = [r for r in results if not r.informative]
    return {
        "verdict": "PASS" if all(r.passed for r in counted) else "FAIL",
        "checks": [
            {
                "name": r.name,
                "quadrant": r.quadrant,
                "required_mm": r.required_mm,
                "available_mm": r.available_mm,
                "verdict": "INFO" if r.informative else ("PASS" if r.passed else "FAIL"),
                "terms": r.terms,
            }
            for r in results
        ],
        "stopping": [
            {
                "category": row.category,
                "speed_mps": row.speed_mps,
                "time_s": row.time_s,
                "distance_m": row.distance_m,
            }
            for row in (table.rows if table is not None else ())
        ],
    }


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
