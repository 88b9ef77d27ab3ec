"""The study's figures (matplotlib, headless: ``Figure`` objects, no pyplot state) and report.html.

Every figure is drawn from run records and KPIs (``study/recording.py``, ``study/kpi.py``) and the
config: the velocity profile of one unit with the zone that counts shaded behind it and the
Lyapunov V below (the seed's velocity-profile figure), the KPI bars of the modes (its
benchmarking figure), a top view of the cell (its zone-layout figure), the histogram of the
controller reaction times, and, for a sweep, each KPI against the swept parameter.
``report_html`` embeds them (base64 PNG) with the tables and the config in one offline page.
"""

from __future__ import annotations

import base64
import html as html_text
import io
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from plc_runtime.config.cell import CellConfig
from plc_runtime.config.fields import scanner_field_sets
from plc_runtime.config.scenario import WorkflowConfig
from plc_runtime.study.kpi import ModeKpi, RunKpi, unit_completions
from plc_runtime.study.recording import RunRecord
from plc_runtime.study.summary import MeasuredReaction

MODE_COLOURS = {
    "autonomous": "#7f7f7f",
    "traditional": "#d95f02",
    "proposed": "#1b9e77",
    "pfl": "#7570b3",
    "quadrants": "#e7298a",
}
ZONE_COLOURS = {1: "#ffd92f", 2: "#e41a1c"}  # the seed's: white normal, yellow warning, red danger
V_FLOOR = 1e-10  # V is plotted on a log axis; at rest it is ~0


def _colour(mode: str) -> str:
    return MODE_COLOURS.get(mode, "#1f78b4")


def png(figure: Figure) -> bytes:
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=110, bbox_inches="tight")
    return buffer.getvalue()


def unit_window(record: RunRecord, unit: int) -> tuple[float, float]:
    """From the previous unit's completion (or the task's start) to unit ``unit``'s (1-based)."""
    done = unit_completions(record.events)
    if not done:
        return 0.0, record.info.end_s
    k = min(max(unit, 1), len(done))
    return (done[k - 2] if k >= 2 else 0.0), done[k - 1]


def busiest_unit(record: RunRecord) -> int:
    """The unit in whose window the robot moved longest (the most to see; the first on a tie)."""
    done = unit_completions(record.events)
    best, best_moving = 1, -1
    for unit in range(1, len(done) + 1):
        t0, t1 = unit_window(record, unit)
        moving = sum(1 for r in record.rows if t0 <= r.t_s <= t1 and not r.standstill)
        if moving > best_moving:
            best, best_moving = unit, moving
    return best


def _zone_counted(record: RunRecord, cfg: CellConfig) -> list[int]:
    """Per row, the zone the primary loop uses: the robot's quadrants' (TCP and target) in
    ``proposed`` and ``quadrants``, the worst of both otherwise (no quadrants)."""
    centre = cfg.area.centre_y_m
    counted = []
    for r in record.rows:
        if record.info.mode in ("proposed", "quadrants"):
            tcp = 0 if r.tcp_cell_m[1] >= centre else 1
            counted.append(max(r.zones[tcp], r.zones[r.target_quadrant]))
        else:
            counted.append(max(r.zones))
    return counted


def _shade(axes: Any, t: np.ndarray, zone: np.ndarray, low: float = 0.0, high: float = 1.0) -> None:
    for level, colour in ZONE_COLOURS.items():
        axes.fill_between(
            t,
            low,
            high,
            where=zone == level,
            step="post",
            color=colour,
            alpha=0.35,
            linewidth=0,
            transform=axes.get_xaxis_transform(),
        )


