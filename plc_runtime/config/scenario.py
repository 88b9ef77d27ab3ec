"""Scenario files: the cell a run uses, the people and their scripts, the robot task, the fault plan.

Validated like the cell config (same error format: file, key path, rule). ``cell`` is a path
relative to the scenario file; ``cell_overrides`` are ``--set`` items applied to that cell. A
``shift`` block describes the seed's stent-gun assembly shift and is expanded on load into an
operator and a robot task (``shift.py``), so ``--set shift.units=5`` makes a longer shift.
docs/scenarios.md describes the format and every fault kind.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

from plc_runtime.config.cell import CellConfig, Point3, Quadrant
from plc_runtime.config.faults import FaultConfig, plan_problems
from plc_runtime.config.fields import scanner_field_sets
from plc_runtime.config.load import load_cell
from plc_runtime.config.person import BehaviourConfig, PersonConfig, person_problems
from plc_runtime.config.reading import read_yaml
from plc_runtime.config.schema import ConfigError, apply_overrides, build, rule


@dataclass(frozen=True, slots=True)
class TaskPhase:
    quadrant: Quadrant = field(metadata=rule(doc="The quadrant the robot works in"))
    start_s: float = field(metadata=rule(ge=0, doc="From this time on"))


@dataclass(frozen=True, slots=True)
class StandInTaskConfig:
    """The robot's task for the kinematic stand-in of ``plc-runtime simulate``."""

    speed_mps: float | None = field(
        default=None, metadata=rule(gt=0, doc="TCP speed at fraction 1 (default speeds.full_tcp_mps)")
    )
    left: tuple[Point3, ...] = field(
        default=(),
        metadata=rule(doc="TCP path in the left quadrant, cycled (default: a sorting path near the base)"),
    )
    right: tuple[Point3, ...] = field(default=(), metadata=rule(doc="TCP path in the right quadrant, cycled"))
    schedule: tuple[TaskPhase, ...] = field(
        default=(),
        metadata=rule(doc="Where the robot works from when (default: robot.working_quadrant throughout)"),
    )


@dataclass(frozen=True, slots=True)
class StationLayout:
    """The operator and their workplace, shared by a ``shift`` and a ``workflow``: one station per
    quadrant beside the quadrant split line, and the point over the table the hand reaches to."""

    operator: str = field(default="operator", metadata=rule(doc="The operator's name"))
    height_m: float = field(default=1.75, metadata=rule(ge=1.0, le=2.2, doc="The operator's height"))
    walk_speed_mps: float = field(
        default=1.0, metadata=rule(gt=0, le=1.6, doc="The operator's walking speed")
    )
    station_x_m: float = field(default=1.25, metadata=rule(doc="Where the operator stands to assemble (x)"))
    station_offset_m: float = field(
        default=0.22, metadata=rule(gt=0, doc="Station distance from the quadrant split line (y)")
    )
    reach_x_m: float = field(default=0.7, metadata=rule(doc="The point over the table the hand goes to (x)"))
    reach_offset_m: float = field(
        default=0.15, metadata=rule(ge=0, doc="Its distance from the split line (y)")
    )
    reach_z_m: float = field(default=0.95, metadata=rule(ge=0, doc="Its height"))

    def station_xy(self, quadrant: int, split_y_m: float) -> tuple[float, float]:
        """Where the operator stands at quadrant ``quadrant``'s station (0 left, 1 right)."""
        return self.station_x_m, split_y_m + SIDE[quadrant] * self.station_offset_m

    def reach_point(self, quadrant: int, split_y_m: float) -> Point3:
        """The point over that quadrant's table the operator's hand reaches to."""
        return Point3(self.reach_x_m, split_y_m + SIDE[quadrant] * self.reach_offset_m, self.reach_z_m)


SIDE = (1.0, -1.0)  # left (y above the split line), right


@dataclass(frozen=True, slots=True)
class ShiftConfig(StationLayout):
    """The seed's assembly shift: the operator assembles at a station in one quadrant, reaching over
    the table, while the robot sorts in the other; after each unit they swap."""

    units: int = field(default=2, metadata=rule(ge=1, doc="Units assembled in the shift"))
    first_quadrant: Quadrant = field(default="right", metadata=rule(doc="The operator's quadrant for unit 1"))
    assembly_s: float = field(default=40.0, metadata=rule(gt=0, doc="Assembly time per unit"))
    reach_every_s: float = field(
        default=8.0, metadata=rule(gt=0, doc="A reach over the table every this many s")
    )
    reach_s: float = field(default=2.5, metadata=rule(gt=0, doc="One reach (out, hold, back)"))
    entry_x_m: float = field(default=5.5, metadata=rule(doc="The operator comes from and leaves to this x"))
    wait_x_m: float = field(
        default=3.4, metadata=rule(doc="At a swap the operator waits here, outside the protective fields")
    )
    swap_wait_s: float = field(default=3.0, metadata=rule(ge=0, doc="How long the operator waits at a swap"))
    behaviour: BehaviourConfig = field(default_factory=BehaviourConfig)
    split_y_m: float = field(
        default=0.0, metadata=rule(doc="The cell's quadrant split line (its area.centre_y_m)")
    )


