"""Persons: scripts (waypoints, timelines), postures over time, ARIAC behaviours, speed validation."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from plc_runtime.config.cell import Point3
from plc_runtime.config.person import (
    BehaviourConfig,
    PersonConfig,
    ReachStep,
    StandStep,
    StartConfig,
    StepConfig,
    WalkStep,
    Waypoint,
    WorkStep,
)
from plc_runtime.config.scenario import load_scenario
from plc_runtime.config.schema import ConfigError
from plc_runtime.io.body import Posture
from plc_runtime.io.person import Person

ROBOT = (0.0, 0.0)


def timeline_person(
    *steps: StepConfig, behaviour: BehaviourConfig | None = None, **extra: object
) -> PersonConfig:
    return PersonConfig(
        name="p",
        start=StartConfig(4.0, 0.2),
        timeline=steps,
        behaviour=behaviour or BehaviourConfig(),
        **extra,  # type: ignore[arg-type]
    )


def test_waypoints_walk_at_their_speed_and_dwell() -> None:
    cfg = PersonConfig(
        name="p",
        appear_s=1.0,
        waypoints=(Waypoint(5.0, 0.2, dwell_s=2.0), Waypoint(3.0, 0.2, speed_mps=0.5, dwell_s=1.0)),
        leave_after_last=True,
    )
    person = Person(cfg, ROBOT)
    assert person.position(0.5) is None  # not there yet
    assert person.position(2.0) == pytest.approx((5.0, 0.2))
    assert person.position(5.0) == pytest.approx((4.0, 0.2))  # 1 m walked in 2 s
    assert person.pose(5.0).posture is Posture.WALKING  # type: ignore[union-attr]
    assert person.pose(7.5).posture is Posture.STANDING  # type: ignore[union-attr]
    assert person.position(8.0) is None  # left after the last dwell (arrived at 7 s, dwelt 1 s)


def test_timeline_walks_works_reaching_every_n_seconds_and_leaves() -> None:
    target = Point3(0.7, 0.15, 0.95)
    cfg = timeline_person(
        StepConfig(walk=WalkStep(1.25, 0.2, speed_mps=1.0)),
        StepConfig(work=WorkStep(duration_s=20.0, reach_to=target, reach_every_s=5.0, reach_s=2.0)),
        StepConfig(leave=WalkStep(4.0, 0.2, speed_mps=1.25)),
    )
    person = Person(cfg, ROBOT)
    arrive = 2.75
    assert person.position(arrive) == pytest.approx((1.25, 0.2))
    reaching = [person.pose(arrive + k * 5.0 + 1.0) for k in range(4)]  # the middle of each reach
    assert all(p is not None and p.posture is Posture.REACHING and p.extension == 1.0 for p in reaching)
    between = person.pose(arrive + 3.5)
    assert between is not None and between.posture is Posture.STANDING
    facing = math.atan2(target.y_m - 0.2, target.x_m - 1.25)
    assert reaching[0].heading_rad == pytest.approx(facing)  # type: ignore[union-attr]
    leaving = person.pose(arrive + 20.0 + 1.0)
    assert leaving is not None and leaving.posture is Posture.LEAVING
    assert person.position(arrive + 20.0 + 2.2 + 0.01) is None  # 2.75 m at 1.25 m/s, then gone


def test_standing_heading_can_be_set_and_reach_uses_the_arm_on_the_target_side() -> None:
    cfg = timeline_person(
        StepConfig(stand=StandStep(1.0, heading_rad=math.pi)),
        StepConfig(reach=ReachStep(Point3(3.5, -0.3, 1.0), duration_s=1.0)),
    )
    person = Person(cfg, ROBOT)
    assert person.pose(0.5).heading_rad == pytest.approx(math.pi)  # type: ignore[union-attr]
    reach = person.pose(1.5)
    assert reach is not None and reach.arm == "left"  # facing -x, a point at lower y is on the left


def test_antagonistic_person_comes_close_to_the_robot_and_is_reproducible_from_the_seed() -> None:
    behaviour = BehaviourConfig(kind="antagonistic", mean_interval_s=5.0, approach_distance_m=0.6)
    cfg = timeline_person(StepConfig(stand=StandStep(60.0)), behaviour=behaviour)
    person = Person(cfg, ROBOT, seed=4, horizon_s=60.0)
    distances = [math.dist(person.position(t / 10) or (9, 9), ROBOT) for t in range(600)]
    assert min(distances) == pytest.approx(0.6, abs=0.02)
    assert max(distances) == pytest.approx(math.dist((4.0, 0.2), ROBOT), abs=1e-6)
    again = Person(cfg, ROBOT, seed=4, horizon_s=60.0)
    assert again.segments == person.segments
    assert Person(cfg, ROBOT, seed=5, horizon_s=60.0).segments != person.segments


def test_helpful_person_keeps_its_distance_and_pauses_now_and_then() -> None:
    behaviour = BehaviourConfig(kind="helpful", keep_distance_m=1.5, mean_interval_s=3.0, pause_s=(1.0, 1.0))
    cfg = timeline_person(
        StepConfig(walk=WalkStep(0.5, 0.2, speed_mps=1.0)),
        StepConfig(work=WorkStep(10.0, reach_to=Point3(0.2, 0.0, 0.9))),
        behaviour=behaviour,
    )
    person = Person(cfg, ROBOT, seed=1, horizon_s=40.0)
    indifferent = Person(timeline_person(*cfg.timeline), ROBOT)
    floor = [math.dist(p, ROBOT) for t in range(400) if (p := person.position(t / 10)) is not None]
    assert min(floor) >= 1.5 - 1e-9
    target = next(s.reach_to_m for s in person.segments if s.reach_to_m is not None)
    assert math.dist(target[:2], ROBOT) == pytest.approx(1.5)
    assert person.end_s > indifferent.end_s + 0.99  # at least one pause was inserted


def test_indifferent_person_follows_the_script_exactly() -> None:
    cfg = timeline_person(StepConfig(walk=WalkStep(1.0, 0.2)), StepConfig(stand=StandStep(5.0)))
    person = Person(cfg, ROBOT, seed=9, horizon_s=100.0)
    assert [(s.t0, s.t1) for s in person.segments] == [(0.0, 3.0), (3.0, 8.0)]


def test_speed_above_the_walking_speed_limit_is_a_config_error(tmp_path: Path) -> None:
    path = tmp_path / "s.yaml"
    path.write_text(
        "name: s\nduration_s: 5\npersons:\n  - name: runner\n    start: {x_m: 4, y_m: 0}\n"
        "    timeline:\n      - walk: {x_m: 1, y_m: 0, speed_mps: 2.0}\n"
    )
    with pytest.raises(ConfigError) as error:
        load_scenario(path)
    assert f"{path}: persons[0].timeline[0].walk.speed_mps: must be <= max_speed_mps (1.6), got 2" in str(
        error.value
    )
    path.write_text(path.read_text().replace("name: runner", "name: runner\n    max_speed_mps: 2.5"))
    assert load_scenario(path).persons[0].max_speed_mps == 2.5  # a user may study faster people, explicitly


@pytest.mark.parametrize(
    ("person", "message"),
    [
        ("{name: a, start: {x_m: 1, y_m: 0}}", "persons[0]: give either waypoints or a timeline"),
        ("{name: a, timeline: [{stand: {duration_s: 1}}]}", "persons[0].start: missing key"),
        (
            "{name: a, start: {x_m: 1, y_m: 0},"
            " timeline: [{stand: {duration_s: 1}, walk: {x_m: 0, y_m: 0}}]}",
            "persons[0].timeline[0]: must have exactly one of walk, stand, work, reach, leave, got 2",
        ),
        (
            "{name: a, start: {x_m: 1, y_m: 0},"
            " timeline: [{leave: {x_m: 5, y_m: 0}}, {stand: {duration_s: 1}}]}",
            "persons[0].timeline[0].leave: must be the last step",
        ),
        (
            "{name: a, start: {x_m: 1, y_m: 0}, timeline: [{stand: {duration_s: -1}}]}",
            "persons[0].timeline[0].stand.duration_s: must be > 0, got -1",
        ),
        (
            "{name: a, height_m: 3.0, waypoints: [{x_m: 1, y_m: 0}]}",
            "persons[0].height_m: must be <= 2.2, got 3",
        ),
    ],
)
def test_bad_person_gets_a_message_naming_the_key(tmp_path: Path, person: str, message: str) -> None:
    path = tmp_path / "s.yaml"
    path.write_text(f"name: s\nduration_s: 5\npersons:\n  - {person}\n")
    with pytest.raises(ConfigError) as error:
        load_scenario(path)
    assert message in str(error.value)


def test_an_antagonistic_person_who_stays_after_the_script_keeps_approaching_until_the_run_ends() -> None:
    behaviour = BehaviourConfig(kind="antagonistic", mean_interval_s=4.0, approach_distance_m=0.8)
    cfg = PersonConfig(name="p", waypoints=(Waypoint(3.0, 0.2, dwell_s=1.0),), behaviour=behaviour)
    person = Person(cfg, ROBOT, seed=2, horizon_s=40.0)
    late = [math.dist(p, ROBOT) for t in range(100, 400) if (p := person.position(t / 10)) is not None]
    assert min(late) == pytest.approx(0.8, abs=0.02)  # approaches after its one-second script