def velocity_profile(record: RunRecord, cfg: CellConfig, unit: int) -> Figure:
    """Three rows: each quadrant's zone and where the robot is; the TCP and commanded speeds over
    the zone that counts; the monitored V and the seed's V (log scale)."""
    t0, t1 = unit_window(record, unit)
    keep = [i for i, r in enumerate(record.rows) if t0 <= r.t_s <= t1]
    figure = Figure(figsize=(10, 6.4))
    zone_axes, speed_axes, v_axes = figure.subplots(
        3, 1, sharex=True, gridspec_kw={"height_ratios": [0.7, 3, 2]}
    )
    if not keep:
        speed_axes.text(0.5, 0.5, "no robot rows in this window", ha="center", transform=speed_axes.transAxes)
        return figure
    rows = [record.rows[i] for i in keep]
    t = np.array([r.t_s for r in rows])
    counted = _zone_counted(record, cfg)
    zone = np.array([counted[i] for i in keep])
    centre = cfg.area.centre_y_m
    for quadrant, (low, high) in enumerate(((0.52, 0.95), (0.05, 0.48))):
        _shade(zone_axes, t, np.array([r.zones[quadrant] for r in rows]), low, high)
        robot_here = np.array([(0 if r.tcp_cell_m[1] >= centre else 1) == quadrant for r in rows])
        zone_axes.fill_between(
            t,
            (low + high) / 2 - 0.04,
            (low + high) / 2 + 0.04,
            where=robot_here,
            step="post",
            color="black",
            linewidth=0,
            transform=zone_axes.get_xaxis_transform(),
        )
    zone_axes.set_yticks([0.735, 0.265], ["left", "right"], fontsize=8)
    zone_axes.set_ylim(0, 1)
    zone_axes.set_title(
        f"Velocity profile: {record.info.mode}, seed {record.info.seed}, unit {unit} "
        f"({t0:.1f} to {t1:.1f} s). Top: each quadrant's zone, black where the TCP is",
        fontsize=10,
    )
    _shade(speed_axes, t, zone)
    _shade(v_axes, t, zone)
    full = cfg.speeds.full_tcp_mps
    speed_axes.plot(t, [r.tcp_speed_mps for r in rows], color="black", linewidth=0.8, label="TCP speed")
    speed_axes.step(
        t,
        [r.speed_scaling * full for r in rows],
        where="post",
        color="#1f78b4",
        linewidth=1.2,
        label="commanded: speed_scaling x full speed",
    )
    speed_axes.set_ylabel("speed (m/s)")
    speed_axes.set_ylim(0, full * 1.12)
    for event in record.events:
        if t0 < event.t_s <= t1 and event.event in ("kit_ready", "assembly_start", "unit_done"):
            for axes in (speed_axes, v_axes):
                axes.axvline(event.t_s, color="#555555", linestyle=":", linewidth=0.9)
            label = event.event.replace("_", " ") + (f" ({event.station})" if event.station else "")
            speed_axes.text(
                event.t_s,
                0.03 * full,
                label,
                rotation=90,
                va="bottom",
                ha="right",
                fontsize=7,
                color="#333333",
            )
    handles = [
        *speed_axes.get_legend_handles_labels()[0],
        _patch(ZONE_COLOURS[1], "warning (zone that counts)"),
        _patch(ZONE_COLOURS[2], "danger (zone that counts)"),
    ]
    speed_axes.legend(handles=handles, loc="upper right", fontsize=7, ncol=2, framealpha=0.9)
    v_axes.semilogy(
        t,
        [max(r.lyapunov_v, V_FLOOR) for r in rows],
        color="#6a3d9a",
        linewidth=1.0,
        label="V = 1/2 e'Kp e + 1/2 e_dot'e_dot (monitored)",
    )
    v_axes.semilogy(
        t,
        [max(r.lyapunov_v_seed, V_FLOOR) for r in rows],
        color="#b15928",
        linewidth=0.8,
        alpha=0.7,
        linestyle="--",
        label="the seed's V = 1/2 e'Kp e + 1/2 e_dot'Kd e_dot",
    )
    violations = [r.t_s for r in rows if r.violation]
    if violations:
        v_axes.plot(
            violations, [V_FLOOR * 10] * len(violations), "x", color="red", label="V rose (violation)"
        )
    v_axes.set_ylabel(f"Lyapunov V (floor {V_FLOOR:g})")
    v_axes.set_xlabel("time (s)")
    v_axes.legend(loc="upper right", fontsize=7, framealpha=0.9)
    speed_axes.set_xlim(t0, t1)
    return figure


def _patch(colour: str, label: str) -> object:
    from matplotlib.patches import Patch

    return Patch(facecolor=colour, alpha=0.3, label=label)