@dataclass(frozen=True, slots=True)
class WorkflowConfig(StationLayout):
    """The shared, event-driven workflow of ``plc-runtime kpi`` (``study/workflow.py``): one station
    per quadrant holding one kit; the robot fills empty stations, the operator assembles ready ones
    the robot has left, waiting outside the fields in between. Every mode runs the same workflow;
    in ``autonomous`` the robot assembles and there is no operator."""

    units: int = field(
        default=3,
        metadata=rule(
            ge=1, doc="Units to produce; the run ends when the last is done (not used with shift_s)"
        ),
    )
    assembly_s: float = field(
        default=40.0, metadata=rule(gt=0, doc="The operator's assembly time per unit (mean)")
    )
    assembly_cv: float = field(
        default=0.0,
        metadata=rule(
            ge=0, le=1, doc="Its spread: coefficient of variation of a lognormal (0 = always assembly_s)"
        ),
    )
    reach_every_s: float = field(
        default=8.0, metadata=rule(gt=0, doc="While assembling, a reach over the table every this many s")
    )
    reach_s: float = field(default=2.5, metadata=rule(gt=0, doc="One reach (out, hold, back)"))
    operator_present: bool = field(
        default=True,
        metadata=rule(doc="false: nobody takes the kits (the robot fills both stations, then waits)"),
    )
    wait_x_m: float = field(
        default=4.6, metadata=rule(doc="Between kits the operator waits here (x), outside the fields")
    )
    wait_y_m: float = field(default=0.0, metadata=rule(doc="... and here (y)"))
    behaviour: BehaviourConfig = field(default_factory=BehaviourConfig)
    reject_probability: float = field(
        default=0.0,
        metadata=rule(ge=0, le=1, doc="Chance that a finished unit is a reject (seeded; quality)"),
    )
    ideal_ct_s: float | None = field(
        default=None,
        metadata=rule(
            gt=0,
            doc="OEE's ideal cycle time; null = in every HRC mode the larger of assembly_s and the "
            "robot's planned work per unit at full speed, in autonomous the robot's planned work "
            "with its assembly",
        ),
    )
    shift_s: float | None = field(
        default=None,
        metadata=rule(
            gt=0,
            le=86400,
            doc="A planned shift: the run makes units until it ends, and it is OEE's planned time; "
            "null = the run makes `units` and its planned time is its steady-state length",
        ),
    )
    max_unit_s: float = field(
        default=600.0,
        metadata=rule(
            gt=0, doc="Without duration_s the run ends after units x this at the latest (a deadlock guard)"
        ),
    )


@dataclass(frozen=True, slots=True)
class ScenarioConfig:
    name: str = field(metadata=rule(doc="Name of the scenario (output folder out/NAME/)"))
    duration_s: float | None = field(
        default=None,
        metadata=rule(
            gt=0, doc="How long the scenario runs (default with a shift or workflow.shift_s: its length)"
        ),
    )
    cell: str = field(default="../cell.yaml", metadata=rule(doc="Cell config, relative to this file"))
    seed: int = field(default=0, metadata=rule(ge=0, doc="Seed of every random choice of the run"))
    persons: tuple[PersonConfig, ...] = field(default=(), metadata=rule(doc="The people in the cell"))
    source: str = field(
        default="", metadata=rule(internal=True, doc="Set by the loader: the file it came from")
    )
    faults: tuple[FaultConfig, ...] = field(
        default=(), metadata=rule(doc="The fault plan (docs/scenarios.md)")
    )
    task: StandInTaskConfig | None = field(default=None, metadata=rule(doc="The robot's task in simulate"))
    shift: ShiftConfig | None = field(default=None, metadata=rule(doc="An assembly shift, expanded on load"))
    cell_overrides: tuple[str, ...] = field(
        default=(), metadata=rule(doc="KEY=VALUE overrides of the cell config, as --set gives them")
    )
    workflow: WorkflowConfig | None = field(
        default=None, metadata=rule(doc="The KPI study's event-driven workflow (docs/kpi.md)")
    )

    @property
    def cell_path(self) -> Path:
        return (Path(self.source).parent / self.cell).resolve()

    @property
    def length_s(self) -> float:
        assert self.duration_s is not None, "load_scenario resolves the duration"
        return self.duration_s


