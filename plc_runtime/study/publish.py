"""Writes a finished study: kpi.csv and kpi.md per point, the figures, report.html; for a sweep
also sweep.csv and one figure per KPI against the swept parameter.

Everything is drawn from the ``StudyResult`` (the runs' KPIs) and, for the figures of one unit and
of the cell, from a run's own files read back (``read_run``), so what the report shows is what
the run folders hold. No wall-clock time goes into the files.
"""

from __future__ import annotations

import shlex
from collections.abc import Sequence
from pathlib import Path

from plc_runtime.config.scenario import ScenarioConfig
from plc_runtime.study.paired import BOOTSTRAP_RESAMPLES, PairedRow, paired_csv, paired_rows
from plc_runtime.study.recording import RunRecord, read_run
from plc_runtime.study.report import (
    BAR_PANELS,
    SweepPoint,
    busiest_unit,
    cell_layout,
    kpi_bars,
    png,
    reaction_histogram,
    report_html,
    sweep_figure,
    velocity_profile,
)
from plc_runtime.study.sensitivity import Sensitivity, sensitivity_csv, tornado_png
from plc_runtime.study.study import PointResult, StudyResult
from plc_runtime.study.summary import (
    CSV_COLUMNS,
    MeasuredReaction,
    Table,
    csv_text,
    html,
    markdown,
    number,
    ratio,
    result_tables,
)

SWEEP_KPIS = (*BAR_PANELS, ("stops", "stops per run"))
FAILS_CHECK = "the cell layout fails plc-runtime check"


def failing_check(point: PointResult) -> bool:
    """Whether any mode's cell fails ``plc-runtime check`` (its counted checks, with the robot's
    measured stopping table as ``check`` takes it)."""
    from plc_runtime.logic.check import cell_checks
    from plc_runtime.robot.stopping import stopping_table

    return any(
        not r.passed
        for cfg in point.cells.values()
        for r in cell_checks(cfg, stopping_table(cfg))
        if not r.informative
    )


def quality_note(scenario: ScenarioConfig) -> str:
    workflow = scenario.workflow
    p = workflow.reject_probability if workflow is not None else 0.0
    if p <= 0.0:
        return "Quality is 1: the scenario configures no reject probability (workflow.reject_probability)."
    return (
        f"Quality = good units / units: the scenario rejects a finished unit with probability {p:g} "
        "(one seeded draw per unit, the same in every mode)."
    )


def intro_lines(result: StudyResult, point: PointResult, command: str, markdown: bool) -> list[str]:
    """What was run: the command, the scenario and cell, units, runs and seeds, the ideal CTs."""
    study = result.study
    code = (lambda text: f"`{text}`") if markdown else (lambda text: text)
    scenario = point.scenario
    workflow = scenario.workflow
    shift_s = workflow.shift_s if workflow is not None else None
    units = workflow.units if workflow is not None else 0
    per_run = (
        f"units until the shift of {shift_s:g} s ends (workflow.shift_s)"
        if shift_s is not None
        else f"{units} units per run"
    )
    seeds = sorted({run.seed for runs in point.runs.values() for run in runs})
    seed_text = f"{seeds[0]}" if len(seeds) == 1 else f"{seeds[0]} to {seeds[-1]}" if seeds else "none"
    cell = next(iter(point.cells.values()), None)
    lines = [
        f"Command: {code(command)}",
        f"Scenario {code(study.scenario)} ({scenario.name}) on the cell {code(cell_file(result, point).name)}"
        + (f" ({cell.cell.name})" if cell is not None else "")
        + f"; {per_run}, {study.runs} run(s) per mode, seeds {seed_text} "
        "(the same seeds in every mode).",
    ]
    if point.point:
        lines.append("Point: " + ", ".join(study.point_items(point.point)))
    ideal = ", ".join(f"{m.mode} {m.ideal_ct_s:.2f} s" for m in point.modes)
    lines.append(
        "OEE's ideal cycle time (one for every HRC mode: the longer of the robot's planned work per unit at "
        "full speed and the operator's mean assembly time; in autonomous the robot's work with the assembly; "
        f"workflow.ideal_ct_s when the scenario sets it): {ideal}."
    )
    incomplete = [
        f"{mode} seed {run.seed} ({run.halted or 'the time limit came first'})"
        for mode, runs in point.runs.items()
        for run in runs
        if not run.complete
    ]
    if incomplete:
        lines.append(
            "Incomplete runs (ended before their last unit; their KPIs cover the units done): "
            + "; ".join(incomplete)
            + "."
        )
    warmup = study.warmup_units
    lines.append(
        f"Steady state: the first {warmup} unit(s) of every run are run and plotted but left out of CT, OEE, "
        "FR and the bottleneck sums; the KPIs cover the time from their completion to the run's end."
        if warmup
        else "No warm-up: the KPIs cover every unit from t = 0."
    )
    lines.append(planned_time_line(point, shift_s, warmup))
    lines.append(
        "OEE's losses: availability loses latched faults and e-stops; performance loses zone stops, reduced "
        "speed and waiting for the operator; quality loses rejects. Between modes OEE therefore follows "
        "throughput (docs/kpi.md)."
    )
    lines.append(
        "Definitions and assumptions: docs/kpi.md. Every number comes from the runs' records, kept in the "
        "run folders under runs/ (journal.jsonl, workflow.jsonl, robot.csv.gz, edges.csv, run.json)."
    )
    return lines