BAR_PANELS = (
    ("ct_mean_s", "cycle time (s)"),
    ("oee", "OEE"),
    ("availability", "availability"),
    ("performance", "performance"),
    ("fr", "flexibility rate"),
    ("rt_controller_ms", "RT controller, simulated (ms)"),
)


def mode_value(mode: ModeKpi, key: str) -> float:
    """A KPI of a mode by its kpi.csv name (the bars and the sweep plots use these)."""
    values = {
        "ct_mean_s": mode.ct_mean_s,
        "oee": mode.oee.oee,
        "availability": mode.oee.availability,
        "performance": mode.oee.performance,
        "quality": mode.oee.quality,
        "fr": mode.fr,
        "rt_controller_ms": mode.rt_controller_ms,
        "stops": mode.stops,
    }
    return values[key]


def _run_values(runs: Sequence[RunKpi], key: str) -> list[float]:
    if key == "ct_mean_s":
        return [ct for run in runs for ct in run.cycle_times_s]
    if key == "rt_controller_ms":
        return [r.total_ms for run in runs for r in run.reactions]
    if key == "fr":
        return [run.fr for run in runs]
    factors = {"oee": lambda r: r.oee.oee, "availability": lambda r: r.oee.availability}
    factors["performance"] = lambda r: r.oee.performance
    return [factors[key](run) for run in runs]


def kpi_bars(modes: Sequence[ModeKpi], runs: dict[str, list[RunKpi]]) -> Figure:
    figure = Figure(figsize=(11, 6))
    grid = figure.subplots(2, 3)
    names = [m.mode for m in modes]
    for axes, (key, title) in zip(grid.flat, BAR_PANELS, strict=True):
        heights, errors = [], []
        for m in modes:
            heights.append(mode_value(m, key))
            spread = [v for v in _run_values(runs.get(m.mode, []), key) if math.isfinite(v)]
            errors.append(float(np.std(spread, ddof=1)) if len(spread) > 1 else 0.0)
        shown = [h if math.isfinite(h) else 0.0 for h in heights]
        axes.bar(names, shown, yerr=errors, capsize=4, color=[_colour(n) for n in names])
        for i, h in enumerate(heights):
            text = "n/a" if not math.isfinite(h) else (f"{h:.1f}" if abs(h) >= 10 else f"{h:.3f}")
            axes.text(i, shown[i] + errors[i], text, ha="center", va="bottom", fontsize=8)
        axes.set_title(title, fontsize=10)
        # five modes' names side by side run into each other at this width: slanted, they do not
        axes.set_xticks(range(len(names)), names, fontsize=8, rotation=25, ha="right", rotation_mode="anchor")
        top = max((h + e for h, e in zip(shown, errors, strict=True)), default=0.0)
        axes.set_ylim(
            0, max(1.1, top * 1.15) if key not in ("ct_mean_s", "rt_controller_ms") else top * 1.15 + 1e-9
        )
    figure.suptitle(
        "KPIs by mode (error bars: standard deviation over units for CT, over edges for RT, "
        "over runs otherwise)",
        fontsize=10,
    )
    figure.tight_layout()
    return figure


