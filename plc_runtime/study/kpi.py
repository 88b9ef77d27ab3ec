"""The KPIs (docs/kpi.md) as implemented: pure functions over one run's journal, workflow events and
robot rows (``study/recording.py``), and the pooling of several runs into one row per mode.

The seed paper defines none of its KPIs; these are ours (docs/kpi.md has the reasoning):

- **CT**: the start-to-start time of the units, taken as the time between unit completions (the
  first unit from the task's start, t = 0). A unit is complete when its assembly ends (the
  operator's, or the robot's in ``autonomous``).
- **OEE** = availability x performance x quality, with the robot cell as the equipment and the
  shift = the time to produce the run's units (planned time = the last unit's completion).
  Availability = time not stopped / planned (stopped: a safety mode other than NORMAL or REDUCED,
  from the journal); performance = ideal CT x units / run time (run time = planned - stopped;
  ideal CT = the robot's planned work per unit at full speed); quality = good / units.
- **FR**: time the robot moves (not at standstill) while a person is in the shared workspace (the
  union of the warning fields: a zone not normal) / time a person is in it; NaN with nobody.
- **RT**: the sensor part is the scanners' response time (config); the controller part is, per
  scanner output edge the program reacted to, the time from the edge on the wires to the robot
  client's step that received the reaction (the new speed, else the new zone of the quadrant).

Several runs of a mode pool their times and units, so the pooled factors still multiply to OEE.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from plc_runtime.sim.lockstep import TraceRow
from plc_runtime.study.recording import ReactionEdge, RunRecord
from plc_runtime.study.workflow import WorkflowEvent

RUNNING_MODES = ("NORMAL", "REDUCED")
MATCH_TOLERANCE = 1e-6  # speed fractions travel as doubles; the files keep 6 decimals


@dataclass(frozen=True, slots=True)
class ModeSpan:
    """A stretch of time in one safety mode (journal ``safety_mode`` transitions)."""

    start_s: float
    end_s: float
    mode: str
    cause: str


@dataclass(frozen=True, slots=True)
class Levels:
    """Time at each speed level: full (NORMAL), reduced (REDUCED), stopped (any other mode)."""

    full_s: float = 0.0
    reduced_s: float = 0.0
    stopped_s: float = 0.0


@dataclass(frozen=True, slots=True)
class Stop:
    start_s: float
    duration_s: float
    cause: str


@dataclass(frozen=True, slots=True)
class Oee:
    availability: float
    performance: float
    quality: float

    @property
    def oee(self) -> float:
        return self.availability * self.performance * self.quality


@dataclass(frozen=True, slots=True)
class Reaction:
    """One reaction of the controller part: edge -> published (input wait + scan) -> applied (RTDE)."""

    input_ms: float
    rtde_ms: float

    @property
    def total_ms(self) -> float:
        return self.input_ms + self.rtde_ms


def mode_spans(journal: Sequence[dict[str, Any]], end_s: float) -> list[ModeSpan]:
    """The safety mode over [0, end_s] from the journal's ``safety_mode`` transitions."""
    changes = [
        (float(e["t_s"]), str(e["new"]), str(e.get("cause", "")))
        for e in journal
        if e.get("event") == "transition" and e.get("what") == "safety_mode"
    ]
    spans: list[ModeSpan] = []
    for i, (t_s, mode, cause) in enumerate(changes):
        until = changes[i + 1][0] if i + 1 < len(changes) else end_s
        start, stop = max(0.0, t_s), min(until, end_s)
        if stop > start:
            spans.append(ModeSpan(start, stop, mode, cause))
    return spans


def speed_levels(spans: Sequence[ModeSpan]) -> Levels:
    full = sum(s.end_s - s.start_s for s in spans if s.mode == "NORMAL")
    reduced = sum(s.end_s - s.start_s for s in spans if s.mode == "REDUCED")
    stopped = sum(s.end_s - s.start_s for s in spans if s.mode not in RUNNING_MODES)
    return Levels(full, reduced, stopped)


def stops(spans: Sequence[ModeSpan]) -> list[Stop]:
    """Each stretch in stop modes is one stop (a zone stop that becomes a fault stop stays one),
    named by the cause of the mode it began with."""
    found: list[Stop] = []
    current: tuple[float, float, str] | None = None
    for span in spans:
        if span.mode in RUNNING_MODES:
            if current is not None:
                found.append(Stop(current[0], current[1] - current[0], current[2]))
                current = None
            continue
        if current is not None and abs(current[1] - span.start_s) < 1e-9:
            current = (current[0], span.end_s, current[2])
        else:
            if current is not None:
                found.append(Stop(current[0], current[1] - current[0], current[2]))
            current = (span.start_s, span.end_s, span.cause)
    if current is not None:
        found.append(Stop(current[0], current[1] - current[0], current[2]))
    return found


