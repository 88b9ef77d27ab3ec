"""The KPI study's shared workflow: two stations, the robot that fills them, the operator who empties them.

Every mode runs this same event-driven workflow; the mode changes only the safety program (and, in
``autonomous``, who assembles). A time-scripted operator could not do that fairly: in
``traditional`` the work does not overlap, so when the person may enter depends on when the robot
finished a kit, which depends on the mode.

- One **station** per quadrant holds one kit: empty -> filling (the robot sorts parts into it) ->
  ready (handed over) -> assembling (the operator) -> empty. ``StationBoard`` is the robot task's
  ``StationPolicy``: the robot fills only empty or filling stations, at most ``units`` kits (with
  ``workflow.shift_s``: no limit, the shift's end ends the run), and with none to fill it waits
  above its feeder.
- The **operator** (``Operator``) waits outside the fields; when a kit is ready at a station the
  robot has left (neither its TCP nor its next motion in that quadrant), walks there (in along the
  station's lane), assembles for the unit's assembly time reaching over the table, and the unit is
  done when the assembly ends; then walks to the next such kit, or back out. Each decision
  replans the operator's ``Person`` from that scan on (``Person.replan``): what the devices saw
  before never changes, so the run stays a pure function of time and the seed.
- In ``autonomous`` there is no operator: the robot assembles each kit at the hand-over point (the
  cell's ``task.assembly`` steps) and the unit is done when the robot's assembly ends.

Random draws use separate streams per unit (assembly time, reject), so every mode gets the same
units for the same seed (common random numbers); the behaviour's stream perturbs each walk.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, replace
from enum import Enum

import numpy as np

from plc_runtime.config.cell import QUADRANTS, CellConfig
from plc_runtime.config.person import (
    BehaviourConfig,
    PersonConfig,
    StandStep,
    StartConfig,
    StepConfig,
    WalkStep,
    WorkStep,
)
from plc_runtime.config.scenario import WorkflowConfig
from plc_runtime.io.person import Person
from plc_runtime.robot.task import SortingTask

SHIFT_UNITS = 2**62  # with workflow.shift_s the board has no last unit: the shift's end ends the run
WAIT_STAND_S = 3600.0  # the operator outside stands "for ever" (until the next decision cuts it)
UNIT_STREAM, REJECT_STREAM, BEHAVIOUR_STREAM = 300, 301, 302  # seed streams of the workflow


class Station(Enum):
    EMPTY = "empty"
    FILLING = "filling"
    READY = "ready"
    ASSEMBLING = "assembling"


@dataclass(frozen=True, slots=True)
class WorkflowEvent:
    """One line of workflow.jsonl: what happened to which station and unit, at which scan."""

    scan: int
    t_s: float
    event: str  # kit_ready | walk | assembly_start | unit_done
    station: str = ""  # left | right ("" for a walk out)
    unit: int = 0  # the kit's number, 1-based (0 for a walk out)
    by: str = ""  # unit_done: operator | robot; walk: station | out
    good: bool = True  # unit_done: not a reject

    def line(self) -> str:
        fields: dict[str, object] = {"scan": self.scan, "t_s": round(self.t_s, 6), "event": self.event}
        if self.station:
            fields["station"] = self.station
        if self.unit:
            fields["unit"] = self.unit
        if self.by:
            fields["by"] = self.by
        if self.event == "unit_done":
            fields["good"] = self.good
        return json.dumps(fields)

    @classmethod
    def parse(cls, line: str) -> WorkflowEvent:
        data = json.loads(line)
        return cls(
            int(data["scan"]),
            float(data["t_s"]),
            str(data["event"]),
            str(data.get("station", "")),
            int(data.get("unit", 0)),
            str(data.get("by", "")),
            bool(data.get("good", True)),
        )


class EventLog:
    """The workflow's events in order, stamped with the scan they were decided in."""

    def __init__(self) -> None:
        self.events: list[WorkflowEvent] = []
        self.scan = 0
        self.t_s = 0.0

    def at(self, scan: int, t_s: float) -> None:
        self.scan, self.t_s = scan, t_s

    def add(
        self, event: str, station: int | None = None, unit: int = 0, by: str = "", good: bool = True
    ) -> None:
        name = QUADRANTS[station] if station is not None else ""
        self.events.append(WorkflowEvent(self.scan, self.t_s, event, name, unit, by, good))


