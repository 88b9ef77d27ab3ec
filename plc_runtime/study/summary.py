"""The study's tables: kpi.csv, and the tables of kpi.md and report.html from the same rows.

A ``Table`` is a title, headers and rows of text; ``markdown`` and ``html`` render a list of them,
so the two files can never disagree. The seed's own figures (Katyara et al., section V: against
traditional HRC, CT -96 s / -62 %, RT -3.25 ms / -29 %, FR +7 %, OEE +4.5 %) appear here only as
the seed's, in their own labelled column; every other number comes from the runs.
"""

from __future__ import annotations

import html as html_text
import json
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from plc_runtime.config.schema import ConfigError
from plc_runtime.study.kpi import ModeKpi, percentile

SEED_CLAIMS = {  # the seed's results section, proposed against traditional HRC (no formulas given)
    "ct": "-96 s (-62 %)",
    "rt": "-3.25 ms (-29 %)",
    "fr": "+7 %",
    "oee": "+4.5 %",
}
SEED_SOURCE = "seed (Katyara et al., sec. V)"

CSV_COLUMNS = (
    "mode", "units", "ct_mean_s", "ct_std_s", "oee", "availability", "performance", "quality", "fr",
    "rt_sensor_ms", "rt_controller_ms", "stops",
    "runs", "units_done_mean", "complete_runs", "ct_first_s", "makespan_s", "ideal_ct_s",
    "rt_controller_p99_ms", "rt_input_ms", "rt_rtde_ms", "reactions", "rt_controller_measured_ms",
    "rt_controller_measured_p99_ms", "time_full_s", "time_reduced_s", "time_stopped_s", "robot_wait_s",
    "fr_raw", "warmup_units", "planned_s", "breakdown_s", "operator_wait_s", "robot_wait_operator_s",
    "ct_all_mean_s", "shift_s",
)  # fmt: skip


@dataclass(frozen=True)
class MeasuredReaction:
    """The controller part measured over real sockets (benchmarks/robot_reaction.py's file)."""

    source: str  # the file and the config entry used
    total_ms: tuple[float, ...]

    @property
    def mean_ms(self) -> float:
        return sum(self.total_ms) / len(self.total_ms) if self.total_ms else math.nan

    @property
    def p99_ms(self) -> float:
        return percentile(self.total_ms, 99)


@dataclass(frozen=True)
class Table:
    title: str
    headers: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]
    note: str = ""


def number(value: float, digits: int = 3) -> str:
    if not math.isfinite(value):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
    return f"{value:.{digits}f}"


def ratio(value: float) -> str:
    """A ratio (OEE and its factors, FR) with 6 significant digits; nan where it does not exist."""
    if not math.isfinite(value):
        return number(value)
    return f"{value:.6g}"


def csv_text(modes: Sequence[ModeKpi], measured: MeasuredReaction | None) -> str:
    lines = [",".join(CSV_COLUMNS)]
    for m in modes:
        values = (
            m.mode,
            str(m.units),
            number(m.ct_mean_s),
            number(m.ct_std_s),
            ratio(m.oee.oee),
            ratio(m.oee.availability),
            ratio(m.oee.performance),
            ratio(m.oee.quality),
            ratio(m.fr),
            number(m.rt_sensor_ms),
            number(m.rt_controller_ms),
            number(m.stops, 2),
            str(m.runs),
            number(m.units_done_mean, 2),
            str(m.complete_runs),
            number(m.ct_first_s),
            number(m.makespan_s),
            number(m.ideal_ct_s),
            number(m.rt_controller_p99_ms),
            number(m.rt_input_ms),
            number(m.rt_rtde_ms),
            str(m.reactions),
            number(measured.mean_ms if measured else math.nan),
            number(measured.p99_ms if measured else math.nan),
            number(m.levels.full_s),
            number(m.levels.reduced_s),
            number(m.levels.stopped_s),
            number(m.robot_wait_s),
            ratio(m.fr_raw),
            str(m.warmup_units),
            number(m.planned_s),
            number(m.breakdown_s),
            number(m.operator_wait_s),
            number(m.robot_wait_operator_s),
            number(m.ct_all_mean_s),
            number(m.shift_s),
        )
        lines.append(",".join(values))
    return "\n".join(lines) + "\n"


def _change(new: float, old: float, digits: int, unit: str, points: bool) -> tuple[str, str]:
    """(absolute change, relative change) of ``new`` against ``old``; fractions as points."""
    if not (math.isfinite(new) and math.isfinite(old)):
        return "nan", "nan"
    delta = new - old
    absolute = f"{delta * 100:+.1f} points" if points else f"{delta:+.{digits}f}{unit}"
    relative = f"{100 * delta / old:+.1f} %" if old != 0 else "nan"
    return absolute, relative


