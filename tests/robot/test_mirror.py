"""The daemon's forward-kinematics mirror: one consistent sample per package, geometry in the cell frame."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from plc_runtime.config.load import load_cell
from plc_runtime.robot.mirror import RobotMirror, controller_constants
from plc_runtime.robot.step import arm_model
from plc_runtime.robot.ur5 import ur_pose
from plc_runtime.rtde.controller import HOME_Q, HOME_TCP_POSE, ControllerState, CycleView, RtdeInputs
from tests.conftest import CONFIGS
from tests.rtde.support import image

CELL = load_cell(CONFIGS / "cell.yaml")
Q = (3.0, -1.2, 1.4, -1.7, -1.5, 0.4)
QD = (0.1, -0.2, 0.3, 0.0, 0.1, -0.4)


def written(q: tuple[float, ...] = Q, qd: tuple[float, ...] = QD, changes: int = 1) -> RtdeInputs:
    return RtdeInputs(heartbeat=changes, heartbeat_changes=changes, q_rad=q, qd_rad_s=qd)


def test_before_a_client_writes_the_arm_stands_at_home() -> None:
    sample = RobotMirror(CELL).sample(RtdeInputs())
    assert sample.q == CELL.robot.home_q_rad and sample.qd == (0.0,) * 6 and not sample.running
    expected = ur_pose(arm_model(CELL).tcp(np.array(CELL.robot.home_q_rad)))
    assert np.allclose(sample.tcp_pose, expected)


def test_sample_reports_joints_pose_and_speed_from_the_same_inputs() -> None:
    mirror = RobotMirror(CELL)
    sample = mirror.sample(written())
    model = arm_model(CELL)
    assert sample.q == Q and sample.qd == QD and sample.running
    assert np.allclose(sample.tcp_pose, ur_pose(model.tcp(np.array(Q))))
    assert np.allclose(sample.tcp_speed, model.tcp_jacobian(np.array(Q))[1] @ np.array(QD))


def test_geometry_is_tcp_wrist_elbow_in_the_cell_frame() -> None:
    base = dataclasses.replace(CELL.robot.base, x_m=0.2, y_m=0.1, z_m=0.8, yaw_rad=np.pi / 2)
    cfg = dataclasses.replace(CELL, robot=dataclasses.replace(CELL.robot, base=base))
    geometry = RobotMirror(cfg).geometry(written(), 1.0)
    points_base = arm_model(cfg).points_m(np.array(Q))
    rotation = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    assert geometry.points_m.shape == (3, 3)
    assert np.allclose(geometry.points_m, points_base @ rotation.T + (0.2, 0.1, 0.8))
    speed = np.linalg.norm((arm_model(cfg).tcp_jacobian(np.array(Q))[1] @ np.array(QD))[:3])
    assert np.isclose(geometry.tcp_speed_mps, speed)


def test_non_finite_joints_keep_the_last_good_pose_at_rest() -> None:
    mirror = RobotMirror(CELL)
    good = mirror.sample(written())
    geometry = mirror.geometry(written(), 0.0)
    bad = mirror.sample(written(q=(float("nan"),) * 6, changes=2))
    assert bad.q == good.q and bad.qd == (0.0,) * 6 and mirror.rejected == 1
    assert mirror.geometry(written(q=(float("inf"),) * 6, changes=3), 0.1) is geometry


def test_runtime_state_stops_playing_when_the_heartbeat_stops() -> None:
    mirror = RobotMirror(CELL)  # 125 Hz: 0.1 s = 13 cycles
    inputs = written()
    assert mirror.sample(inputs).running
    states = [mirror.sample(inputs).running for _ in range(20)]
    assert states[:10] == [True] * 10 and not states[-1]
    assert mirror.sample(written(changes=2)).running



def test_the_stand_alone_controller_home_pose_is_the_models_forward_kinematics() -> None:
    """An RtdeServer without a mirror reports HOME_Q / HOME_TCP_POSE: they must agree (tool0)."""
    model = arm_model(load_cell(CONFIGS / "cell.yaml", ["robot.tcp_offset_m=[0,0,0]"]))
    placement, _ = model.tcp_jacobian(np.array(HOME_Q))
    assert ur_pose(placement) == pytest.approx(HOME_TCP_POSE, abs=1e-4)


def test_the_controller_reports_the_cells_tcp_offset_and_payload() -> None:
    cfg = load_cell(CONFIGS / "cell.yaml", ["robot.tcp_offset_m=[0, 0.02, 0.12]", "robot.payload_kg=2.5"])
    controller = ControllerState(controller_constants(cfg))
    view = CycleView(image(), 42.0, RobotMirror(cfg).sample(RtdeInputs()))
    offset, payload = controller.values(controller.getters(["tcp_offset", "payload"]), view)
    assert offset == (0.0, 0.02, 0.12, 0.0, 0.0, 0.0) and payload == 2.5
