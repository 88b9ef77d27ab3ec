"""The KPI study: the scenario in every mode, R runs each with their own seeds, on every core.

A ``Study`` is the plan: the scenario and its overrides, the modes, units, runs and base seed,
and for a sweep the values of one or two keys (every combination is a *point*; a plain study is
one point). ``run_study`` checks every point's configs first (a bad key fails before any run, as
exit 2), then runs one process per core (``multiprocessing``, spawn) over the runs, longest
first, with one progress bar on stderr fed by the workers. Run r of every mode uses seed S + r:
the modes see the same units (each unit's assembly time and reject draw come from its own seeded
stream: common random numbers), so run k of two modes is a pair (``paired.py``); the behaviour's
stream perturbs each walk, and how many walks there are depends on the mode. The first
``warmup_units`` units of each run are run and plotted but left out of the KPIs (steady state).
With ``workflow.shift_s`` a run makes units until its shift ends instead (``units`` stays None).
With ``scheduler`` set the runs go to a Dask cluster instead (``cluster.py``); each run is a pure
function of its spec, so the results are the same bytes whichever executor ran them.

Keys: ``KEY`` is a scenario key (``workflow.assembly_s``), ``cell.KEY`` a key of its cell config
(``cell.camera.warning_distance_m``); the mode is the study's to set (``--modes``).
"""

from __future__ import annotations

import contextlib
import itertools
import multiprocessing
import os
import queue
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

from plc_runtime.config.cell import CellConfig
from plc_runtime.config.scenario import (
    CELL_PREFIX,
    ScenarioConfig,
    load_scenario,
    load_with_cell,
    split_cell_overrides,
)
from plc_runtime.config.schema import ConfigError
from plc_runtime.robot.step import arm_model, unreachable_points
from plc_runtime.sim.progress import WIDTH, Progress, ProgressLine
from plc_runtime.sim.runner import RobotSide, simulate
from plc_runtime.study.kpi import ModeKpi, RunKpi, aggregate, run_kpi
from plc_runtime.study.recording import WorkflowRecorder, workflow_recorder
from plc_runtime.study.workflow import ideal_ct_s
from plc_runtime.wiring import ScanParts

MODES = ("pfl", "traditional", "quadrants", "proposed", "autonomous")
_LONGEST_FIRST = {"traditional": 0, "proposed": 1, "quadrants": 2, "pfl": 3, "autonomous": 4}  # a guess


def split_values(text: str) -> list[str]:
    """V1,V2,V3 -> values; commas inside [...] or {...} (YAML lists, mappings) do not split."""
    values, depth, current = [], 0, ""
    for char in text:
        if char in "[{":
            depth += 1
        elif char in "]}":
            depth -= 1
        if char == "," and depth == 0:
            values.append(current.strip())
            current = ""
        else:
            current += char
    values.append(current.strip())
    return values


def parse_sweep(item: str) -> tuple[str, list[str]]:
    key, sep, text = item.partition("=")
    values = split_values(text) if sep else []
    if not key.strip() or not values or any(not v for v in values):
        raise ConfigError([f"--sweep {item}: must be KEY=V1,V2,... with at least one value"])
    return key.strip(), values


@dataclass(frozen=True)
class Study:
    scenario: str
    overrides: tuple[str, ...] = ()
    modes: tuple[str, ...] = MODES
    units: int | None = None  # None: the scenario's workflow.units (and with workflow.shift_s: must be None)
    runs: int = 1
    seed: int | None = None  # None: the scenario's seed
    out: str = "out/kpi"
    sweep: tuple[tuple[str, tuple[str, ...]], ...] = ()
    jobs: int = 0  # 0: every core
    traces: bool = False  # also trace.csv (one row per scan) for every run
    warmup_units: int = 0  # the first N units of every run are run but left out of the KPIs
    scheduler: str = ""  # "": the local process pool; ADDRESS or local:N: dask.distributed (cluster.py)
    cell: str | None = None  # a cell file instead of the scenario's own cell

    def points(self) -> list[tuple[str, ...]]:
        """Every combination of the swept values (one empty point without a sweep)."""
        return [tuple(p) for p in itertools.product(*(values for _, values in self.sweep))]

    def point_items(self, point: tuple[str, ...]) -> list[str]:
        return [f"{key}={value}" for (key, _), value in zip(self.sweep, point, strict=True)]

    def point_folder(self, point: tuple[str, ...]) -> Path:
        if not self.sweep:
            return Path(self.out)
        label = ",".join(self.point_items(point)).replace("/", "_")
        return Path(self.out) / "points" / label


