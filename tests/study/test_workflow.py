"""The workflow's parts without a cell: replanning a person, the stations, the robot task's hook."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from plc_runtime.config.cell import Point3
from plc_runtime.config.load import load_cell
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
from plc_runtime.io.body import Posture
from plc_runtime.io.person import Person
from plc_runtime.robot.task import SortingTask
from plc_runtime.study.workflow import (
    EventLog,
    QualityDraw,
    Station,
    StationBoard,
    assembly_time_s,
    planned_unit_s,
)
from tests.conftest import CONFIGS

CELL = load_cell(CONFIGS / "cell.yaml")
LEFT, RIGHT = 0, 1


def walker() -> Person:
    steps = (
        StepConfig(walk=WalkStep(2.0, 0.2, 1.0)),
        StepConfig(work=WorkStep(6.0, Point3(0.8, 0.15, 0.95), reach_every_s=3.0, reach_s=1.5)),
        StepConfig(walk=WalkStep(4.5, 0.2, 1.2)),
    )
    return Person(PersonConfig(name="p", start=StartConfig(4.5, 0.2), timeline=steps))


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.floats(0.0, 12.0), min_size=1, max_size=20),
    st.floats(0.001, 3.0),
    st.sampled_from(["indifferent", "antagonistic", "helpful"]),
)
def test_a_replan_keeps_every_pose_already_seen(seen: list[float], later_s: float, kind: str) -> None:
    person = walker()
    before = {t: person.pose(t) for t in seen}
    replan_at = max(seen) + later_s
    rng = np.random.default_rng(1)
    behaviour = BehaviourConfig(kind=kind, mean_interval_s=1.0)  # type: ignore[arg-type]
    end = person.replan(replan_at, [StepConfig(walk=WalkStep(1.0, -0.2, 1.0))], behaviour, rng)
    assert end >= replan_at
    assert {t: person.pose(t) for t in seen} == before


def test_a_replan_into_the_time_already_seen_is_refused() -> None:
    person = walker()
    person.position(5.0)
    with pytest.raises(ValueError, match="would change what was seen"):
        person.replan(5.0, [StepConfig(stand=StandStep(1.0))])


def test_a_replanned_person_follows_the_new_steps_from_where_they_are() -> None:
    person = walker()
    assert person.planned_position(1.0) == pytest.approx((3.5, 0.2))  # halfway in, and not a look
    end = person.replan(1.0, [StepConfig(walk=WalkStep(3.5, -0.8, 1.0))])
    assert end == pytest.approx(2.0)
    assert person.position(1.5) == pytest.approx((3.5, -0.3))
    assert person.position(3.0) == pytest.approx((3.5, -0.8))  # then stands there


def test_a_reach_in_progress_is_finished_before_the_new_plan() -> None:
    person = walker()
    # the walk in takes 2.5 s; the first reach of the work is 2.5 to 4.0 s
    person.pose(2.6)
    end = person.replan(3.0, [StepConfig(stand=StandStep(1.0))])
    assert end == pytest.approx(5.0)  # from the reach's end, 4.0 s
    assert person.pose(3.5).posture is Posture.REACHING  # type: ignore[union-attr]
    assert person.pose(4.5).posture is Posture.STANDING  # type: ignore[union-attr]


def board(units: int, robot_assembles: bool = False, reject: float = 0.0) -> tuple[StationBoard, EventLog]:
    log = EventLog()
    return StationBoard(units, robot_assembles, log, QualityDraw(reject, seed=4)), log


def test_the_robot_starts_no_more_kits_than_the_units_asked_for() -> None:
    stations, _ = board(units=1)
    assert stations.may_fill(LEFT) and stations.may_fill(RIGHT)
    stations.observe_filling([1, 0])  # a part placed at the left station
    assert stations.states == [Station.FILLING, Station.EMPTY]
    assert stations.may_fill(LEFT) and not stations.may_fill(RIGHT)


def test_a_kit_waiting_to_be_taken_is_neither_filled_nor_waited_at() -> None:
    stations, log = board(units=3)
    stations.observe_filling([1, 0])
    stations.handed_over(LEFT)
    assert stations.states[LEFT] is Station.READY
    assert not stations.may_fill(LEFT) and not stations.may_wait(LEFT)
    stations.start_assembly(LEFT)
    assert not stations.may_fill(LEFT) and not stations.may_wait(LEFT)
    stations.finish(LEFT, "operator")
    assert stations.may_fill(LEFT) and stations.may_wait(LEFT)
    assert [e.event for e in log.events] == ["kit_ready", "assembly_start", "unit_done"]
    assert stations.units_done == 1 and not stations.done


def test_the_operator_takes_the_oldest_ready_kit_the_robot_has_left() -> None:
    stations, _ = board(units=3)
    stations.observe_filling([0, 1])
    stations.handed_over(RIGHT)  # kit 1
    stations.observe_filling([1, 0])
    stations.handed_over(LEFT)  # kit 2
    assert stations.ready_for(robot_quadrants={LEFT}) == RIGHT
    assert stations.ready_for(robot_quadrants=set()) == RIGHT  # the older kit first
    assert stations.ready_for(robot_quadrants={RIGHT}) == LEFT
    assert stations.ready_for(robot_quadrants={LEFT, RIGHT}) is None


def test_in_autonomous_mode_the_hand_over_completes_the_unit() -> None:
    stations, log = board(units=1, robot_assembles=True)
    stations.observe_filling([1, 0])
    stations.handed_over(LEFT)
    assert stations.done and stations.states[LEFT] is Station.EMPTY
    assert log.events[-1].event == "unit_done" and log.events[-1].by == "robot"


def test_rejects_are_drawn_per_unit_and_the_same_for_every_board() -> None:
    draws = [QualityDraw(0.5, seed=4).good(unit) for unit in range(1, 41)]
    assert draws == [QualityDraw(0.5, seed=4).good(unit) for unit in range(1, 41)]
    assert 5 < draws.count(False) < 35
    assert all(QualityDraw(0.0, seed=4).good(unit) for unit in range(1, 41))


def test_assembly_times_are_lognormal_about_their_mean() -> None:
    workflow = WorkflowConfig(assembly_s=40.0, assembly_cv=0.2)
    times = np.array([assembly_time_s(workflow, seed=2, unit=u) for u in range(1, 2001)])
    assert times.mean() == pytest.approx(40.0, rel=0.03)
    assert times.std() / times.mean() == pytest.approx(0.2, rel=0.1)
    assert assembly_time_s(WorkflowConfig(assembly_s=40.0), seed=2, unit=7) == 40.0


def drive(task: SortingTask, steps: int, dt: float = 0.01) -> list[tuple[str, int, int]]:
    """A perfect arm: (job, quadrant of the current operation, parts sorted) after each step."""
    log = []
    for _ in range(steps):
        task.setpoint((0, 0))
        task.advance(dt)
        log.append((task.progress.job, task.target_quadrant, task.progress.parts_sorted))
    return log


def test_with_every_kit_begun_the_robot_waits_instead_of_sorting() -> None:
    stations, _ = board(units=1)
    task = SortingTask(CELL, np.array([0.5, 0.2, 0.9]), np.eye(3), stations)
    log = drive(task, 6000)  # 60 s: one kit takes about 25 s of path time
    assert stations.states[LEFT] is Station.READY
    assert log[-1][0] == "wait" and log[-1][2] == 6  # one kit, then nothing more
    # waiting: in the right quadrant, the left kit is the operator's
    assert log[-1][1] == RIGHT


def test_the_robot_waits_where_it_is_when_the_other_kit_is_taken_too() -> None:
    stations, _ = board(units=2)
    task = SortingTask(CELL, np.array([0.5, 0.2, 0.9]), np.eye(3), stations)
    drive(task, 3500)
    stations.start_assembly(LEFT)  # the operator took kit 1
    log = drive(task, 4000)
    assert stations.states == [Station.ASSEMBLING, Station.READY]
    assert log[-1][0] == "wait" and log[-1][1] == RIGHT and log[-1][2] == 12


def test_without_a_policy_the_task_keeps_alternating_as_before() -> None:
    cfg = dataclasses.replace(CELL, task=dataclasses.replace(CELL.task, units=2))
    task = SortingTask(cfg, np.array([0.5, 0.2, 0.9]), np.eye(3))
    log = drive(task, 8000)
    assert task.progress.done and task.progress.parts_sorted == 12
    assert all(job != "wait" for job, _, _ in log)


def test_the_planned_unit_is_the_robots_work_at_full_speed() -> None:
    planned = planned_unit_s(CELL)
    autonomous = dataclasses.replace(CELL, cell=dataclasses.replace(CELL.cell, mode="autonomous"))
    assembly = sum(step.duration_s for step in CELL.task.assembly)
    assert 10.0 < planned < 60.0
    assert planned_unit_s(autonomous) == pytest.approx(planned + assembly, abs=0.01)
    slow = dataclasses.replace(CELL, task=dataclasses.replace(CELL.task, grasp_dwell_s=1.4))
    assert planned_unit_s(slow) == pytest.approx(planned + 6 * 1.0, abs=0.01)  # one more second per part
