"""The KPIs (docs/kpi.md) as implemented: pure functions over one run's journal, workflow events and
robot rows (``study/recording.py``), and the pooling of several runs into one row per mode.

The seed paper defines none of its KPIs; these are ours (docs/kpi.md has the reasoning). Every
KPI is taken over the run's steady state: from the completion of its first ``warmup_units`` units
(0: from t = 0) to its end.

- **CT**: the start-to-start time of the units, taken as the time between unit completions (the
  first unit from the task's start, t = 0); the warm-up units' CTs are left out.
- **OEE** = availability x performance x quality with the standard loss classes. Planned time =
  the steady-state window; with ``workflow.shift_s`` the shift less its warm-up (from the last
  warm-up unit's completion to the shift's end: the run makes units until then, and the unit in
  progress at the end is no unit, good or reject, so it shows as lost performance). Availability
  loses breakdowns: the time in a latched fault or e-stop (a safety mode other than NORMAL,
  REDUCED or SAFEGUARD_STOP, which need a Reset); performance loses speed losses and minor stops
  (zone stops, reduced speed, waiting for the operator) as ideal CT x units / run time; quality
  loses rejects.
- **FR**: time the robot does productive motion (not at standstill, not waiting for a station)
  while a person is in the shared workspace / the time a person is in it and the robot has work
  (its workflow waiting excluded); ``fr_raw`` keeps the old ratio (moving / person present).
- **Bottleneck**: per unit, the operator's wait for the robot and the robot's wait for the
  operator, from the workflow events.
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
MINOR_STOP_MODES = ("SAFEGUARD_STOP",)  # zone and interlock stops: a performance loss, not a breakdown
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


def mode_spans(journal: Sequence[dict[str, Any]], end_s: float, start_s: float = 0.0) -> list[ModeSpan]:
    """The safety mode over [start_s, end_s] from the journal's ``safety_mode`` transitions."""
    changes = [
        (float(e["t_s"]), str(e["new"]), str(e.get("cause", "")))
        for e in journal
        if e.get("event") == "transition" and e.get("what") == "safety_mode"
    ]
    spans: list[ModeSpan] = []
    for i, (t_s, mode, cause) in enumerate(changes):
        until = changes[i + 1][0] if i + 1 < len(changes) else end_s
        start, stop = max(start_s, t_s), min(until, end_s)
        if stop > start:
            spans.append(ModeSpan(start, stop, mode, cause))
    return spans


def speed_levels(spans: Sequence[ModeSpan]) -> Levels:
    full = sum(s.end_s - s.start_s for s in spans if s.mode == "NORMAL")
    reduced = sum(s.end_s - s.start_s for s in spans if s.mode == "REDUCED")
    stopped = sum(s.end_s - s.start_s for s in spans if s.mode not in RUNNING_MODES)
    return Levels(full, reduced, stopped)


def breakdown_s(spans: Sequence[ModeSpan]) -> float:
    """The time lost to breakdowns: latched faults and e-stops (stop modes that need a Reset)."""
    return sum(
        s.end_s - s.start_s for s in spans if s.mode not in RUNNING_MODES and s.mode not in MINOR_STOP_MODES
    )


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


def oee(planned_s: float, breakdown_s: float, ideal_ct_s: float, units: int, good: int) -> Oee:
    """OEE's factors (Nakajima): availability = (planned - breakdowns) / planned; performance =
    ideal CT x units / (planned - breakdowns); quality = good / units. Not capped."""
    run_s = planned_s - breakdown_s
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


WAIT_JOB = "wait"  # the robot task's job while it has no station to fill


@dataclass(frozen=True, slots=True)
class PersonTime:
    """The time a person is in the shared workspace, split by what the robot does meanwhile."""

    inside_s: float = 0.0  # a person in the shared workspace
    moving_s: float = 0.0  # ... and the robot not at standstill
    work_s: float = 0.0  # ... and the robot has work (not waiting for a station)
    productive_s: float = 0.0  # ... and the robot moves on its work

    @property
    def fr(self) -> float:
        return self.productive_s / self.work_s if self.work_s > 0 else math.nan

    @property
    def fr_raw(self) -> float:
        return self.moving_s / self.inside_s if self.inside_s > 0 else math.nan


def person_time(rows: Sequence[TraceRow], end_s: float, period_s: float) -> PersonTime:
    """Where a person is in the shared workspace (a quadrant zone not normal), what the robot does."""
    inside = moving = work = productive = 0.0
    for row, weight in zip(rows, _weights(rows, end_s, period_s), strict=True):
        if row.zones[0] > 0 or row.zones[1] > 0:
            inside += weight
            moves = not row.standstill
            moving += weight * moves
            if row.job != WAIT_JOB:
                work += weight
                productive += weight * moves
    return PersonTime(inside, moving, work, productive)