@dataclass(frozen=True)
class RunSpec:
    index: int
    point: tuple[str, ...]
    mode: str
    run: int
    seed: int
    scenario: str
    scenario_overrides: tuple[str, ...]
    cell_overrides: tuple[str, ...]
    folder: str
    trace: bool
    warmup_units: int = 0
    cell: str | None = None


@dataclass(frozen=True)
class RunOutcome:
    index: int
    kpi: RunKpi | None
    problems: tuple[str, ...] = ()
    simulated_s: float = 0.0
    wall_s: float = 0.0


@dataclass
class PointResult:
    point: tuple[str, ...]
    folder: Path
    scenario: ScenarioConfig
    cells: dict[str, CellConfig]  # per mode
    runs: dict[str, list[RunKpi]] = field(default_factory=dict)
    modes: list[ModeKpi] = field(default_factory=list)
    run_folders: dict[str, list[Path]] = field(default_factory=dict)


@dataclass
class StudyResult:
    study: Study
    points: list[PointResult]
    wall_s: float
    simulated_s: float


def _configs(study: Study, point: tuple[str, ...], mode: str, seed: int) -> tuple[list[str], list[str]]:
    scenario, cell = split_cell_overrides([*study.overrides, *study.point_items(point)])
    for item in cell:
        if item.split("=", 1)[0].strip() == "cell.mode":
            raise ConfigError([f"{CELL_PREFIX}{item}: the study sets the mode; choose them with --modes"])
    if study.units is not None:
        scenario.append(f"workflow.units={study.units}")
    return [*scenario, f"seed={seed}"], [*cell, f"cell.mode={mode}"]


def plan(study: Study) -> tuple[list[RunSpec], list[PointResult]]:
    """The runs, after every point's scenario and cell are loaded and checked (ConfigError: exit 2)."""
    specs: list[RunSpec] = []
    results: list[PointResult] = []
    problems: list[str] = []
    for point in study.points():
        folder = study.point_folder(point)
        cells: dict[str, CellConfig] = {}
        scenario: ScenarioConfig | None = None
        for mode in study.modes:
            try:
                base_seed = study.seed
                if base_seed is None:  # the scenario's own (after the overrides: --set seed=... works too)
                    base_seed = load_scenario(
                        study.scenario, split_cell_overrides([*study.overrides, *study.point_items(point)])[0]
                    ).seed
                scenario_items, cell_items = _configs(study, point, mode, base_seed)
                scenario, cfg = load_with_cell(study.scenario, scenario_items, study.cell, cell_items)
                if scenario.workflow is None:
                    raise ConfigError(
                        [f"{study.scenario}: workflow: missing key (kpi runs the scenario's workflow)"]
                    )
                workflow = scenario.workflow
                if workflow.shift_s is not None and study.units is not None:
                    raise ConfigError(
                        [
                            f"--units: the scenario sets workflow.shift_s ({workflow.shift_s:g} s): its runs "
                            f"make units until the shift ends; give no --units (got {study.units})"
                        ]
                    )
                if workflow.shift_s is None and study.warmup_units >= workflow.units:
                    raise ConfigError(
                        [
                            f"--warmup-units: must be below the units per run ({workflow.units}), "
                            f"got {study.warmup_units}"
                        ]
                    )
                reach = unreachable_points(cfg, arm_model(cfg))
                if reach:
                    raise ConfigError(reach)
                try:
                    ideal_s = ideal_ct_s(cfg, workflow)  # OEE's: fails here rather than after the runs
                except ValueError as exc:
                    raise ConfigError([str(exc)]) from None
                if workflow.shift_s is not None and workflow.shift_s <= (study.warmup_units + 1) * ideal_s:
                    raise ConfigError([shift_too_short(study, workflow.shift_s, ideal_s, mode)])
            except ConfigError as exc:
                problems += [p for p in exc.problems if p not in problems]
                continue
            cells[mode] = cfg
            for run in range(study.runs):
                seed = base_seed + run
                items, cell_items = _configs(study, point, mode, seed)
                folder_of_run = folder / "runs" / mode / f"run{run}_seed{seed}"
                specs.append(
                    RunSpec(
                        len(specs),
                        point,
                        mode,
                        run,
                        seed,
                        study.scenario,
                        tuple(items),
                        tuple(cell_items),
                        str(folder_of_run),
                        study.traces,
                        study.warmup_units,
                        study.cell,
                    )
                )
        if scenario is not None:
            results.append(PointResult(point, folder, scenario, cells))
    if problems:
        raise ConfigError(problems)
    return specs, results