def unit_completions(events: Sequence[WorkflowEvent]) -> list[float]:
    return [e.t_s for e in events if e.event == "unit_done"]


def cycle_times(completions: Sequence[float], start_s: float = 0.0) -> list[float]:
    """Start-to-start times: completion k - completion k-1, the first from ``start_s``."""
    previous = start_s
    times = []
    for t_s in completions:
        times.append(t_s - previous)
        previous = t_s
    return times


def oee(planned_s: float, stopped_s: float, ideal_ct_s: float, units: int, good: int) -> Oee:
    """OEE's factors (Nakajima): availability = (planned - stopped) / planned; performance = ideal
    CT x units / (planned - stopped); quality = good / units. Not capped."""
    run_s = planned_s - stopped_s
    availability = run_s / planned_s if planned_s > 0 else math.nan
    performance = ideal_ct_s * units / run_s if run_s > 0 else math.nan
    quality = good / units if units > 0 else 1.0  # no unit, no reject: OEE is 0 by its performance
    return Oee(availability, performance, quality)


def _weights(rows: Sequence[TraceRow], end_s: float, period_s: float) -> list[float]:
    """The time each row stands for: up to the next row (the last one: one RTDE period), within end_s."""
    weights = []
    for i, row in enumerate(rows):
        following = rows[i + 1].t_s if i + 1 < len(rows) else row.t_s + period_s
        weights.append(max(0.0, min(following, end_s) - row.t_s))
    return weights


def person_time_s(rows: Sequence[TraceRow], end_s: float, period_s: float) -> tuple[float, float]:
    """(time a person is in the shared workspace, of it the time the robot moves) over [0, end_s]."""
    inside = moving = 0.0
    for row, weight in zip(rows, _weights(rows, end_s, period_s), strict=True):
        if row.zones[0] > 0 or row.zones[1] > 0:
            inside += weight
            if not row.standstill:
                moving += weight
    return inside, moving


def flexibility_rate(rows: Sequence[TraceRow], end_s: float, period_s: float) -> float:
    inside, moving = person_time_s(rows, end_s, period_s)
    return moving / inside if inside > 0 else math.nan


def _received(row: TraceRow, edge: ReactionEdge) -> bool:
    if edge.speed_changed:
        return abs(row.speed_scaling - edge.fraction_after) <= MATCH_TOLERANCE
    return row.zones[edge.quadrant] == edge.zone_after


def reactions(edges: Sequence[ReactionEdge], rows: Sequence[TraceRow]) -> list[Reaction]:
    """Each edge's controller part: to the first robot row after its publication that carried the
    reaction (the new speed, else the new zone), before the next edge's publication (else the
    client never saw it: not counted)."""
    times = [row.t_s for row in rows]
    ordered = sorted(edges, key=lambda e: e.t_publish_s)
    found = []
    for k, edge in enumerate(ordered):
        limit = ordered[k + 1].t_publish_s if k + 1 < len(ordered) else math.inf
        i = bisect.bisect_left(times, edge.t_publish_s - 1e-9)
        while i < len(rows) and rows[i].t_s < limit:
            if _received(rows[i], edge):
                found.append(
                    Reaction((edge.t_publish_s - edge.t_edge_s) * 1e3, (rows[i].t_s - edge.t_publish_s) * 1e3)
                )
                break
            i += 1
    return found


@dataclass(frozen=True)
class RunKpi:
    """The KPIs of one run, with what is needed to pool runs."""

    mode: str
    seed: int
    units: int  # requested
    units_done: int
    good: int
    end_s: float
    ideal_ct_s: float
    cycle_times_s: tuple[float, ...]
    stopped_s: float
    levels: Levels
    stops: tuple[Stop, ...]
    person_s: float  # a person in the shared workspace
    person_moving_s: float  # ... while the robot moves
    reactions: tuple[Reaction, ...]
    rt_sensor_ms: float
    robot_wait_s: float  # the robot had no station to fill
    halted: str = ""  # why the run ended before its units ("" = it did not)

    @property
    def complete(self) -> bool:
        return self.units_done >= self.units

    @property
    def oee(self) -> Oee:
        return oee(self.end_s, self.stopped_s, self.ideal_ct_s, self.units_done, self.good)

    @property
    def fr(self) -> float:
        return self.person_moving_s / self.person_s if self.person_s > 0 else math.nan


