"""The stopping table measured from the robot model: one row recomputed by hand, monotone, cached."""

from __future__ import annotations

import itertools
import math

import pytest

from plc_runtime.config.load import load_cell
from plc_runtime.logic.stopping import StoppingRow, governing_stop, monotone
from plc_runtime.robot.stopping import measure_row, robot_key, stopping_table
from tests.conftest import CONFIGS


def test_a_category_2_row_from_the_models_own_deceleration_and_reaction() -> None:
    cfg = load_cell(CONFIGS / "cell.yaml")
    v, a, dt = 0.5, cfg.robot.category_2_deceleration_mps2, 1 / cfg.rtde.base_rate_hz
    row = measure_row(cfg, 2, v)
    # the reference: from the step that gets the stop its speed falls by a dt per step (the model
    # reacts in that same step), so it rests after n steps and has run dt x sum(v - k a dt)
    n = math.ceil(v / (a * dt))
    reference_m = dt * sum(max(0.0, v - k * a * dt) for k in range(1, n + 1))
    assert n == 13 and reference_m == pytest.approx(0.02304)
    # the joints follow the reference through the PD loop with velocity feedforward, critically
    # damped at omega = sqrt(kp) = 50 rad/s: they travel the reference's path plus at most the
    # lag of a first-order follower, v x 2 / omega, and stand still only after the reference
    omega = math.sqrt(cfg.control.kp_per_s2[0])
    assert reference_m <= row.distance_m <= reference_m + v * 2.0 / omega
    assert n * dt <= row.time_s <= n * dt + 6.0 / omega  # settled within a few time constants


def test_the_table_is_monotone_and_the_larger_of_specified_and_measured_governs() -> None:
    cfg = load_cell(CONFIGS / "cell.yaml")
    table = stopping_table(cfg)
    for category in (0, 1, 2):
        rows = table.of(category)
        assert len(rows) >= 6
        assert all(b.time_s >= a.time_s and b.distance_m >= a.distance_m for a, b in itertools.pairwise(rows))
    # 0.48 m/s takes the 0.5 m/s row (the next faster): measured 0.216 s > specified 0.35 x 0.48
    stop = governing_stop(table, 0.48, 1.0, 0.35, "braking")
    assert stop.governs == "measured" and stop.time_s == table.row_at(2, 0.5).time_s
    assert governing_stop(table, 1.0, 1.0, 3.0, "braking").governs == "specified"
    assert monotone([StoppingRow(2, 0.2, 0.3, 0.01), StoppingRow(2, 0.1, 0.5, 0.02)]) == (
        StoppingRow(2, 0.1, 0.5, 0.02),
        StoppingRow(2, 0.2, 0.5, 0.02),
    )


def test_computed_once_per_robot_config() -> None:
    cfg = load_cell(CONFIGS / "cell.yaml")
    assert stopping_table(cfg) is stopping_table(load_cell(CONFIGS / "cell.yaml"))
    heavier = load_cell(CONFIGS / "cell.yaml", ["robot.category_2_deceleration_mps2=3.0"])
    assert robot_key(heavier) != robot_key(cfg)
    assert stopping_table(heavier).row_at(2, 1.0).time_s > stopping_table(cfg).row_at(2, 1.0).time_s
    # a change outside the robot (a scanner) keeps the table
    other = load_cell(CONFIGS / "cell.yaml", ["scanners[0].height_m=0.45"])
    assert stopping_table(other) is stopping_table(cfg)