class StationBoard:
    """The two stations' states; the robot task's ``StationPolicy``."""

    def __init__(self, units: int, robot_assembles: bool, log: EventLog, quality: QualityDraw):
        self.units = units
        self.robot_assembles = robot_assembles
        self.log = log
        self.quality = quality
        self.states = [Station.EMPTY, Station.EMPTY]
        self.kit = [0, 0]  # the number of the kit at each station (0: none)
        self.kits_begun = 0
        self.units_done = 0
        self.good = 0

    # -- the robot's side (StationPolicy) --------------------------------------------------------
    def may_fill(self, quadrant: int) -> bool:
        state = self.states[quadrant]
        return state is Station.FILLING or (state is Station.EMPTY and self.kits_begun < self.units)

    def may_wait(self, quadrant: int) -> bool:
        return self.states[quadrant] in (Station.EMPTY, Station.FILLING)

    def handed_over(self, quadrant: int) -> None:
        if self.states[quadrant] is not Station.FILLING:
            self._begin(quadrant)  # a kit of one part: handed over before it was seen filling
        if self.robot_assembles:
            self.finish(quadrant, "robot")
        else:
            self.states[quadrant] = Station.READY
            self.log.add("kit_ready", quadrant, self.kit[quadrant])

    def observe_filling(self, kits: list[int]) -> None:
        """The robot's task has placed parts in these stations' kits (``TaskProgress.kits``)."""
        for quadrant, parts in enumerate(kits):
            if parts > 0 and self.states[quadrant] is Station.EMPTY:
                self._begin(quadrant)

    def _begin(self, quadrant: int) -> None:
        self.kits_begun += 1
        self.kit[quadrant] = self.kits_begun
        self.states[quadrant] = Station.FILLING

    # -- the assembler's side --------------------------------------------------------------------
    def start_assembly(self, quadrant: int) -> None:
        self.states[quadrant] = Station.ASSEMBLING
        self.log.add("assembly_start", quadrant, self.kit[quadrant])

    def finish(self, quadrant: int, by: str) -> None:
        unit = self.kit[quadrant]
        good = self.quality.good(unit)
        self.units_done += 1
        self.good += int(good)
        self.states[quadrant] = Station.EMPTY
        self.kit[quadrant] = 0
        self.log.add("unit_done", quadrant, unit, by, good)

    def ready_for(self, robot_quadrants: set[int]) -> int | None:
        """The oldest ready kit at a station the robot has left, or None."""
        ready = [q for q in (0, 1) if self.states[q] is Station.READY and q not in robot_quadrants]
        return min(ready, key=lambda q: self.kit[q]) if ready else None

    @property
    def done(self) -> bool:
        return self.units_done >= self.units


class QualityDraw:
    """Whether unit k is good: one seeded draw per unit, the same in every mode."""

    def __init__(self, reject_probability: float, seed: int):
        self.reject_probability = reject_probability
        self.seed = seed

    def good(self, unit: int) -> bool:
        if self.reject_probability <= 0.0:
            return True
        draw = float(np.random.default_rng([self.seed, REJECT_STREAM, unit]).random())
        return draw >= self.reject_probability


def assembly_time_s(workflow: WorkflowConfig, seed: int, unit: int) -> float:
    """Unit ``unit``'s assembly time: ``assembly_s``, or a lognormal draw with that mean and
    coefficient of variation ``assembly_cv`` (human task times are right-skewed)."""
    if workflow.assembly_cv <= 0.0:
        return workflow.assembly_s
    sigma2 = math.log1p(workflow.assembly_cv**2)
    mu = math.log(workflow.assembly_s) - sigma2 / 2.0
    rng = np.random.default_rng([seed, UNIT_STREAM, unit])
    return float(rng.lognormal(mu, math.sqrt(sigma2)))