def run_kpi(record: RunRecord) -> RunKpi:
    info = record.info
    end_s = info.end_s
    spans = mode_spans(record.journal, end_s)
    levels = speed_levels(spans)
    done = [e for e in record.events if e.event == "unit_done" and e.t_s <= end_s + 1e-9]
    rows = [row for row in record.rows if row.t_s < end_s]
    inside, moving = person_time_s(rows, end_s, info.rtde_period_s)
    weights = _weights(rows, end_s, info.rtde_period_s)
    waiting = sum(w for row, w in zip(rows, weights, strict=True) if row.job == "wait")
    return RunKpi(
        mode=info.mode,
        seed=info.seed,
        units=info.units,
        units_done=len(done),
        good=sum(1 for e in done if e.good),
        end_s=end_s,
        ideal_ct_s=info.ideal_ct_s,
        cycle_times_s=tuple(cycle_times([e.t_s for e in done])),
        stopped_s=levels.stopped_s,
        levels=levels,
        stops=tuple(stops(spans)),
        person_s=inside,
        person_moving_s=moving,
        reactions=tuple(reactions([e for e in record.edges if e.t_publish_s < end_s], record.rows)),
        rt_sensor_ms=info.rt_sensor_s * 1e3,
        robot_wait_s=waiting,
        halted=info.halted,
    )


def _mean(values: Sequence[float]) -> float:
    return float(np.mean(values)) if len(values) else math.nan


def _std(values: Sequence[float]) -> float:
    return float(np.std(values, ddof=1)) if len(values) > 1 else 0.0 if len(values) == 1 else math.nan


def percentile(values: Sequence[float], p: float) -> float:
    """numpy's default (linear) percentile; NaN for no values."""
    return float(np.percentile(values, p)) if len(values) else math.nan


@dataclass(frozen=True)
class ModeKpi:
    """One mode over its runs: the row of kpi.csv and what kpi.md adds."""

    mode: str
    runs: int
    units: int
    units_done_mean: float
    complete_runs: int
    ct_mean_s: float
    ct_std_s: float
    ct_first_s: float
    makespan_s: float
    ideal_ct_s: float
    oee: Oee
    fr: float
    rt_sensor_ms: float
    rt_controller_ms: float
    rt_controller_p99_ms: float
    rt_input_ms: float
    rt_rtde_ms: float
    reactions: int
    stops: float  # per run
    stops_by_cause: dict[str, tuple[float, float]] = field(default_factory=dict)  # per run: count, s
    levels: Levels = field(default_factory=Levels)  # per run
    robot_wait_s: float = 0.0  # per run
    reaction_ms: tuple[float, ...] = ()


def aggregate(runs: Sequence[RunKpi]) -> ModeKpi:
    """Pool the runs of one mode: times and units add up, the KPIs are taken of the sums."""
    if not runs:
        raise ValueError("no runs to aggregate")
    n = len(runs)
    cts = [ct for run in runs for ct in run.cycle_times_s]
    planned = sum(run.end_s for run in runs)
    stopped = sum(run.stopped_s for run in runs)
    units = sum(run.units_done for run in runs)
    # the ideal work of all runs over their run time (one ideal CT per mode, but need not be)
    ideal = sum(run.ideal_ct_s * run.units_done for run in runs) / units if units else runs[0].ideal_ct_s
    pooled = oee(planned, stopped, ideal, units, sum(run.good for run in runs))
    person = sum(run.person_s for run in runs)
    all_reactions = [r for run in runs for r in run.reactions]
    totals = [r.total_ms for r in all_reactions]
    by_cause: dict[str, list[float]] = {}
    for run in runs:
        for stop in run.stops:
            by_cause.setdefault(stop.cause, []).append(stop.duration_s)
    return ModeKpi(
        mode=runs[0].mode,
        runs=n,
        units=runs[0].units,
        units_done_mean=units / n,
        complete_runs=sum(1 for run in runs if run.complete),
        ct_mean_s=_mean(cts),
        ct_std_s=_std(cts),
        ct_first_s=_mean([run.cycle_times_s[0] for run in runs if run.cycle_times_s]),
        makespan_s=_mean([run.end_s for run in runs]),
        ideal_ct_s=ideal,
        oee=pooled,
        fr=sum(run.person_moving_s for run in runs) / person if person > 0 else math.nan,
        rt_sensor_ms=runs[0].rt_sensor_ms,
        rt_controller_ms=_mean(totals),
        rt_controller_p99_ms=percentile(totals, 99),
        rt_input_ms=_mean([r.input_ms for r in all_reactions]),
        rt_rtde_ms=_mean([r.rtde_ms for r in all_reactions]),
        reactions=len(all_reactions),
        stops=sum(len(run.stops) for run in runs) / n,
        stops_by_cause={
            cause: (len(durations) / n, sum(durations) / n) for cause, durations in sorted(by_cause.items())
        },
        levels=Levels(
            sum(run.levels.full_s for run in runs) / n,
            sum(run.levels.reduced_s for run in runs) / n,
            sum(run.levels.stopped_s for run in runs) / n,
        ),
        robot_wait_s=sum(run.robot_wait_s for run in runs) / n,
        reaction_ms=tuple(totals),
    )
