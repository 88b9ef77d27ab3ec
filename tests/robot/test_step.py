"""The robot client's step: the stop rule, the register layout, start-up, bad values, config errors."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from plc_runtime.app.cli import main
from plc_runtime.config.load import load_cell
from plc_runtime.config.schema import ConfigError
from plc_runtime.robot.step import INPUT_NAMES, OUTPUT_NAMES, RobotStep, clear_cell_package, stop_category
from plc_runtime.rtde import registers as reg
from plc_runtime.rtde import variables
from tests.conftest import CONFIGS

CELL = load_cell(CONFIGS / "cell.yaml")


def package(t_s: float, **changes: Any) -> dict[str, Any]:
    values = clear_cell_package(42.0 + t_s)
    values.update(changes)
    return values


@pytest.mark.parametrize(
    ("changes", "expected"),
    [
        ({}, -1),
        ({"safety_mode": 2, "speed_scaling": 0.5}, -1),  # REDUCED still runs
        ({"safety_mode": 5, reg.OUT_STOP: True, reg.OUT_STOP_CATEGORY: 2}, 2),
        ({"safety_mode": 3, reg.OUT_STOP: True, reg.OUT_STOP_CATEGORY: 1}, 1),
        ({"safety_mode": 7}, 1),  # e-stop without a category: the harder stop
        ({reg.OUT_STOP: True, reg.OUT_STOP_CATEGORY: 2}, 2),  # the stop bit alone
        ({"speed_scaling": 0.0, reg.OUT_STOP_CATEGORY: 2}, 2),  # speed_scaling 0 alone
        ({"speed_scaling": float("nan")}, 1),
        ({"safety_mode": 9, reg.OUT_STOP_CATEGORY: 7}, 1),
    ],
)
def test_what_counts_as_a_stop_and_its_category(changes: dict[str, Any], expected: int) -> None:
    assert stop_category(package(0.0, **changes)) == expected


def test_recipes_name_real_variables_of_the_right_direction() -> None:
    for name in OUTPUT_NAMES:
        assert variables.output_type(name) is not None, name
    for name in INPUT_NAMES:
        assert variables.input_type(name) is not None, name
    assert INPUT_NAMES[:12] == (*reg.IN_Q, *reg.IN_QD)


def test_the_arm_moves_within_two_seconds_and_the_registers_carry_its_state() -> None:
    robot = RobotStep(CELL)
    first = robot.inputs()
    assert first[:6] == CELL.robot.home_q_rad and first[-1] & reg.ROBOT_STATUS_STANDSTILL
    values: tuple[Any, ...] = first
    moving_at = None
    for k in range(1, 251):
        values = robot.step(package(k * 0.008))
        if moving_at is None and robot.tcp_speed_mps > 0.05:
            moving_at = k * 0.008
    assert moving_at is not None and moving_at < 2.0
    assert values[INPUT_NAMES.index(reg.IN_HEARTBEAT)] == 250
    assert np.allclose(values[:6], robot.arm.q) and np.allclose(values[6:12], robot.arm.qd)
    assert values[INPUT_NAMES.index(reg.IN_LYAPUNOV_V)] == robot.report.lyapunov_v  # type: ignore[union-attr]
    assert values[INPUT_NAMES.index(reg.IN_TARGET_QUADRANT)] in (0, 1)


def test_a_stop_brings_the_arm_to_standstill_and_holds_it() -> None:
    robot = RobotStep(CELL)
    k = 1
    while robot.tcp_speed_mps < 0.6:  # stop in the middle of a fast transfer
        robot.step(package(k * 0.008))
        k += 1
    stop = {"safety_mode": 5, reg.OUT_STOP: True, reg.OUT_STOP_CATEGORY: 2, "speed_scaling": 0.0}
    standstill_at = None
    start = k
    for k in range(start, start + 200):
        values = robot.step(package(k * 0.008, **stop))
        if standstill_at is None and values[-1] & reg.ROBOT_STATUS_STANDSTILL:
            standstill_at = (k - start + 1) * 0.008
        if standstill_at is not None:
            assert values[-1] & reg.ROBOT_STATUS_STANDSTILL
    assert standstill_at is not None and standstill_at <= CELL.robot.stopping_time_s
    held = robot.arm.q.copy()
    for k in range(start + 200, start + 250):
        robot.step(package(k * 0.008, **stop))
    assert np.allclose(robot.arm.q, held, atol=1e-6)


def test_category_1_engages_the_brakes_at_standstill_and_category_2_holds_by_control() -> None:
    for category, braked in ((1, True), (2, False)):
        robot = RobotStep(CELL)
        for k in range(1, 150):
            robot.step(package(k * 0.008))
        for k in range(150, 300):
            robot.step(
                package(k * 0.008, safety_mode=3, **{reg.OUT_STOP: True, reg.OUT_STOP_CATEGORY: category})
            )
        assert robot.arm.braked is braked


def test_bad_values_in_a_package_stop_the_arm_instead_of_crashing() -> None:
    robot = RobotStep(CELL)
    for k in range(1, 150):
        robot.step(package(k * 0.008))
    for k in range(150, 300):
        values = robot.step(package(k * 0.008, speed_scaling=float("nan"), timestamp=float("nan")))
        assert all(np.isfinite(values[:14]))
    assert robot.report is not None and robot.report.standstill and robot.commanded == 0.0


def test_reduced_speed_is_the_product_of_scaling_and_slider() -> None:
    robot = RobotStep(CELL)
    for k in range(1, 300):
        robot.step(package(k * 0.008, speed_scaling=0.5, target_speed_fraction=0.6))
    assert robot.commanded == pytest.approx(0.3) and robot.arm.applied_fraction == pytest.approx(0.3)


def test_watchdog_defaults_to_three_rtde_periods_or_100_ms() -> None:
    assert RobotStep(CELL).watchdog_s == 0.1
    slow = dataclasses.replace(CELL, rtde=dataclasses.replace(CELL.rtde, base_rate_hz=10.0))
    assert RobotStep(slow, check_reach=False).watchdog_s == pytest.approx(0.3)
    set_cfg = dataclasses.replace(CELL, robot=dataclasses.replace(CELL.robot, client_watchdog_s=0.25))
    assert RobotStep(set_cfg).watchdog_s == 0.25


def test_an_unreachable_task_point_is_a_config_error_naming_the_key(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(ConfigError) as error:
        RobotStep(load_cell(CONFIGS / "cell.yaml", ["task.left.pick.x_m=1.4"]))
    assert "task.left.pick: not reachable by the ur5" in str(error.value)
    assert (
        main(["robot", str(CONFIGS / "cell.yaml"), "--set", "task.right.handover.x_m=2.0", "--port", "9"])
        == 2
    )
    assert "task.right.handover: not reachable" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("override", "message"),
    [
        (
            "robot.category_2_deceleration_mps2=2.0",
            "robot.category_2_deceleration_mps2: must stop from speeds.full_tcp_mps",
        ),
        ("robot.tcp_offset_m=[0, 0, 0.3]", "robot.tcp_offset_m: must lie within robot.tool_length_m"),
        ("task.left.pick.y_m=-0.1", "task.left.pick.y_m: must lie in the left quadrant"),
        ("task.parts[1].name=gear", "task.parts[1].name: must be unique"),
        ("task.right.bins[0].part=sprocket", "task.right.bins: no bin for part 'gear'"),
        ("control.kp_per_s2=[900, 900, 0, 900, 900, 900]", "control.kp_per_s2[2]: must be > 0"),
        ("robot.home_q_rad=[0, 0, 0]", "robot.home_q_rad: must be a list of 6 items"),
    ],
)
def test_robot_config_errors_name_the_key_and_the_rule(override: str, message: str) -> None:
    with pytest.raises(ConfigError) as error:
        load_cell(CONFIGS / "cell.yaml", [override])
    assert message in str(error.value)


def test_pose_task_space_keeps_the_whole_tool_orientation() -> None:
    import pinocchio as pin

    for task_space, bound in (("pose", 0.01), ("position_and_axis", None)):
        cfg = load_cell(CONFIGS / "cell.yaml", [f"control.task_space={task_space}"])
        robot = RobotStep(cfg)
        start = robot.model.tcp(robot.arm.q).rotation
        worst = 0.0
        for k in range(1, 500):
            robot.step(package(k * 0.008))
            rotation = robot.model.tcp(robot.arm.q).rotation
            worst = max(worst, float(np.linalg.norm(pin.log3(rotation @ start.T))))
            axis_angle = float(np.arccos(np.clip(rotation[:, 2] @ start[:, 2], -1.0, 1.0)))
            assert axis_angle < 0.02  # the tool keeps pointing down in both
        assert robot.task.progress.parts_sorted >= 1
        if bound is not None:
            assert worst < bound


def test_without_a_daemon_the_client_reports_link_lost_and_exits_3(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main(["robot", str(CONFIGS / "cell.yaml"), "--host", "127.0.0.1", "--port", "9"]) == 3
    assert "link lost: cannot set up RTDE with 127.0.0.1:9" in capsys.readouterr().out


def test_a_stop_commanded_while_the_arm_stands_at_a_dwell_never_starts_the_next_motion() -> None:
    """Whatever moment of a dwell the stop comes in (and the dwell's end with it), the arm stays put."""
    import copy

    from plc_runtime.rtde import registers as reg

    cfg = load_cell(CONFIGS / "cell.yaml")
    robot = RobotStep(cfg)
    t = 42.0
    moved = False
    for _ in range(2000):  # run to the first standstill after a motion: a grasp dwell
        t += robot.period_s
        robot.step(clear_cell_package(t))
        moved |= robot.tcp_speed_mps > 0.2
        if moved and robot.report is not None and robot.report.standstill and robot.tcp_speed_mps < 1e-4:
            break
    assert moved
    for steps_into_dwell in range(0, 60, 3):
        at_dwell = copy.deepcopy(robot)
        t0 = t
        for _ in range(steps_into_dwell):
            t0 += robot.period_s
            at_dwell.step(clear_cell_package(t0))
        if at_dwell.tcp_speed_mps > 1e-3:
            continue  # the dwell is over and the arm moves: not this test's case
        for category, mode in ((1, 3), (2, 5)):
            stopped = copy.deepcopy(at_dwell)
            z0 = float(stopped.tcp_cell_m[2])
            t1 = t0
            for _ in range(100):
                t1 += robot.period_s
                package = clear_cell_package(t1)
                package.update(
                    {
                        "speed_scaling": 0.0,
                        "safety_mode": mode,
                        reg.OUT_STOP: True,
                        reg.OUT_STOP_CATEGORY: category,
                    }
                )
                stopped.step(package)
                assert stopped.tcp_speed_mps < 1e-3, (steps_into_dwell, category)
            assert abs(float(stopped.tcp_cell_m[2]) - z0) < 1e-4


@pytest.mark.parametrize("fraction", [0.03, 0.3, 1.0])
def test_in_a_stop_the_standstill_bit_once_set_stays_set(fraction: float) -> None:
    """The scan's SF_SafetyRequest takes the bit as the stop's acknowledgement: a bit that comes
    while the reference still creeps to rest and then drops again is a stop_monitoring fault."""
    import copy

    robot = RobotStep(CELL)
    t = 0.0
    slow = {"safety_mode": 2, "speed_scaling": fraction}
    for _ in range(300):
        t += robot.period_s
        robot.step(package(t, **slow))
    stop = {"safety_mode": 5, reg.OUT_STOP: True, reg.OUT_STOP_CATEGORY: 2, "speed_scaling": 0.0}
    for _ in range(60):  # a stop at many moments of the motion
        for _ in range(7):
            t += robot.period_s
            robot.step(package(t, **slow))
        stopped, t1, seen = copy.deepcopy(robot), t, False
        for _ in range(120):
            t1 += robot.period_s
            values = stopped.step(package(t1, **stop))
            standstill = bool(values[-1] & reg.ROBOT_STATUS_STANDSTILL)
            assert standstill or not seen, f"standstill dropped at {t1:.3f} s, stop from fraction {fraction}"
            seen |= standstill
        assert seen