def shift_too_short(study: Study, shift_s: float, ideal_s: float, mode: str) -> str:
    """A shift that cannot hold the warm-up and one steady-state unit even at the ideal CT."""
    return (
        f"{study.scenario}: workflow.shift_s: must be above (warm-up units + 1) x the ideal CT of {mode} "
        f"({study.warmup_units + 1} x {ideal_s:.3g} s = {(study.warmup_units + 1) * ideal_s:.4g} s: "
        f"otherwise no unit is left for the KPIs), got {shift_s:g}"
    )


# -- the workers ----------------------------------------------------------------------------------

Message = tuple[int, int, float, bool]  # run index, units done, simulated s, finished
_sink: Callable[[Message], None] | None = None


def _init_worker(channel: multiprocessing.Queue[Message]) -> None:
    global _sink
    _sink = channel.put


class _Reporter(Progress):
    """simulate()'s progress hook in a worker: the units done and the simulated time, now and then."""

    def __init__(self, index: int, sink: Callable[[Message], None], units: Callable[[], int]):
        super().__init__(1.0, sys.stderr, enabled=False)
        self.index, self.sink, self.units = index, sink, units
        self._calls = 0
        self._last = 0.0

    def update(self, t_s: float) -> None:
        self._calls += 1
        if self._calls % 512:
            return
        now = time.monotonic()
        if now - self._last >= 0.25:
            self._last = now
            self.sink((self.index, self.units(), t_s, False))

    def close(self, t_s: float) -> None:
        self.sink((self.index, self.units(), t_s, True))


def execute(spec: RunSpec) -> RunOutcome:
    """One run, in whichever process: load, simulate (files into its folder), its KPIs."""
    started = time.perf_counter()
    try:
        scenario, cfg = load_with_cell(spec.scenario, spec.scenario_overrides, spec.cell, spec.cell_overrides)
        recorders: list[WorkflowRecorder] = []

        def robot(parts: ScanParts) -> RobotSide:
            recorders.append(workflow_recorder(parts))
            return recorders[-1].side()

        def units() -> int:
            return recorders[0].workflow.board.units_done if recorders else 0

        sink = _sink if _sink is not None else (lambda message: None)
        reporter = _Reporter(spec.index, sink, units)
        result = simulate(
            scenario, cfg, spec.folder, robot=robot, progress=reporter, write_trace=spec.trace
        )
        record = recorders[0].record
    except ConfigError as exc:
        return RunOutcome(spec.index, None, tuple(exc.problems))
    except Exception as exc:  # one broken run is reported with its seed, never a traceback
        return RunOutcome(spec.index, None, (f"{spec.mode} seed {spec.seed}: the run failed: {exc!r}",))
    assert record is not None
    kpi = run_kpi(record, spec.warmup_units)
    return RunOutcome(spec.index, kpi, (), result.simulated_s, time.perf_counter() - started)


# -- the parent -----------------------------------------------------------------------------------