def cell_layout(cfg: CellConfig, workflow: WorkflowConfig | None, record: RunRecord | None) -> Figure:
    area = cfg.area
    figure = Figure(figsize=(11, 4.2))
    axes = figure.subplots()
    x0, x1 = area.near_x_m, area.near_x_m + area.length_m
    y_low, y_high = area.centre_y_m - area.width_m / 2, area.centre_y_m + area.width_m / 2
    axes.plot([x0, x1, x1, x0, x0], [y_low, y_low, y_high, y_high, y_low], color="black", linewidth=0.8)
    for scanner in cfg.scanners:
        field_set = scanner_field_sets(scanner, area)[0]
        for polygon in field_set.warning_fields:
            xs, ys = zip(*polygon.points_m, strict=True)
            axes.fill(xs, ys, color=ZONE_COLOURS[1], alpha=0.35, linewidth=0)
        for polygon in field_set.protective_fields:
            xs, ys = zip(*polygon.points_m, strict=True)
            axes.fill(xs, ys, color=ZONE_COLOURS[2], alpha=0.25, linewidth=0)
        mount = scanner.mount
        axes.plot(mount.x_m, mount.y_m, "s", color="#444444", markersize=5)
        axes.annotate(
            scanner.name, (mount.x_m, mount.y_m), fontsize=7, xytext=(3, 3), textcoords="offset points"
        )
    axes.axhline(area.centre_y_m, color="black", linestyle="--", linewidth=0.8)
    axes.text(x1, area.centre_y_m + 0.02, "left quadrant", ha="right", va="bottom", fontsize=8)
    axes.text(x1, area.centre_y_m - 0.02, "right quadrant", ha="right", va="top", fontsize=8)
    base = cfg.robot.base
    reach = cfg.robot.reach_m + cfg.robot.tool_length_m
    angles = np.linspace(0, 2 * math.pi, 200)
    axes.plot(
        base.x_m + reach * np.cos(angles),
        base.y_m + reach * np.sin(angles),
        ":",
        color="#444444",
        linewidth=0.8,
        label="hazard zone (reach + tool)",
    )
    axes.plot(base.x_m, base.y_m, "o", color="black", label="robot base")
    for name in ("left", "right"):
        work = getattr(cfg.task, name)
        points = [work.pick, *(b.at for b in work.bins)]
        axes.plot([p.x_m for p in points], [p.y_m for p in points], ".", color="#1f78b4", markersize=5)
        axes.plot(work.handover.x_m, work.handover.y_m, "D", color="#1f78b4", markersize=4)
    if workflow is not None:
        for quadrant in (0, 1):
            x, y = workflow.station_xy(quadrant, area.centre_y_m)
            axes.plot(x, y, "^", color="#6a3d9a", markersize=7)
        axes.plot(
            workflow.wait_x_m,
            workflow.wait_y_m,
            "v",
            color="#6a3d9a",
            markersize=7,
            label="operator: stations, wait",
        )
    if record is not None and record.rows:
        people = np.array(record.person_xy)
        axes.plot(
            people[:, 0], people[:, 1], color="#6a3d9a", linewidth=0.9, alpha=0.8, label="person's path"
        )
        axes.plot(
            [r.tcp_cell_m[0] for r in record.rows],
            [r.tcp_cell_m[1] for r in record.rows],
            color="black",
            linewidth=0.5,
            alpha=0.7,
            label="TCP path",
        )
    axes.fill([], [], color=ZONE_COLOURS[1], alpha=0.35, label="warning fields")
    axes.fill([], [], color=ZONE_COLOURS[2], alpha=0.25, label="protective fields")
    axes.set_aspect("equal")
    axes.set_xlabel("x (m): from the robot towards the operator")
    axes.set_ylabel("y (m)")
    axes.set_xlim(min(x0, base.x_m - reach) - 0.1, max(x1, workflow.wait_x_m if workflow else x1) + 0.3)
    axes.set_ylim(min(y_low, base.y_m - reach) - 0.1, max(y_high, base.y_m + reach) + 0.1)
    axes.legend(loc="upper center", bbox_to_anchor=(0.5, -0.18), ncol=4, fontsize=8)
    title = f"Cell {cfg.cell.name}: fields (set 0), quadrants"
    if record is not None:
        title += f"; paths of the {record.info.mode} run, seed {record.info.seed}"
    axes.set_title(title, fontsize=10)
    return figure


def reaction_histogram(modes: Sequence[ModeKpi], measured: MeasuredReaction | None) -> Figure:
    figure = Figure(figsize=(8, 4))
    axes = figure.subplots()
    values = [v for m in modes for v in m.reaction_ms] + (list(measured.total_ms) if measured else [])
    top = max(values, default=1.0)
    bins = [0.5 * k for k in range(int(top / 0.5) + 2)]
    for m in modes:
        if m.reaction_ms:
            label = f"{m.mode}, simulated: {len(m.reaction_ms)} edges, mean {m.rt_controller_ms:.2f} ms"
            axes.hist(
                m.reaction_ms, bins=bins, histtype="step", linewidth=1.5, color=_colour(m.mode), label=label
            )
    if measured is not None and measured.total_ms:
        label = f"measured over real sockets: {len(measured.total_ms)} edges, mean {measured.mean_ms:.2f} ms"
        axes.hist(measured.total_ms, bins=bins, color="#999999", alpha=0.5, label=label)
    if not values:
        axes.text(
            0.5, 0.5, "no reaction to a scanner edge in these runs", ha="center", transform=axes.transAxes
        )
    axes.set_xlabel("controller part of the reaction time: scanner output edge -> robot client (ms)")
    axes.set_ylabel("edges")
    if values:
        axes.legend(fontsize=8)
    axes.set_title("Controller reaction times (the scanner's response time comes before)", fontsize=10)
    return figure