def load_scenario(path: str | Path, overrides: Sequence[str] = ()) -> ScenarioConfig:
    """Read, override, validate, expand a shift. The result always has a duration."""
    from plc_runtime.config.shift import expand_shift

    path = Path(path)
    source = str(path)
    raw = read_yaml(path)
    if raw is None:
        raise ConfigError([f"{source}: the file is empty"])
    raw = apply_overrides(raw, overrides, source)
    scenario = dataclasses.replace(build(ScenarioConfig, raw, source), source=source)
    problems: list[str] = []
    if scenario.shift is not None and scenario.task is not None:
        problems.append(f"{source}: task: a shift makes its own task; give either shift or task")
    if scenario.workflow is not None and (scenario.shift is not None or scenario.task is not None):
        problems.append(
            f"{source}: workflow: a workflow makes its own task and operator; give no shift or task with it"
        )
    if scenario.workflow is not None and scenario.workflow.shift_s is not None and scenario.duration_s:
        problems.append(
            f"{source}: duration_s: a workflow with shift_s runs for its shift; give no duration_s with it"
        )
    if scenario.duration_s is None and scenario.shift is None and scenario.workflow is None:
        problems.append(f"{source}: duration_s: missing key (or give a shift or a workflow)")
    for i, person in enumerate(scenario.persons):
        problems += person_problems(person, f"{source}: persons[{i}]")
    problems += plan_problems(scenario.faults, source)
    task = scenario.task
    if task is not None:
        starts = [phase.start_s for phase in task.schedule]
        if starts != sorted(starts):
            problems.append(f"{source}: task.schedule: must be in order of start_s, got {starts}")
    if problems:
        raise ConfigError(problems)
    if scenario.shift is not None:
        scenario = expand_shift(scenario, scenario.shift)
    workflow = scenario.workflow
    if workflow is not None and scenario.duration_s is None:
        length_s = workflow.shift_s if workflow.shift_s is not None else workflow.units * workflow.max_unit_s
        scenario = replace(scenario, duration_s=length_s)
    names = [p.name for p in scenario.persons]
    for i, name in enumerate(names):
        if names.count(name) > 1:
            raise ConfigError(
                [f"{source}: persons[{i}].name: must be unique, {name!r} is used {names.count(name)} times"]
            )
    return scenario


def check_against_cell(scenario: ScenarioConfig, cfg: CellConfig) -> None:
    """The checks that need the cell: fault targets name its scanners and their OSSD pairs."""
    pairs = {
        s.name: max(len(fs.protective_fields) for fs in scanner_field_sets(s, cfg.area)) for s in cfg.scanners
    }
    problems = plan_problems(scenario.faults, scenario.source, pairs)
    workflow = scenario.workflow
    if workflow is not None:
        names = [p.name for p in scenario.persons]
        if workflow.operator_present and workflow.operator in names:
            problems.append(
                f"{scenario.source}: workflow.operator: {workflow.operator!r} is also the name of a person"
            )
    if scenario.shift is not None and scenario.shift.split_y_m != cfg.area.centre_y_m:
        problems.append(
            f"{scenario.source}: shift.split_y_m: must equal the cell's area.centre_y_m "
            f"({cfg.area.centre_y_m:g}), got {scenario.shift.split_y_m:g}"
        )
    if problems:
        raise ConfigError(problems)


CELL_PREFIX = "cell."


def split_cell_overrides(items: Sequence[str]) -> tuple[list[str], list[str]]:
    """Split ``--set`` items into scenario and cell overrides: ``cell.KEY=V`` is the cell's KEY
    (``cell=PATH`` stays the scenario's own key, the cell file it uses)."""
    scenario, cell = [], []
    for item in items:
        if item.startswith(CELL_PREFIX):
            cell.append(item[len(CELL_PREFIX) :])
        else:
            scenario.append(item)
    return scenario, cell


def load_with_cell(
    path: str | Path,
    overrides: Sequence[str] = (),
    cell_path: str | Path | None = None,
    cell_overrides: Sequence[str] = (),
) -> tuple[ScenarioConfig, CellConfig]:
    """The scenario and its cell (``cell_path`` replaces the scenario's own ``cell``), both validated.
    The scenario's ``cell_overrides`` apply first, then ``cell_overrides`` (the command line's)."""
    scenario = load_scenario(path, overrides)
    cfg = load_cell(cell_path or scenario.cell_path, [*scenario.cell_overrides, *cell_overrides])
    check_against_cell(scenario, cfg)
    return scenario, cfg