class OperatorState(Enum):
    OUTSIDE = "outside"
    TO_STATION = "to_station"
    ASSEMBLING = "assembling"
    TO_WAIT = "to_wait"


class Operator:
    """The event-driven operator: decides at scan boundaries, replans its ``Person``."""

    def __init__(
        self, workflow: WorkflowConfig, split_y_m: float, board: StationBoard, log: EventLog, seed: int
    ):
        self.cfg = workflow
        self.split_y_m = split_y_m
        self.board = board
        self.log = log
        self.seed = seed
        self.behaviour: BehaviourConfig = workflow.behaviour
        self.rng = np.random.default_rng([seed, BEHAVIOUR_STREAM])
        start = StepConfig(stand=StandStep(WAIT_STAND_S))
        config = PersonConfig(
            name=workflow.operator,
            height_m=workflow.height_m,
            start=StartConfig(workflow.wait_x_m, workflow.wait_y_m),
            timeline=(start,),
        )
        self.person = Person(config)  # indifferent at first: the behaviour perturbs each replan
        self.state = OperatorState.OUTSIDE
        self.station: int | None = None
        self.plan_end_s = 0.0
        self._outside_planned = False

    def station_xy(self, quadrant: int) -> tuple[float, float]:
        return self.cfg.station_xy(quadrant, self.split_y_m)

    def _walk(self, x_m: float, y_m: float) -> StepConfig:
        return StepConfig(walk=WalkStep(x_m, y_m, self.cfg.walk_speed_mps))

    def _replan(self, t_s: float, steps: list[StepConfig]) -> None:
        self.plan_end_s = self.person.replan(t_s, steps, self.behaviour, self.rng)

    def _go_to(self, t_s: float, quadrant: int) -> None:
        """In along the station's lane from outside; straight across from inside the cell."""
        here = self._position(t_s)
        x, y = self.station_xy(quadrant)
        steps = []
        if here[0] > self.cfg.station_x_m + 1.0:  # still out: first over to the lane, outside the fields
            steps.append(self._walk(max(here[0], self.cfg.wait_x_m), y))
        steps.append(self._walk(x, y))
        self._replan(t_s, steps)
        self.state, self.station = OperatorState.TO_STATION, quadrant
        self.log.add("walk", quadrant, self.board.kit[quadrant], "station")

    def _go_out(self, t_s: float) -> None:
        y = self._position(t_s)[1]
        cfg = self.cfg
        self._replan(t_s, [self._walk(cfg.wait_x_m, y), self._walk(cfg.wait_x_m, cfg.wait_y_m)])
        self.state, self.station = OperatorState.TO_WAIT, None
        self._outside_planned = False
        self.log.add("walk", by="out")

    def _position(self, t_s: float) -> tuple[float, float]:
        here = self.person.planned_position(t_s)
        assert here is not None, "the operator never leaves the scene"
        return here

    def step(self, t_s: float, robot_quadrants: set[int]) -> None:
        """One decision point (the start of a scan, before any device looks at ``t_s``)."""
        board = self.board
        if board.done:
            return
        state = self.state
        if state is OperatorState.TO_STATION and t_s >= self.plan_end_s:
            assert self.station is not None
            quadrant = self.station
            board.start_assembly(quadrant)
            duration = assembly_time_s(self.cfg, self.seed, board.kit[quadrant])
            reach = self.cfg.reach_point(quadrant, self.split_y_m)
            work = WorkStep(
                duration, reach, self.cfg.reach_every_s, min(self.cfg.reach_s, self.cfg.reach_every_s)
            )
            # the assembly is not perturbed: its length is the unit's draw, the same in every mode
            self.plan_end_s = self.person.replan(t_s, [StepConfig(work=work)])
            self.state = OperatorState.ASSEMBLING
            return
        if state is OperatorState.ASSEMBLING and t_s >= self.plan_end_s:
            assert self.station is not None
            board.finish(self.station, "operator")
            if board.done:
                self._go_out(t_s)
                return
            following = board.ready_for(robot_quadrants)
            if following is not None:
                self._go_to(t_s, following)
            else:
                self._go_out(t_s)
            return
        if state in (OperatorState.OUTSIDE, OperatorState.TO_WAIT):
            following = board.ready_for(robot_quadrants)
            if following is not None:
                self._go_to(t_s, following)
                return
            if state is OperatorState.TO_WAIT and t_s >= self.plan_end_s:
                self.state = OperatorState.OUTSIDE
            if self.state is OperatorState.OUTSIDE and not self._outside_planned:
                # waiting outside is a plan too, so that a behaviour can perturb it
                self._replan(t_s, [StepConfig(stand=StandStep(WAIT_STAND_S))])
                self._outside_planned = True