def _share(seconds: float, total_s: float) -> str:
    return f"{number(seconds, 1)} ({100 * seconds / total_s:.0f} %)" if total_s > 0 else number(seconds, 1)


def result_tables(
    modes: Sequence[ModeKpi], measured: MeasuredReaction | None, quality_note: str
) -> list[Table]:
    by_mode = {m.mode: m for m in modes}
    headers: tuple[str, ...] = (
        "mode", "units", "CT mean +- std (s)", "OEE", "availability", "performance", "quality", "FR",
        "FR raw", "RT sensor (ms)", "RT controller, simulated (ms)",
    )  # fmt: skip
    if measured is not None:
        headers += ("RT controller, measured (ms)",)
    headers += ("stops per run",)
    rows = []
    for m in modes:
        row: tuple[str, ...] = (
            m.mode,
            (f"{m.units} x {m.runs} runs" if m.units else f"shift x {m.runs} runs ({m.units_done_mean:.1f} "
             "steady-state units per run)")
            + (f", {m.warmup_units} warm-up" if m.warmup_units else "")
            + ("" if m.complete_runs == m.runs else f" ({m.complete_runs} complete)"),
            f"{number(m.ct_mean_s, 1)} +- {number(m.ct_std_s, 1)}",
            ratio(m.oee.oee),
            ratio(m.oee.availability),
            ratio(m.oee.performance),
            ratio(m.oee.quality),
            ratio(m.fr),
            ratio(m.fr_raw),
            number(m.rt_sensor_ms, 1),
            f"{number(m.rt_controller_ms, 2)} (p99 {number(m.rt_controller_p99_ms, 2)})",
        )
        if measured is not None:
            row += (f"{number(measured.mean_ms, 2)} (p99 {number(measured.p99_ms, 2)})",)
        rows.append((*row, number(m.stops, 1)))
    tables = [Table("Results", headers, tuple(rows), quality_note)]
    proposed, traditional = by_mode.get("proposed"), by_mode.get("traditional")
    if proposed is not None and traditional is not None:
        compare = []
        for key, name, new, old, digits, unit, points in (
            ("ct", "CT (s)", proposed.ct_mean_s, traditional.ct_mean_s, 1, " s", False),
            (
                "rt",
                "RT controller (ms)",
                proposed.rt_controller_ms,
                traditional.rt_controller_ms,
                2,
                " ms",
                False,
            ),
            ("fr", "FR", proposed.fr, traditional.fr, 3, "", True),
            ("oee", "OEE", proposed.oee.oee, traditional.oee.oee, 3, "", True),
        ):
            absolute, relative = _change(new, old, digits, unit, points)
            compare.append(
                (name, number(old, digits), number(new, digits), absolute, relative, SEED_CLAIMS[key])
            )
        tables.append(
            Table(
                "Proposed against traditional, beside the seed",
                ("KPI", "traditional", "proposed", "change", "relative change", SEED_SOURCE),
                tuple(compare),
                "The seed gives neither its formulas nor whether its FR and OEE gains are points or "
                "relative; its figures are quoted, ours are computed from the runs (docs/kpi.md).",
            )
        )
    tables.append(
        Table(
            "Bottleneck (mean per run, steady-state units, s)",
            ("mode", "operator waited for the robot", "robot waited for the operator", "bottleneck"),
            tuple(
                (
                    m.mode,
                    number(m.operator_wait_s, 1),
                    number(m.robot_wait_operator_s, 1),
                    _bottleneck(m.operator_wait_s, m.robot_wait_operator_s, m.mode),
                )
                for m in modes
            ),
            "From the workflow events, per unit (the run folders' workflow.jsonl; per-unit lines in "
            "bottleneck.csv): the operator, free, waits for a kit that is not ready or whose quadrant the "
            "robot has not left; the robot, with kits left to begin, waits while both stations hold a kit.",
        )
    )
    stop_rows = [
        (m.mode, cause, number(count, 2), number(seconds, 2))
        for m in modes
        for cause, (count, seconds) in m.stops_by_cause.items()
    ]
    tables.append(
        Table(
            "Stops by cause (mean per run)",
            ("mode", "cause (first safety-mode cause of the stop)", "stops", "stopped (s)"),
            tuple(stop_rows) or (("all", "no stops", "0", "0"),),
        )
    )
    level_rows = []
    for m in modes:
        total = m.levels.full_s + m.levels.reduced_s + m.levels.stopped_s
        level_rows.append(
            (
                m.mode,
                _share(m.levels.full_s, total),
                _share(m.levels.reduced_s, total),
                _share(m.levels.stopped_s, total),
                number(m.robot_wait_s, 1),
            )
        )
    tables.append(
        Table(
            "Time at each speed level (mean per run, s)",
            ("mode", "full (NORMAL)", "reduced (REDUCED)", "stopped", "robot waiting for a station"),
            tuple(level_rows),
        )
    )
    reaction_rows = [
        (
            m.mode,
            str(m.reactions),
            number(m.rt_controller_ms, 2),
            number(m.rt_controller_p99_ms, 2),
            number(m.rt_input_ms, 2),
            number(m.rt_rtde_ms, 2),
        )
        for m in modes
    ]
    note = (
        "Simulated: the sum of the modelled delays, per scanner output edge the program reacted to: from "
        "the edge on the wires to the scan that published the reaction (input wait and scan), then to the "
        "robot client's step that received it (the wait for the RTDE cycle; the in-memory transport adds "
        "nothing). The sensor part (the scanner's response time) comes before and is not included."
    )
    if measured is not None:
        note += (
            f" Measured over real sockets in real time: {measured.source}, {len(measured.total_ms)} edges."
        )
    tables.append(
        Table(
            "Controller part of the reaction time (ms)",
            ("mode", "edges", "mean", "p99", "edge -> published", "published -> robot"),
            tuple(reaction_rows),
            note,
        )
    )
    return tables