def planned_time_line(point: PointResult, shift_s: float | None, warmup: int) -> str:
    """Which planned time OEE used, and its mean per run."""
    means = ", ".join(f"{m.mode} {m.planned_s:.1f} s" for m in point.modes)
    if shift_s is not None:
        less = f" less the warm-up (from unit {warmup}'s completion to the shift's end)" if warmup else ""
        return (
            f"OEE's planned time is the shift, workflow.shift_s = {shift_s:g} s{less}; "
            f"mean per run: {means}. "
            "Each run makes units until the shift ends; a unit finished by then counts, the one in progress "
            "at the end is no unit (neither good nor a reject) and shows as lost performance."
        )
    return (
        "OEE's planned time is the run's steady-state length (the scenario sets no shift, workflow.shift_s): "
        f"from the warm-up's end to the last unit's completion, or the time limit; mean per run: {means}."
    )


def cell_file(result: StudyResult, point: PointResult) -> Path:
    """The cell file the runs used: ``--cell`` when given, else the scenario's."""
    return Path(result.study.cell) if result.study.cell else point.scenario.cell_path


def _first_record(point: PointResult, preferred: str = "proposed") -> RunRecord | None:
    """Run 0 of the preferred mode (else of the first mode that ran), read from its folder."""
    order = [preferred, *(m for m in point.run_folders if m != preferred)]
    for mode in order:
        folders = point.run_folders.get(mode, [])
        if folders and point.runs.get(mode):
            return read_run(folders[0])
    return None


def _figures(point: PointResult, measured: MeasuredReaction | None) -> list[tuple[str, str, bytes]]:
    """(file name, caption, PNG) of a point's figures."""
    figures: list[tuple[str, str, bytes]] = []
    workflow = point.scenario.workflow
    for mode in point.run_folders:
        if not point.runs.get(mode):
            continue
        mode_record = read_run(point.run_folders[mode][0])
        unit = busiest_unit(mode_record)
        name = "velocity_profile.png" if mode == "proposed" else f"velocity_profile_{mode}.png"
        caption = (
            f"Velocity profile of unit {unit} ({mode}, run 0): TCP speed and commanded speed over the zone "
            "that counts for the robot (white normal, yellow warning, red danger), the Lyapunov V below."
        )
        figures.append((name, caption, png(velocity_profile(mode_record, point.cells[mode], unit))))
    figures.append(
        (
            "kpi_bars.png",
            "The KPIs of the modes (the seed's benchmarking figure).",
            png(kpi_bars(point.modes, point.runs)),
        )
    )
    record = _first_record(point)
    if record is not None:
        cfg = point.cells[record.info.mode]
        caption = "Top view: fields, quadrants, stations, the person's path and the TCP path (run 0)."
        figures.append(("cell_layout.png", caption, png(cell_layout(cfg, workflow, record))))
    caption = "Controller part of the reaction time per scanner edge, simulated" + (
        " and measured over real sockets." if measured is not None else "."
    )
    figures.append(("reaction_times.png", caption, png(reaction_histogram(point.modes, measured))))
    return figures


def _configs(result: StudyResult) -> list[tuple[str, str]]:
    study = result.study
    scenario_path = Path(study.scenario)
    texts = [(f"scenario: {scenario_path}", scenario_path.read_text(encoding="utf-8"))]
    if result.points:
        cell_path = cell_file(result, result.points[0])
        if cell_path.exists():
            texts.append((f"cell: {cell_path.name}", cell_path.read_text(encoding="utf-8")))
    overrides = [*study.overrides, *(f"--sweep {k}={','.join(v)}" for k, v in study.sweep)]
    if overrides:
        texts.append(("overrides (--set, --sweep)", "\n".join(overrides)))
    return texts