def person_time_s(rows: Sequence[TraceRow], end_s: float, period_s: float) -> tuple[float, float]:
    """(time a person is in the shared workspace, of it the time the robot moves) over the rows."""
    found = person_time(rows, end_s, period_s)
    return found.inside_s, found.moving_s


def flexibility_rate(rows: Sequence[TraceRow], end_s: float, period_s: float) -> float:
    """FR: productive motion over the time a person is in and the robot has work."""
    return person_time(rows, end_s, period_s).fr


@dataclass(frozen=True, slots=True)
class UnitWait:
    """One unit's line of the bottleneck table."""

    unit: int
    operator_wait_s: float  # the operator, free, waited for this unit's kit (the robot is the bottleneck)
    robot_wait_s: float  # the robot, with kits to begin, had both stations full until this unit was done


def unit_waits(events: Sequence[WorkflowEvent], units: int) -> list[UnitWait]:
    """Per unit done, from the workflow events alone. The operator is free from the start and
    from each of their unit_done to their next walk to a station; that time waits for the robot
    (kit not ready, or the robot still in its quadrant) and counts for the unit walked to. The
    robot waits while both stations hold a kit (ready or assembling) and it has kits left to
    begin; that time counts for the unit whose completion frees a station."""
    operator_free: float | None = 0.0
    operator_wait: dict[int, float] = {}
    robot_wait: dict[int, float] = {}
    occupied: set[str] = set()
    readied = 0
    full_since: float | None = None
    done: list[int] = []
    for e in events:
        if e.event == "walk" and e.by == "station":
            if operator_free is not None:
                operator_wait[e.unit] = operator_wait.get(e.unit, 0.0) + max(0.0, e.t_s - operator_free)
            operator_free = None
        elif e.event == "kit_ready":
            occupied.add(e.station)
            readied += 1
            if len(occupied) >= 2 and readied < units and full_since is None:
                full_since = e.t_s
        elif e.event == "unit_done":
            done.append(e.unit)
            occupied.discard(e.station)
            if full_since is not None:
                robot_wait[e.unit] = robot_wait.get(e.unit, 0.0) + e.t_s - full_since
                full_since = None
            if e.by == "operator":
                operator_free = e.t_s
    return [UnitWait(u, operator_wait.get(u, 0.0), robot_wait.get(u, 0.0)) for u in done]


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
    """The KPIs of one run over its steady state, with what is needed to pool runs."""

    mode: str
    seed: int
    units: int  # requested (0: a shift, units until it ends)
    units_done: int  # in the steady state
    good: int
    end_s: float
    ideal_ct_s: float
    cycle_times_s: tuple[float, ...]  # the steady state's
    stopped_s: float
    levels: Levels
    stops: tuple[Stop, ...]
    person_s: float  # a person in the shared workspace
    person_moving_s: float  # ... while the robot moves
    reactions: tuple[Reaction, ...]
    rt_sensor_ms: float
    robot_wait_s: float  # the robot had no station to fill
    halted: str = ""  # why the run ended before its units ("" = it did not)
    warmup_units: int = 0
    start_s: float = 0.0  # the steady state's start: the last warm-up unit's completion
    breakdown_s: float = 0.0  # latched faults and e-stops (availability's loss)
    planned_s: float = math.nan  # OEE's planned time (nan: end_s - start_s)
    person_work_s: float = 0.0  # a person in, the robot has work
    person_productive_s: float = 0.0  # ... and moves on it
    all_cycle_times_s: tuple[float, ...] = ()  # every unit's, the warm-up included
    waits: tuple[UnitWait, ...] = ()  # every unit's
    shift_s: float = 0.0  # the run's shift (0: none)

    @property
    def complete(self) -> bool:
        """Every unit made; with a shift (``units`` 0): the run lasted its shift (no halt)."""
        if self.units == 0:
            return not self.halted
        return self.units_done + self.warmup_units >= self.units

    @property
    def planned_time_s(self) -> float:
        return self.planned_s if math.isfinite(self.planned_s) else self.end_s - self.start_s

    @property
    def oee(self) -> Oee:
        return oee(self.planned_time_s, self.breakdown_s, self.ideal_ct_s, self.units_done, self.good)

    @property
    def fr(self) -> float:
        return self.person_productive_s / self.person_work_s if self.person_work_s > 0 else math.nan

    @property
    def fr_raw(self) -> float:
        return self.person_moving_s / self.person_s if self.person_s > 0 else math.nan

    @property
    def ct_mean_s(self) -> float:
        return _mean(self.cycle_times_s)

    @property
    def steady_waits(self) -> tuple[UnitWait, ...]:
        return tuple(w for w in self.waits if w.unit > self.warmup_units)