class Workflow:
    """The board, the operator (None in autonomous or without one) and the events of one run."""

    def __init__(self, cfg: CellConfig, workflow: WorkflowConfig, seed: int):
        self.cfg = cfg
        self.config = workflow
        self.mode = cfg.cell.mode
        self.log = EventLog()
        robot_assembles = self.mode == "autonomous"
        units = workflow.units if workflow.shift_s is None else SHIFT_UNITS
        self.board = StationBoard(
            units, robot_assembles, self.log, QualityDraw(workflow.reject_probability, seed)
        )
        self.operator = (
            Operator(workflow, cfg.area.centre_y_m, self.board, self.log, seed)
            if workflow.operator_present and not robot_assembles
            else None
        )

    @property
    def done(self) -> bool:
        return self.board.done

    @property
    def events(self) -> list[WorkflowEvent]:
        return self.log.events

    def before_scan(self, scan: int, t_s: float, robot_quadrants: set[int]) -> None:
        self.log.at(scan, t_s)
        if self.operator is not None:
            self.operator.step(t_s, robot_quadrants)

    def after_robot_step(self, kits: list[int]) -> None:
        self.board.observe_filling(kits)


def planned_unit_s(cfg: CellConfig, step_s: float = 0.002) -> float:
    """The robot's planned work per unit at full speed, from the task alone (no arm, no person):
    from one kit's completion to the next in steady state (kits alternate quadrants, so this is
    a sort of every part, a transfer across and a hand-over; in ``autonomous`` also the assembly
    steps). OEE's default ideal cycle time. Path time advances exactly (the remainder of a step
    carries over), so the result is exact to ``step_s``."""
    task_cfg = replace(cfg.task, units=0)
    cell = replace(cfg, task=task_cfg)
    pick = cfg.task.left.pick
    start = np.array([pick.x_m, pick.y_m, pick.z_m + cfg.task.approach_height_m])
    task = SortingTask(cell, start, np.eye(3))
    t_s, done_at = 0.0, list[float]()
    limit_s = 3600.0
    while len(done_at) < 3 and t_s < limit_s:
        task.setpoint((0, 0))
        before = task.progress.units_done
        task.advance(step_s)
        t_s += step_s
        if task.progress.units_done != before:
            done_at.append(t_s)
    if len(done_at) < 3:
        raise ValueError(f"{cfg.source}: task: no unit completes within {limit_s:g} s of planned work")
    return (done_at[2] - done_at[0]) / 2.0


def ideal_ct_s(cfg: CellConfig, workflow: WorkflowConfig) -> float:
    """OEE's ideal cycle time: ``workflow.ideal_ct_s`` when set; else, in every HRC mode alike, the
    slower of the cell's two resources at their ideal rate (the robot's planned work per unit at
    full speed, the operator's mean assembly time); in ``autonomous`` the robot's work with the
    assembly."""
    if workflow.ideal_ct_s is not None:
        return workflow.ideal_ct_s
    robot_s = planned_unit_s(cfg)
    if cfg.cell.mode == "autonomous":
        return robot_s
    return max(robot_s, workflow.assembly_s)
