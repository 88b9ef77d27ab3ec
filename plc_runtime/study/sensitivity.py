"""One-at-a-time sensitivity of the proposed-vs-pfl CT difference (``kpi --sensitivity``), and its tornado.

Each parameter that drives CT is set to 80 % and to 120 % of its value in the scenario and cell
(the others at theirs), and the study reruns ``proposed`` and ``pfl`` with the same seeds and
warm-up, at the study's runs and units or fewer (``kpi --sensitivity-runs``, ``--sensitivity-units``:
the 11 two-mode studies cost about 4.4 times the five-mode study at the same size); the KPI is
mean CT(proposed) - mean CT(pfl) over the steady-state units. The report says what it ran at. The reach
frequency is 1 / ``workflow.reach_every_s``, so +20 % frequency is ``reach_every_s / 1.2``.
"Collaborative speed" is ``speeds.warning_fraction`` (V_c: the warning zone's speed of
proposed, quadrants and traditional); pfl's own speed comes from ISO/TS 15066 Annex A
(``logic/collaborative.py``) and is not a parameter. Writes sensitivity.csv and tornado.png.
"""

from __future__ import annotations

import io
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TextIO

from plc_runtime.config.cell import CellConfig
from plc_runtime.config.scenario import ScenarioConfig
from plc_runtime.study.study import Study, StudyResult, run_study

STEP = 0.2  # +-20 %
SENSITIVITY_MODES = ("proposed", "pfl")


@dataclass(frozen=True, slots=True)
class Parameter:
    label: str
    key: str  # a --set key: scenario key, or cell.KEY
    inverse: bool = False  # the parameter is 1 / the key (a frequency given as a period)


PARAMETERS = (
    Parameter("assembly time", "workflow.assembly_s"),
    Parameter("walk speed", "workflow.walk_speed_mps"),
    Parameter("reach frequency", "workflow.reach_every_s", inverse=True),
    Parameter("collaborative speed V_c", "cell.speeds.warning_fraction"),
    Parameter("camera warning distance", "cell.camera.warning_distance_m"),
)


@dataclass(frozen=True, slots=True)
class SensitivityRow:
    label: str
    key: str
    base_value: float
    low_value: float  # the key's value at -20 % of the parameter
    high_value: float  # ... at +20 %
    low_diff_s: float  # CT(proposed) - CT(pfl) there
    high_diff_s: float


@dataclass(frozen=True)
class Sensitivity:
    """The one-at-a-time study as it ran: the base difference, one row per parameter, and its size."""

    base_s: float
    rows: tuple[SensitivityRow, ...]
    runs: int  # per mode and setting
    units: int | None  # per run (None: the scenario's; with a shift, units until it ends)
    warmup_units: int
    seeds: tuple[int, ...]

    def size_line(self) -> str:
        units = f"{self.units} units" if self.units is not None else "the scenario's units (or shift)"
        first, last = (self.seeds[0], self.seeds[-1]) if self.seeds else (0, -1)
        seeds = f"seed {first}" if first == last else f"seeds {first} to {last}" if self.seeds else "no seeds"
        studies = 1 + 2 * len(self.rows)
        return (
            f"The sensitivity ran {studies} two-mode studies (proposed and pfl) at {self.runs} run(s) per "
            f"mode and setting, {units} per run, {self.warmup_units} warm-up, {seeds}."
        )


def base_value(parameter: Parameter, scenario: ScenarioConfig, cfg: CellConfig) -> float:
    """The key's value in the loaded scenario (workflow.*) or cell (cell.*)."""
    root: object = cfg if parameter.key.startswith("cell.") else scenario
    path = parameter.key.removeprefix("cell.").split(".")
    for name in path:
        root = getattr(root, name)
    if not isinstance(root, int | float):
        raise ValueError(f"{parameter.key}: not a number")
    return float(root)


def perturbed(parameter: Parameter, value: float, factor: float) -> float:
    """The key's value for the parameter at ``factor`` x its value."""
    return value / factor if parameter.inverse else value * factor


