"""A scenario's person: the schema of its script (timeline steps, behaviour) and its rules.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from plc_runtime.config.cell import Point3
from plc_runtime.config.schema import rule

WALKING_SPEED_LIMIT_MPS = 1.6  # ISO 13855 walking speed K


@dataclass(frozen=True, slots=True)
class Waypoint:
    x_m: float = field(metadata=rule(doc="Floor position in the cell frame"))
    y_m: float = field(metadata=rule(doc="Floor position in the cell frame"))
    speed_mps: float = field(default=1.0, metadata=rule(gt=0, doc="Walking speed towards this waypoint"))
    dwell_s: float = field(default=0.0, metadata=rule(ge=0, doc="Time spent standing here"))


@dataclass(frozen=True, slots=True)
class Point2:
    x_m: float = field(metadata=rule(doc="Floor position in the cell frame"))
    y_m: float = field(metadata=rule(doc="Floor position in the cell frame"))


@dataclass(frozen=True, slots=True)
class StartConfig:
    x_m: float = field(metadata=rule(doc="Where the person appears, cell frame"))
    y_m: float = field(metadata=rule(doc="Where the person appears, cell frame"))
    heading_rad: float | None = field(
        default=None, metadata=rule(doc="Facing (0 = +x); null = towards the robot")
    )


@dataclass(frozen=True, slots=True)
class WalkStep:
    x_m: float = field(metadata=rule(doc="Walk to this floor point"))
    y_m: float = field(metadata=rule(doc="Walk to this floor point"))
    speed_mps: float = field(default=1.0, metadata=rule(gt=0, doc="Walking speed"))


@dataclass(frozen=True, slots=True)
class StandStep:
    duration_s: float = field(metadata=rule(gt=0, doc="How long the person stands"))
    heading_rad: float | None = field(default=None, metadata=rule(doc="Turn to face this way; null = keep"))


@dataclass(frozen=True, slots=True)
class WorkStep:
    duration_s: float = field(metadata=rule(gt=0, doc="How long the person works at this station"))
    reach_to: Point3 = field(metadata=rule(doc="The point over the table the hand goes to"))
    reach_every_s: float = field(
        default=10.0, metadata=rule(gt=0, doc="One reach starts every this many seconds")
    )
    reach_s: float = field(default=2.0, metadata=rule(gt=0, doc="How long one reach lasts (out, hold, back)"))
    arm: Literal["left", "right", "nearest"] = field(
        default="nearest", metadata=rule(doc="The arm that reaches")
    )


@dataclass(frozen=True, slots=True)
class ReachStep:
    to: Point3 = field(metadata=rule(doc="The point the hand goes to"))
    duration_s: float = field(default=2.0, metadata=rule(gt=0, doc="Out, hold, back"))
    arm: Literal["left", "right", "nearest"] = field(
        default="nearest", metadata=rule(doc="The arm that reaches")
    )


@dataclass(frozen=True, slots=True)
class StepConfig:
    """One step of a timeline: exactly one of its keys."""

    walk: WalkStep | None = field(default=None, metadata=rule(doc="Walk to a point"))
    stand: StandStep | None = field(default=None, metadata=rule(doc="Stand still"))
    work: WorkStep | None = field(
        default=None, metadata=rule(doc="Work here, reaching over the table every n s")
    )
    reach: ReachStep | None = field(default=None, metadata=rule(doc="Reach towards a point once"))
    leave: WalkStep | None = field(default=None, metadata=rule(doc="Walk to a point and leave the scene"))

    def keys(self) -> list[str]:
        return [k for k in ("walk", "stand", "work", "reach", "leave") if getattr(self, k) is not None]


Behaviour = Literal["indifferent", "antagonistic", "helpful"]


@dataclass(frozen=True, slots=True)
class BehaviourConfig:
    kind: Behaviour = field(
        default="indifferent", metadata=rule(doc="indifferent | antagonistic | helpful (ARIAC)")
    )
    mean_interval_s: float = field(
        default=20.0,
        metadata=rule(gt=0, doc="Mean time between approaches (antagonistic) or pauses (helpful)"),
    )
    approach_distance_m: float = field(
        default=0.6,
        metadata=rule(ge=0, doc="antagonistic: how close (floor distance) it comes to the robot base"),
    )
    linger_s: tuple[float, float] = field(
        default=(1.0, 3.0),
        metadata=rule(doc="antagonistic: it stays near the robot this long (uniform min, max)"),
    )
    keep_distance_m: float = field(
        default=1.5,
        metadata=rule(ge=0, doc="helpful: never nearer the robot base than this (floor distance)"),
    )
    pause_s: tuple[float, float] = field(
        default=(1.0, 3.0),
        metadata=rule(doc="helpful: a pause to give way lasts this long (uniform min, max)"),
    )
    speed_mps: float = field(
        default=1.2, metadata=rule(gt=0, doc="Walking speed of the behaviour's own moves")
    )


@dataclass(frozen=True, slots=True)
class PersonConfig:
    name: str = field(metadata=rule(doc="Name in traces"))
    waypoints: tuple[Waypoint, ...] = field(
        default=(), metadata=rule(doc="The path, in order (or give a timeline)")
    )
    appear_s: float = field(default=0.0, metadata=rule(ge=0, doc="When the person enters the scene"))
    leave_after_last: bool = field(default=False, metadata=rule(doc="Vanish after the last waypoint's dwell"))
    height_m: float = field(default=1.75, metadata=rule(ge=1.0, le=2.2, doc="Body height H"))
    start: StartConfig | None = field(
        default=None, metadata=rule(doc="Timeline scripts: where the person appears")
    )
    timeline: tuple[StepConfig, ...] = field(
        default=(), metadata=rule(doc="Steps in order (or give waypoints)")
    )
    behaviour: BehaviourConfig = field(default_factory=BehaviourConfig)
    max_speed_mps: float = field(
        default=WALKING_SPEED_LIMIT_MPS, metadata=rule(gt=0, doc="No speed of this person may exceed this")
    )


def person_problems(person: PersonConfig, where: str) -> list[str]:
    """Checks that need more than one key of a person (the schema checked types and bounds)."""
    problems: list[str] = []
    if bool(person.waypoints) == bool(person.timeline):
        problems.append(
            f"{where}: give either waypoints or a timeline (with start), "
            f"got {'both' if person.waypoints else 'neither'}"
        )
    if person.timeline and person.start is None:
        problems.append(f"{where}.start: missing key (a timeline starts at start)")
    if person.waypoints and person.start is not None:
        problems.append(f"{where}.start: waypoints start at the first waypoint; remove start")
    limit = person.max_speed_mps

    def check_speed(path: str, speed: float) -> None:
        if speed > limit:
            problems.append(f"{path}: must be <= max_speed_mps ({limit:g}), got {speed:g}")

    for i, wp in enumerate(person.waypoints):
        check_speed(f"{where}.waypoints[{i}].speed_mps", wp.speed_mps)
    for i, step in enumerate(person.timeline):
        keys = step.keys()
        if len(keys) != 1:
            problems.append(
                f"{where}.timeline[{i}]: must have exactly one of walk, stand, work, reach, leave, "
                f"got {len(keys)}"
            )
            continue
        walk = step.walk or step.leave
        if walk is not None:
            check_speed(f"{where}.timeline[{i}].{keys[0]}.speed_mps", walk.speed_mps)
        if step.leave is not None and i != len(person.timeline) - 1:
            problems.append(f"{where}.timeline[{i}].leave: must be the last step")
        if step.work is not None and step.work.reach_s > step.work.reach_every_s:
            problems.append(
                f"{where}.timeline[{i}].work.reach_s: must be <= reach_every_s "
                f"({step.work.reach_every_s:g}), got {step.work.reach_s:g}"
            )
    behaviour = person.behaviour
    check_speed(f"{where}.behaviour.speed_mps", behaviour.speed_mps)
    for key in ("linger_s", "pause_s"):
        low, high = getattr(behaviour, key)
        if not 0 < low <= high:
            problems.append(f"{where}.behaviour.{key}: must satisfy 0 < min <= max, got [{low:g}, {high:g}]")
    return problems