def run_kpi(record: RunRecord, warmup_units: int = 0, planned_s: float | None = None) -> RunKpi:
    """One run's KPIs over its steady state: after its first ``warmup_units`` completions (if it
    made fewer, the window is empty: no unit, no time). ``planned_s``: OEE's planned time, by
    default the run's shift (``workflow.shift_s``, in run.json) when it had one; the window is then
    [0, shift] less the warm-up."""
    info = record.info
    end_s = info.end_s
    done = sorted(
        (e for e in record.events if e.event == "unit_done" and e.t_s <= end_s + 1e-9), key=lambda e: e.t_s
    )
    all_cts = cycle_times([e.t_s for e in done])
    start_s = 0.0
    if warmup_units > 0:
        start_s = done[warmup_units - 1].t_s if len(done) >= warmup_units else end_s
    steady = done[warmup_units:]
    spans = mode_spans(record.journal, end_s, start_s)
    levels = speed_levels(spans)
    rows = [row for row in record.rows if start_s <= row.t_s < end_s]
    person = person_time(rows, end_s, info.rtde_period_s)
    weights = _weights(rows, end_s, info.rtde_period_s)
    waiting = sum(w for row, w in zip(rows, weights, strict=True) if row.job == WAIT_JOB)
    planned = math.nan
    if planned_s is None and info.shift_s > 0:
        planned_s = info.shift_s
    if planned_s is not None:
        planned = max(0.0, planned_s - start_s)
    return RunKpi(
        mode=info.mode,
        seed=info.seed,
        units=info.units,
        units_done=len(steady),
        good=sum(1 for e in steady if e.good),
        end_s=end_s,
        ideal_ct_s=info.ideal_ct_s,
        cycle_times_s=tuple(all_cts[warmup_units:]),
        stopped_s=levels.stopped_s,
        levels=levels,
        stops=tuple(stops(spans)),
        person_s=person.inside_s,
        person_moving_s=person.moving_s,
        reactions=tuple(
            reactions([e for e in record.edges if start_s <= e.t_publish_s < end_s], record.rows)
        ),
        rt_sensor_ms=info.rt_sensor_s * 1e3,
        robot_wait_s=waiting,
        halted=info.halted,
        warmup_units=warmup_units,
        start_s=start_s,
        breakdown_s=breakdown_s(spans),
        planned_s=planned,
        person_work_s=person.work_s,
        person_productive_s=person.productive_s,
        all_cycle_times_s=tuple(all_cts),
        waits=tuple(unit_waits(record.events, info.units if info.units > 0 else 10**9)),
        shift_s=info.shift_s,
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
    fr_raw: float = math.nan
    warmup_units: int = 0
    planned_s: float = 0.0  # per run
    breakdown_s: float = 0.0  # per run
    operator_wait_s: float = 0.0  # per run, steady-state units: the operator waited for the robot
    robot_wait_operator_s: float = 0.0  # per run, steady-state units: the robot waited for the operator
    ct_all_mean_s: float = math.nan  # every unit, the warm-up included
    shift_s: float = 0.0  # workflow.shift_s of the runs (0: none; planned time = the steady state)


def aggregate(runs: Sequence[RunKpi]) -> ModeKpi:
    """Pool the runs of one mode: times and units add up, the KPIs are taken of the sums."""
    if not runs:
        raise ValueError("no runs to aggregate")
    n = len(runs)
    cts = [ct for run in runs for ct in run.cycle_times_s]
    planned = sum(run.planned_time_s for run in runs)
    broken = sum(run.breakdown_s for run in runs)
    units = sum(run.units_done for run in runs)
    # the ideal work of all runs over their run time (one ideal CT per mode, but need not be)
    ideal = sum(run.ideal_ct_s * run.units_done for run in runs) / units if units else runs[0].ideal_ct_s
    pooled = oee(planned, broken, ideal, units, sum(run.good for run in runs))
    person = sum(run.person_s for run in runs)
    work = sum(run.person_work_s for run in runs)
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
        ct_first_s=_mean([run.all_cycle_times_s[0] for run in runs if run.all_cycle_times_s]),
        makespan_s=_mean([run.end_s for run in runs]),
        ideal_ct_s=ideal,
        oee=pooled,
        fr=sum(run.person_productive_s for run in runs) / work if work > 0 else math.nan,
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
        fr_raw=sum(run.person_moving_s for run in runs) / person if person > 0 else math.nan,
        warmup_units=runs[0].warmup_units,
        planned_s=planned / n,
        breakdown_s=broken / n,
        operator_wait_s=sum(w.operator_wait_s for run in runs for w in run.steady_waits) / n,
        robot_wait_operator_s=sum(w.robot_wait_s for run in runs for w in run.steady_waits) / n,
        ct_all_mean_s=_mean([ct for run in runs for ct in run.all_cycle_times_s]),
        shift_s=runs[0].shift_s,
    )