def ct_difference_s(result: StudyResult) -> float:
    modes = {m.mode: m for m in result.points[0].modes}
    if "proposed" not in modes or "pfl" not in modes:
        return math.nan
    return modes["proposed"].ct_mean_s - modes["pfl"].ct_mean_s


def run_sensitivity(
    study: Study,
    scenario: ScenarioConfig,
    cfg: CellConfig,
    stream: TextIO,
    show_progress: bool,
    runs: int | None = None,
    units: int | None = None,
) -> Sensitivity:
    """Every study into ``study.out``/sensitivity/, at ``runs`` runs and ``units`` units (None: the
    study's)."""
    out = Path(study.out) / "sensitivity"
    base_study = replace(
        study,
        modes=SENSITIVITY_MODES,
        sweep=(),
        out=str(out / "base"),
        traces=False,
        runs=runs if runs is not None else study.runs,
        units=units if units is not None else study.units,
    )
    first = run_study(base_study, stream, show_progress)
    base = ct_difference_s(first)
    seeds = tuple(sorted({run.seed for runs_of in first.points[0].runs.values() for run in runs_of}))
    rows = []
    for parameter in PARAMETERS:
        value = base_value(parameter, scenario, cfg)
        diffs, values = [], []
        for factor in (1.0 - STEP, 1.0 + STEP):
            key_value = perturbed(parameter, value, factor)
            item = f"{parameter.key}={key_value:.6g}"
            folder = out / f"{parameter.key}={key_value:.6g}"
            spec = replace(base_study, overrides=(*study.overrides, item), out=str(folder))
            diffs.append(ct_difference_s(run_study(spec, stream, show_progress)))
            values.append(key_value)
        rows.append(SensitivityRow(parameter.label, parameter.key, value, values[0], values[1], *diffs))
    return Sensitivity(
        base, tuple(rows), base_study.runs, base_study.units, base_study.warmup_units, seeds
    )


def sensitivity_csv(base_s: float, rows: Sequence[SensitivityRow], runs: int = 0, units: int = 0) -> str:
    """One line per parameter; ``runs`` and ``units`` are what each study ran at (0 units: the
    scenario's, or its shift)."""
    lines = ["parameter,key,base_value,low_value,high_value,base_diff_s,low_diff_s,high_diff_s,runs,units"]
    for r in rows:
        lines.append(
            f"{r.label},{r.key},{r.base_value:.6g},{r.low_value:.6g},{r.high_value:.6g},"
            f"{base_s:.6g},{r.low_diff_s:.6g},{r.high_diff_s:.6g},{runs},{units}"
        )
    return "\n".join(lines) + "\n"


def tornado_png(base_s: float, rows: Sequence[SensitivityRow]) -> bytes:
    """The tornado chart: per parameter a bar from the difference at -20 % to the one at +20 %,
    the widest on top, around the base difference."""
    from matplotlib.figure import Figure

    ordered = sorted(rows, key=lambda r: abs(r.high_diff_s - r.low_diff_s))
    figure = Figure(figsize=(7.5, 0.6 * len(rows) + 1.6))
    axes = figure.add_subplot()
    for i, r in enumerate(ordered):
        axes.barh(i, r.low_diff_s - base_s, left=base_s, color="#1f78b4", label="-20 %" if i == 0 else None)
        axes.barh(i, r.high_diff_s - base_s, left=base_s, color="#e31a1c", label="+20 %" if i == 0 else None)
    axes.axvline(base_s, color="black", linewidth=1)
    axes.set_yticks(range(len(ordered)), [r.label for r in ordered])
    axes.set_xlabel("CT(proposed) - CT(pfl), s (steady state)")
    axes.set_title("One-at-a-time sensitivity, +-20 % each")
    axes.legend(loc="lower right")
    figure.tight_layout()
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=110, metadata={"Software": None})
    return buffer.getvalue()
