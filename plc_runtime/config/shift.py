"""The seed's assembly shift as a scenario: an operator timeline and a robot schedule that fit.

Unit 1: the operator walks in to the station of ``first_quadrant`` and assembles, reaching over
the table every ``reach_every_s``, while the robot sorts in the other quadrant. At each swap
the operator steps back out of the protective fields (``wait_x_m``), the robot changes to the
quadrant the operator has left, and the operator walks to the other station. After the last
unit the operator leaves. The robot's schedule follows the operator's script; a stochastic
behaviour may make the operator late for it, which is what the safety logic is there for.
"""

from __future__ import annotations

import math
from dataclasses import replace

from plc_runtime.config.cell import QUADRANTS, Quadrant
from plc_runtime.config.person import PersonConfig, StandStep, StartConfig, StepConfig, WalkStep, WorkStep
from plc_runtime.config.scenario import ScenarioConfig, ShiftConfig, StandInTaskConfig, TaskPhase

OTHER: dict[str, Quadrant] = {"left": "right", "right": "left"}


def expand_shift(scenario: ScenarioConfig, shift: ShiftConfig) -> ScenarioConfig:
    """The scenario with the shift's operator added to its persons and the shift's robot task."""
    centre_y_m = shift.split_y_m
    quadrants: list[Quadrant] = [
        shift.first_quadrant if u % 2 == 0 else OTHER[shift.first_quadrant] for u in range(shift.units)
    ]

    def station(q: str) -> tuple[float, float]:
        return shift.station_xy(QUADRANTS.index(q), centre_y_m)

    speed = shift.walk_speed_mps
    x, y = shift.entry_x_m, station(quadrants[0])[1]
    t = 0.0
    steps: list[StepConfig] = []
    schedule = [TaskPhase(OTHER[quadrants[0]], 0.0)]

    def walk(to_x: float, to_y: float) -> None:
        nonlocal x, y, t
        t += math.hypot(to_x - x, to_y - y) / speed
        x, y = to_x, to_y
        steps.append(StepConfig(walk=WalkStep(to_x, to_y, speed)))

    for u, q in enumerate(quadrants):
        if u > 0:
            walk(shift.wait_x_m, y)  # out of the protective fields of the quadrant just finished
            schedule.append(TaskPhase(quadrants[u - 1], t))  # the robot may now take that quadrant
            if shift.swap_wait_s > 0:
                steps.append(StepConfig(stand=StandStep(shift.swap_wait_s)))
                t += shift.swap_wait_s
        walk(*station(q))
        reach = shift.reach_point(QUADRANTS.index(q), centre_y_m)
        steps.append(StepConfig(work=WorkStep(shift.assembly_s, reach, shift.reach_every_s, shift.reach_s)))
        t += shift.assembly_s
    t += math.hypot(shift.entry_x_m - x, 0.0) / speed
    steps.append(StepConfig(leave=WalkStep(shift.entry_x_m, y, speed)))
    operator = PersonConfig(
        name=shift.operator,
        height_m=shift.height_m,
        start=StartConfig(shift.entry_x_m, station(quadrants[0])[1]),
        timeline=tuple(steps),
        behaviour=shift.behaviour,
    )
    duration = scenario.duration_s if scenario.duration_s is not None else math.ceil(t + 2.0)
    return replace(
        scenario,
        persons=(*scenario.persons, operator),
        task=StandInTaskConfig(schedule=tuple(schedule)),
        duration_s=duration,
    )