def sensitivity_table(sensitivity: Sensitivity) -> Table:
    rows = tuple(
        (
            r.label,
            r.key,
            f"{r.base_value:.6g}",
            f"{r.low_value:.6g}",
            f"{r.high_value:.6g}",
            number(r.low_diff_s, 1),
            number(r.high_diff_s, 1),
            number(r.high_diff_s - r.low_diff_s, 1),
        )
        for r in sorted(sensitivity.rows, key=lambda r: -abs(r.high_diff_s - r.low_diff_s))
    )
    return Table(
        "Sensitivity of CT(proposed) - CT(pfl), one parameter at a time (+-20 %)",
        ("parameter", "key", "value", "at -20 %", "at +20 %", "diff at -20 % (s)", "diff at +20 % (s)",
         "swing (s)"),
        rows,
        f"Base difference {number(sensitivity.base_s, 1)} s (steady-state mean CTs). "
        + sensitivity.size_line()
        + " The tornado chart: tornado.png; the studies: sensitivity/.",
    )  # fmt: skip


def _write_point(
    point: PointResult,
    command: str,
    result: StudyResult,
    measured: MeasuredReaction | None,
    sensitivity: Sensitivity | None = None,
) -> list[Table]:
    folder = point.folder
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "kpi.csv").write_text(csv_text(point.modes, measured), encoding="utf-8")
    paired = paired_rows(point.runs)
    (folder / "paired.csv").write_text(paired_csv(paired), encoding="utf-8")
    (folder / "bottleneck.csv").write_text(bottleneck_csv(point), encoding="utf-8")
    tables = result_tables(point.modes, measured, quality_note(point.scenario))
    tables.insert(1, paired_table(paired, result.study.runs))
    if sensitivity is not None:
        tables.append(sensitivity_table(sensitivity))
    fails = f" ({FAILS_CHECK})" if failing_check(point) else ""
    lines = [
        f"# KPI study: {point.scenario.name}{fails}",
        "",
        *(f"- {line}" for line in intro_lines(result, point, command, markdown=True)),
        "",
    ]
    (folder / "kpi.md").write_text("\n".join(lines) + "\n" + markdown(tables), encoding="utf-8")
    return tables


def paired_table(rows: Sequence[PairedRow], runs: int) -> Table:
    body = tuple(
        (
            r.mode_a,
            r.mode_b,
            r.kpi,
            f"{r.mean_diff:.6g}",
            f"[{number(r.ci_low, 4)}, {number(r.ci_high, 4)}]",
            "nan" if r.rel_change != r.rel_change else f"{100 * r.rel_change:+.1f} %",
        )
        for r in rows
    )
    return Table(
        "Paired differences (mode a - mode b, run k against run k: the same seeds)",
        ("mode a", "mode b", "KPI", "mean difference", "95 % CI", "relative change"),
        body or (("-", "-", "-", "no pair of modes", "-", "-"),),
        f"95 % confidence intervals by the percentile bootstrap over the {runs} paired runs "
        f"({BOOTSTRAP_RESAMPLES} resamples, fixed seed; nan with one run). A KPI undefined in a mode "
        "(FR without a person) has no row. The same rows: paired.csv.",
    )


def bottleneck_csv(point: PointResult) -> str:
    """One line per unit of every run: who waited for whom (kpi.UnitWait)."""
    lines = ["mode,seed,unit,steady_state,operator_wait_s,robot_wait_s"]
    for mode, runs in point.runs.items():
        for run in runs:
            for w in run.waits:
                steady = int(w.unit > run.warmup_units)
                lines.append(
                    f"{mode},{run.seed},{w.unit},{steady},{w.operator_wait_s:.3f},{w.robot_wait_s:.3f}"
                )
    return "\n".join(lines) + "\n"


def sweep_table(result: StudyResult) -> Table:
    keys = tuple(key for key, _ in result.study.sweep)
    rows = []
    for point in result.points:
        for m in point.modes:
            rows.append(
                (
                    *point.point,
                    m.mode,
                    f"{number(m.ct_mean_s, 1)} +- {number(m.ct_std_s, 1)}",
                    ratio(m.oee.oee),
                    ratio(m.oee.availability),
                    ratio(m.oee.performance),
                    ratio(m.fr),
                    number(m.rt_controller_ms, 2),
                    number(m.stops, 1),
                )
            )
    headers = (
        *keys,
        "mode",
        "CT (s)",
        "OEE",
        "availability",
        "performance",
        "FR",
        "RT controller (ms)",
        "stops",
    )
    return Table("Sweep", headers, tuple(rows), "Each point's full tables: points/<key=value>/kpi.md.")