@dataclass(frozen=True)
class SweepPoint:
    """One combination of swept values and the modes' KPIs there."""

    values: tuple[str, ...]  # as given, one per key
    modes: tuple[ModeKpi, ...]


def _as_number(text: str) -> float | None:
    try:
        return float(text)
    except ValueError:
        return None


def sweep_figure(keys: Sequence[str], points: Sequence[SweepPoint], kpi: str, title: str) -> Figure:
    """KPI against the first key; one line per mode (and per value of the second key)."""
    figure = Figure(figsize=(7, 4))
    axes = figure.subplots()
    first = list(dict.fromkeys(p.values[0] for p in points))
    numeric = all(_as_number(v) is not None for v in first)
    position: dict[str, float] = {
        v: (_as_number(v) or 0.0) if numeric else float(i) for i, v in enumerate(first)
    }
    seconds = list(dict.fromkeys(p.values[1] for p in points)) if len(keys) > 1 else [""]
    styles = ["-", "--", ":", "-."]
    modes = list(dict.fromkeys(m.mode for p in points for m in p.modes))
    for j, second in enumerate(seconds):
        for mode in modes:
            xs: list[float] = []
            ys: list[float] = []
            for p in points:
                if len(keys) > 1 and p.values[1] != second:
                    continue
                found = next((m for m in p.modes if m.mode == mode), None)
                if found is not None:
                    xs.append(position[p.values[0]])
                    ys.append(mode_value(found, kpi))
            label = mode + (f", {keys[1]} = {second}" if len(keys) > 1 else "")
            axes.plot(xs, ys, styles[j % len(styles)], marker="o", color=_colour(mode), label=label)
    if not numeric:
        axes.set_xticks(range(len(first)), first)
    axes.set_xlabel(keys[0])
    axes.set_ylabel(title)
    axes.legend(fontsize=8)
    axes.set_title(f"{title} against {keys[0]}", fontsize=10)
    return figure


PAGE_STYLE = """
body { font-family: sans-serif; margin: 2em auto; max-width: 1150px; color: #222; }
table { border-collapse: collapse; margin: 0.5em 0 1em; font-size: 0.9em; }
th, td { border: 1px solid #bbb; padding: 3px 7px; text-align: left; }
th { background: #eee; }
.note { font-size: 0.85em; color: #444; max-width: 60em; }
pre { background: #f6f6f6; padding: 0.7em; font-size: 0.8em; overflow-x: auto; }
figure { margin: 1em 0; } figcaption { font-size: 0.85em; color: #444; }
img { max-width: 100%; }
"""


def report_html(
    title: str,
    intro: Sequence[str],
    tables_html: str,
    figures: Sequence[tuple[str, bytes]],
    configs: Sequence[tuple[str, str]],
) -> str:
    """One self-contained page: no external file, script or font; the PNGs are data URIs."""
    parts = [
        "<!DOCTYPE html>",
        "<html lang='en'><head><meta charset='utf-8'>",
        f"<title>{html_text.escape(title)}</title><style>{PAGE_STYLE}</style></head><body>",
        f"<h1>{html_text.escape(title)}</h1>",
        *(f"<p>{html_text.escape(line)}</p>" for line in intro),
        tables_html,
        "<h2>Figures</h2>",
    ]
    for caption, data in figures:
        encoded = base64.b64encode(data).decode("ascii")
        parts.append(
            f"<figure><img alt='{html_text.escape(caption)}' src='data:image/png;base64,{encoded}'>"
            f"<figcaption>{html_text.escape(caption)}</figcaption></figure>"
        )
    parts.append("<h2>Configuration used</h2>")
    for name, text in configs:
        parts.append(f"<h3>{html_text.escape(name)}</h3><pre>{html_text.escape(text)}</pre>")
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"