def _bottleneck(operator_wait_s: float, robot_wait_s: float, mode: str) -> str:
    if mode == "autonomous":
        return "the robot (no operator)"
    if operator_wait_s > robot_wait_s:
        return "the robot"
    if robot_wait_s > operator_wait_s:
        return "the operator"
    return "neither"


def _shown(cell: str) -> str:
    """A table cell for people: a KPI that does not exist (NaN: no person, no edge) reads n/a;
    kpi.csv keeps nan for the tools that read it."""
    return _NAN.sub("n/a", cell)


_NAN = re.compile(r"\bnan\b")


def markdown(tables: Sequence[Table]) -> str:
    out = []
    for table in tables:
        out += [f"## {table.title}", ""]
        out.append("| " + " | ".join(table.headers) + " |")
        out.append("|" + "|".join("---" for _ in table.headers) + "|")
        for row in table.rows:
            out.append("| " + " | ".join(_shown(cell).replace("|", "\\|") for cell in row) + " |")
        if table.note:
            out += ["", table.note]
        out.append("")
    return "\n".join(out)


def html(tables: Sequence[Table]) -> str:
    out = []
    for table in tables:
        out.append(f"<h2>{html_text.escape(table.title)}</h2>")
        out.append("<table><thead><tr>" + "".join(f"<th>{html_text.escape(h)}</th>" for h in table.headers))
        out.append("</tr></thead><tbody>")
        for row in table.rows:
            cells = "".join(f"<td>{html_text.escape(_shown(cell))}</td>" for cell in row)
            out.append(f"<tr>{cells}</tr>")
        out.append("</tbody></table>")
        if table.note:
            out.append(f"<p class='note'>{html_text.escape(table.note)}</p>")
    return "\n".join(out)


def load_measured(path: str, cell_file: str) -> MeasuredReaction:
    """The controller part measured by ``benchmarks/robot_reaction.py`` (its results file, by default
    out/bench_reaction.json): ``{"machine": str, "configs": {CELL_FILE_NAME: {"total_ms": [...], ...}}}``;
    the entry for ``cell_file`` (the name of the study's cell file) is used, or the only one."""
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as exc:
        raise ConfigError([f"{path}: cannot read file: {exc.strerror}"]) from None
    except json.JSONDecodeError as exc:
        raise ConfigError([f"{path}: not JSON: {exc.msg} at line {exc.lineno}"]) from None
    except UnicodeDecodeError:
        raise ConfigError([f"{path}: not JSON: not UTF-8 text"]) from None
    configs = data.get("configs") if isinstance(data, dict) else None
    if not isinstance(configs, dict) or not configs:
        raise ConfigError(
            [f"{path}: configs: must be a mapping of cell file names to measurements, got {configs!r}"]
        )
    name = cell_file if cell_file in configs else (next(iter(configs)) if len(configs) == 1 else None)
    if name is None:
        raise ConfigError(
            [f"{path}: configs: no entry for {cell_file} (the cell), has {', '.join(sorted(configs))}"]
        )
    totals = configs[name].get("total_ms") if isinstance(configs[name], dict) else None
    if not isinstance(totals, list) or not totals or not all(
        isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) and v >= 0 for v in totals
    ):
        raise ConfigError(
            [f"{path}: configs.{name}.total_ms: must be a non-empty list of times >= 0 in ms, got {totals!r}"]
        )
    machine = data.get("machine", "")
    return MeasuredReaction(
        f"{path} [{name}]" + (f", {machine}" if machine else ""), tuple(float(v) for v in totals)
    )