def sweep_csv(result: StudyResult, measured: MeasuredReaction | None) -> str:
    keys = [key for key, _ in result.study.sweep]
    lines = [",".join([*keys, *CSV_COLUMNS])]
    for point in result.points:
        body = csv_text(point.modes, measured).splitlines()[1:]
        lines += [",".join([*point.point, row]) for row in body]
    return "\n".join(lines) + "\n"


def publish(
    result: StudyResult,
    command: str,
    measured: MeasuredReaction | None,
    sensitivity: Sensitivity | None = None,
) -> list[Path]:
    """Write every output of the study; returns the files of the top folder. With ``sensitivity``
    also sensitivity.csv and tornado.png, and its table in kpi.md and report.html (of the first
    point: the one it ran around)."""
    out = Path(result.study.out)
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    sensitivity_figure: list[tuple[str, bytes]] = []
    if sensitivity is not None:
        body = sensitivity_csv(sensitivity.base_s, sensitivity.rows, sensitivity.runs, sensitivity.units or 0)
        (out / "sensitivity.csv").write_text(body, encoding="utf-8")
        tornado = tornado_png(sensitivity.base_s, sensitivity.rows)
        (out / "tornado.png").write_bytes(tornado)
        written += [out / "sensitivity.csv", out / "tornado.png"]
        caption = "One-at-a-time sensitivity (+-20 %) of CT(proposed) - CT(pfl). " + sensitivity.size_line()
        sensitivity_figure.append((caption, tornado))
    point_tables = [
        (_write_point(p, command, result, measured, sensitivity if i == 0 else None), p)
        for i, p in enumerate(result.points)
    ]
    title = f"KPI study: {result.points[0].scenario.name}" if result.points else "KPI study"
    if result.points and failing_check(result.points[0]):
        title += f" ({FAILS_CHECK})"
    if not result.study.sweep:
        tables, point = point_tables[0]
        figures = _figures(point, measured)
        for name, _, data in figures:
            (out / name).write_bytes(data)
            written.append(out / name)
        page = report_html(
            title,
            intro_lines(result, point, command, markdown=False),
            html(tables),
            [(caption, data) for _, caption, data in figures] + sensitivity_figure,
            _configs(result),
        )
        (out / "report.html").write_text(page, encoding="utf-8")
        return [out / "kpi.csv", out / "paired.csv", out / "kpi.md", *written, out / "report.html"]
    keys = [key for key, _ in result.study.sweep]
    points = [SweepPoint(p.point, tuple(p.modes)) for p in result.points]
    sweep_figures: list[tuple[str, bytes]] = []
    for kpi, label in SWEEP_KPIS:
        name = f"sweep_{kpi}.png"
        data = png(sweep_figure(keys, points, kpi, label))
        (out / name).write_bytes(data)
        written.append(out / name)
        sweep_figures.append((f"{label} against {keys[0]}", data))
    (out / "sweep.csv").write_text(sweep_csv(result, measured), encoding="utf-8")
    table = sweep_table(result)
    top_tables = [table] + ([sensitivity_table(sensitivity)] if sensitivity is not None else [])
    sweep_figures += sensitivity_figure
    first = result.points[0]
    # the whole sweep's intro: the first point's lines without its own point line
    lines = [
        line for line in intro_lines(result, first, command, markdown=True) if not line.startswith("Point:")
    ]
    intro = [f"- {line}" for line in lines]
    (out / "kpi.md").write_text(
        "\n".join([f"# {title} (sweep)", "", *intro, "", ""]) + markdown(top_tables), encoding="utf-8"
    )
    per_point = "".join(
        f"<h2>Point {' '.join(p.point)}</h2>" + html(tables).replace("<h2>", "<h3>").replace("</h2>", "</h3>")
        for tables, p in point_tables
    )
    page = report_html(
        f"{title} (sweep)",
        intro_lines(result, first, command, markdown=False),
        html(top_tables) + per_point,
        sweep_figures,
        _configs(result),
    )
    (out / "report.html").write_text(page, encoding="utf-8")
    return [out / "sweep.csv", out / "kpi.md", *written, out / "report.html"]


def command_line(argv: Sequence[str]) -> str:
    return "plc-runtime kpi " + " ".join(shlex.quote(a) for a in argv)