class StudyProgress:
    """One bar for the whole study: units done over all runs, runs finished, speed."""

    def __init__(
        self, specs: Sequence[RunSpec], units_per_run: dict[int, int], stream: TextIO, enabled: bool
    ):
        self.out = ProgressLine(stream, enabled)
        self.total_units = sum(units_per_run.values())
        self.total_runs = len(specs)
        self.units: dict[int, int] = {}
        self.simulated: dict[int, float] = {}
        self.finished: set[int] = set()
        self._start = time.monotonic()

    def report(self, index: int, units: int, t_s: float, done: bool) -> None:
        self.units[index], self.simulated[index] = units, t_s
        if done:
            self.finished.add(index)
        self.draw()

    def line(self) -> str:
        done_units = sum(self.units.values())
        share = min(1.0, done_units / self.total_units) if self.total_units else 1.0
        if len(self.finished) == self.total_runs:
            share = 1.0
        filled = int(WIDTH * share)
        elapsed = max(time.monotonic() - self._start, 1e-9)
        simulated = sum(self.simulated.values())
        running = len(self.units) - len(self.finished)
        return (
            f"{100 * share:3.0f}% |{'#' * filled}{'-' * (WIDTH - filled)}| "
            f"units {done_units}/{self.total_units}, "
            f"runs {len(self.finished)}/{self.total_runs} ({running} running), {simulated:.0f} s simulated, "
            f"x{simulated / elapsed:.1f} real time, {elapsed:.0f} s"
        )

    def draw(self) -> None:
        share = min(1.0, sum(self.units.values()) / max(self.total_units, 1))
        self.out.show(share, self.line, time.monotonic())

    def close(self) -> None:
        if not self.out.complete_shown:  # a plain log has its 100 % line already
            self.out.end(self.line())


def _run_all(specs: Sequence[RunSpec], jobs: int, progress: StudyProgress) -> list[RunOutcome]:
    order = sorted(specs, key=lambda s: (_LONGEST_FIRST.get(s.mode, 3), s.index))
    if jobs <= 1:
        global _sink
        _sink = lambda message: progress.report(*message)  # noqa: E731 - the in-process sink
        try:
            outcomes = []
            for spec in order:
                outcomes.append(execute(spec))
            return outcomes
        finally:
            _sink = None
    context = multiprocessing.get_context("spawn")
    channel: multiprocessing.Queue[Message] = context.Queue()
    with context.Pool(jobs, initializer=_init_worker, initargs=(channel,)) as pool:
        pending = pool.map_async(execute, order, chunksize=1)
        while not pending.ready():
            with contextlib.suppress(queue.Empty):
                progress.report(*channel.get(timeout=0.2))
        outcomes = pending.get()
    while True:  # the last messages of the workers
        try:
            progress.report(*channel.get_nowait())
        except queue.Empty:
            break
    return outcomes


def expected_units(scenario: ScenarioConfig) -> int:
    """The units a run makes, for the progress bar: its ``units``; with a shift at most one per
    assembly time (the bar ends at 100 % when the runs do, whatever they made)."""
    workflow = scenario.workflow
    if workflow is None:
        return 0
    if workflow.shift_s is not None:
        return max(1, int(workflow.shift_s // workflow.assembly_s))
    return workflow.units


def run_study(study: Study, stream: TextIO = sys.stderr, show_progress: bool = True) -> StudyResult:
    specs, points = plan(study)
    units = {}
    for spec in specs:
        point = next(p for p in points if p.point == spec.point)
        units[spec.index] = expected_units(point.scenario)
    jobs = study.jobs if study.jobs > 0 else (os.cpu_count() or 1)
    jobs = max(1, min(jobs, len(specs)))
    progress = StudyProgress(specs, units, stream, show_progress)
    started = time.perf_counter()
    if study.scheduler:
        from plc_runtime.study.cluster import run_on_cluster

        outcomes = run_on_cluster(execute, specs, study.scheduler, progress.report)
    else:
        outcomes = _run_all(specs, jobs, progress)
    progress.close()
    problems = [p for outcome in outcomes for p in outcome.problems]
    if problems:
        raise ConfigError(list(dict.fromkeys(problems)))
    by_index = {o.index: o for o in outcomes}
    for point in points:
        for mode in study.modes:
            mine = sorted(
                (s for s in specs if s.point == point.point and s.mode == mode), key=lambda s: s.run
            )
            kpis = [by_index[s.index].kpi for s in mine]
            point.runs[mode] = [k for k in kpis if k is not None]
            point.run_folders[mode] = [Path(s.folder) for s in mine]
            if point.runs[mode]:
                point.modes.append(aggregate(point.runs[mode]))
    simulated = sum(o.simulated_s for o in outcomes)
    return StudyResult(study, points, time.perf_counter() - started, simulated)
