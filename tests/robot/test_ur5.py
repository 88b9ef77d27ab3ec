"""The pin model against an independent numpy DH implementation, finite differences and known poses."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from plc_runtime.robot.ur5 import ARMS, UR5, ArmModel, build_from_urdf, tcp_offset, ur_pose, urdf_text
from tests.robot import dh_reference

TOOL_M = (0.01, -0.02, 0.15)
RNG = np.random.default_rng(6)
CONFIGS = RNG.uniform(-np.pi, np.pi, size=(100, 6))


@pytest.mark.parametrize("name", sorted(ARMS))
def test_pin_forward_kinematics_matches_numpy_dh_over_random_configurations(name: str) -> None:
    arm = ARMS[name]
    model = ArmModel(arm, TOOL_M)
    tool = dh_reference.translation(*TOOL_M)
    for q in CONFIGS:
        expected = dh_reference.tcp(arm, q, tool)
        placement = model.tcp(q)
        assert np.allclose(placement.translation, expected[:3, 3], atol=1e-12)
        assert np.allclose(placement.rotation, expected[:3, :3], atol=1e-12)


@pytest.mark.parametrize("name", sorted(ARMS))
def test_model_from_the_urdf_string_equals_the_model_from_dh(name: str) -> None:
    arm = ARMS[name]
    from_dh = ArmModel(arm, TOOL_M, (0.1, -0.2, 0.3), payload_kg=2.0)
    from_urdf = ArmModel(arm, TOOL_M, (0.1, -0.2, 0.3), payload_kg=2.0, source="urdf")
    assert from_urdf.model.nq == 6
    assert np.allclose(from_urdf.upper_rad, from_dh.upper_rad) and np.allclose(
        from_urdf.speed_limits_rad_s, np.pi
    )
    for q in CONFIGS[:40]:
        a, b = from_dh.tcp(q), from_urdf.tcp(q)
        assert np.allclose(a.translation, b.translation, atol=1e-10)
        assert np.allclose(a.rotation, b.rotation, atol=1e-10)
        assert np.allclose(from_dh.gravity_nm(q), from_urdf.gravity_nm(q), atol=1e-9)


@pytest.mark.parametrize("name", sorted(ARMS))
def test_tcp_jacobian_matches_the_geometric_jacobian_and_finite_differences(name: str) -> None:
    arm = ARMS[name]
    model = ArmModel(arm, TOOL_M)
    tool = dh_reference.translation(*TOOL_M)
    step = 1e-6
    for q in CONFIGS[:40]:
        _, jacobian = model.tcp_jacobian(q)
        assert np.allclose(jacobian, dh_reference.geometric_jacobian(arm, q, tool), atol=1e-10)
        numeric = np.zeros((6, 6))
        for j in range(6):
            dq = np.zeros(6)
            dq[j] = step
            plus, minus = model.tcp(q + dq), model.tcp(q - dq)
            numeric[:3, j] = (plus.translation - minus.translation) / (2 * step)
            numeric[3:, j] = pin.log3(plus.rotation @ minus.rotation.T) / (2 * step)
        assert np.allclose(jacobian, numeric, atol=1e-6)


def test_known_poses_of_the_ur5() -> None:
    model = ArmModel(UR5)
    # q = 0: the arm stretched along -x of the UR base frame, the shoulder offset along -y.
    assert np.allclose(model.tcp(np.zeros(6)).translation, (-0.81725, -0.19145, -0.005491), atol=1e-6)
    # the usual "tool down" pose, base turned half a turn: TCP over +x, tool z pointing down
    home = np.array([np.pi, -np.pi / 2, np.pi / 2, -np.pi / 2, -np.pi / 2, 0.0])
    x, y, z, rx, ry, rz = ur_pose(model.tcp(home))
    assert np.allclose((x, y, z), (0.48690, 0.10915, 0.43186), atol=1e-5)
    assert np.allclose(pin.exp3(np.array([rx, ry, rz]))[:, 2], (0.0, 0.0, -1.0), atol=1e-9)


def test_ur_pose_is_position_and_a_rotation_vector_of_at_most_pi() -> None:
    model = ArmModel(UR5, (0.0, 0.0, 0.1))
    for q in CONFIGS[:50]:
        placement = model.tcp(q)
        pose = ur_pose(placement)
        vector = np.array(pose[3:])
        assert np.linalg.norm(vector) <= np.pi + 1e-12
        assert np.allclose(pin.exp3(vector), placement.rotation, atol=1e-9)
        assert np.allclose(pose[:3], placement.translation)


def test_joint_limits_and_speed_limits_are_the_arms_own() -> None:
    model = ArmModel(UR5)
    assert np.allclose(model.speed_limits_rad_s, np.deg2rad(180.0))
    assert np.allclose(model.upper_rad, [2 * np.pi, 2 * np.pi, np.pi, 2 * np.pi, 2 * np.pi, 2 * np.pi])
    assert np.allclose(model.lower_rad, -model.upper_rad)


def test_tcp_offset_and_rotation_follow_set_tcp() -> None:
    q = CONFIGS[0]
    flange = ArmModel(UR5).tcp(q)
    offset = tcp_offset((0.0, 0.05, 0.2), (0.0, 0.0, np.pi / 2))
    tcp = ArmModel(UR5, (0.0, 0.05, 0.2), (0.0, 0.0, np.pi / 2)).tcp(q)
    expected = flange * offset
    assert np.allclose(tcp.translation, expected.translation) and np.allclose(tcp.rotation, expected.rotation)


def test_the_urdf_string_is_self_contained_and_parses_without_files() -> None:
    text = urdf_text(UR5, payload_kg=1.0)
    assert "mesh" not in text and "package://" not in text
    model = build_from_urdf(text, tcp_offset((0, 0, 0), (0, 0, 0)))
    assert [model.names[i] for i in range(1, 7)] == [
        "shoulder_pan",
        "shoulder_lift",
        "elbow",
        "wrist_1",
        "wrist_2",
        "wrist_3",
    ]
