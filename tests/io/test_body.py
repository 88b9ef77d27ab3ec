"""The 32-joint skeleton: Azure Kinect order, anthropometric proportions, postures, plane cuts."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from plc_runtime.io.body import (
    FOREARM,
    JOINTS,
    SHANK,
    THIGH,
    UPPER_ARM,
    BodyPose,
    J,
    Posture,
    plane_cuts,
    skeleton,
)

KINECT_ORDER = [
    "PELVIS", "SPINE_NAVEL", "SPINE_CHEST", "NECK",
    "CLAVICLE_LEFT", "SHOULDER_LEFT", "ELBOW_LEFT", "WRIST_LEFT", "HAND_LEFT", "HANDTIP_LEFT",
    "THUMB_LEFT", "CLAVICLE_RIGHT", "SHOULDER_RIGHT", "ELBOW_RIGHT", "WRIST_RIGHT", "HAND_RIGHT",
    "HANDTIP_RIGHT", "THUMB_RIGHT",
    "HIP_LEFT", "KNEE_LEFT", "ANKLE_LEFT", "FOOT_LEFT",
    "HIP_RIGHT", "KNEE_RIGHT", "ANKLE_RIGHT", "FOOT_RIGHT",
    "HEAD", "NOSE", "EYE_LEFT", "EAR_LEFT", "EYE_RIGHT", "EAR_RIGHT",
]  # fmt: skip


def length(joints: np.ndarray, a: str, b: str) -> float:
    return float(np.linalg.norm(joints[J[a]] - joints[J[b]]))


def test_joint_order_is_the_azure_kinect_body_tracking_order() -> None:
    assert list(JOINTS) == KINECT_ORDER
    assert len(JOINTS) == 32


def test_standing_person_has_drillis_contini_heights_scaled_by_height() -> None:
    h = 1.80
    joints = skeleton(BodyPose(0.0, 0.0, 0.0, h, Posture.STANDING))
    assert joints.shape == (32, 3)
    assert joints[J["SHOULDER_LEFT"], 2] == pytest.approx(0.818 * h)
    assert joints[J["ELBOW_LEFT"], 2] == pytest.approx(0.632 * h, abs=0.005)
    assert joints[J["WRIST_RIGHT"], 2] == pytest.approx(0.486 * h, abs=0.005)
    assert joints[J["KNEE_RIGHT"], 2] == pytest.approx(0.285 * h)
    assert joints[J["HEAD"], 2] < h
    assert length(joints, "SHOULDER_LEFT", "SHOULDER_RIGHT") == pytest.approx(0.259 * h)


@settings(deadline=None)  # a shared machine may stall one example; the property has no timing in it
@given(
    heading=st.floats(-math.pi, math.pi),
    phase=st.floats(0, 20),
    height=st.floats(1.4, 2.1),
    speed_step=st.floats(0.1, 0.8),
)
def test_limb_lengths_are_the_same_in_every_posture(
    heading: float, phase: float, height: float, speed_step: float
) -> None:
    walking = skeleton(BodyPose(1.0, -0.5, heading, height, Posture.WALKING, phase, speed_step))
    reaching = skeleton(
        BodyPose(
            1.0,
            -0.5,
            heading,
            height,
            Posture.REACHING,
            reach_to_m=(0.4, 0.1, 0.9),
            extension=1.0,
            arm="left",
        )
    )
    for joints in (walking, reaching):
        for side in ("LEFT", "RIGHT"):
            assert length(joints, f"SHOULDER_{side}", f"ELBOW_{side}") == pytest.approx(
                UPPER_ARM * height, rel=1e-6
            )
            assert length(joints, f"ELBOW_{side}", f"WRIST_{side}") == pytest.approx(
                FOREARM * height, rel=1e-6
            )
            assert length(joints, f"HIP_{side}", f"KNEE_{side}") == pytest.approx(THIGH * height, rel=1e-6)
            assert length(joints, f"KNEE_{side}", f"ANKLE_{side}") == pytest.approx(SHANK * height, rel=1e-6)


def test_heading_turns_the_body_about_its_floor_position() -> None:
    joints = skeleton(BodyPose(2.0, 1.0, math.pi / 2, 1.75, Posture.STANDING))  # facing +y
    assert joints[J["NOSE"], 1] > 1.0  # the face looks along +y
    assert joints[J["SHOULDER_LEFT"], 0] < 2.0 < joints[J["SHOULDER_RIGHT"], 0]  # left is -x when facing +y
    assert joints[J["PELVIS"], :2] == pytest.approx([2.0, 1.0])


def test_a_reachable_point_gets_the_hand_and_a_far_one_makes_the_trunk_lean() -> None:
    near = (0.9, -0.3, 1.0)
    joints = skeleton(BodyPose(1.25, -0.22, math.pi, 1.75, Posture.REACHING, reach_to_m=near, extension=1.0))
    assert joints[J["HAND_RIGHT"]] == pytest.approx(
        near, abs=1e-9
    )  # "nearest" arm: right, the point is on its side
    far = (0.6, -0.15, 0.95)
    leaning = skeleton(BodyPose(1.25, -0.22, math.pi, 1.75, Posture.REACHING, reach_to_m=far, extension=1.0))
    upright = skeleton(BodyPose(1.25, -0.22, math.pi, 1.75, Posture.STANDING))
    assert leaning[J["HAND_RIGHT"]] == pytest.approx(far, abs=1e-6)
    assert leaning[J["NECK"], 0] < upright[J["NECK"], 0] - 0.05  # bent towards the table (-x)
    assert leaning[J["KNEE_LEFT"]] == pytest.approx(upright[J["KNEE_LEFT"]])  # legs stay


def test_half_extended_reach_is_between_hanging_and_reaching() -> None:
    target = (0.9, -0.3, 1.0)
    hanging = skeleton(BodyPose(1.25, -0.22, math.pi, 1.75, Posture.STANDING))[J["HAND_RIGHT"]]
    half = skeleton(BodyPose(1.25, -0.22, math.pi, 1.75, Posture.REACHING, reach_to_m=target, extension=0.5))
    assert np.linalg.norm(half[J["HAND_RIGHT"]] - (hanging + np.array(target)) / 2) < 1e-6


def test_standing_legs_cut_the_scan_plane_as_two_calf_circles() -> None:
    h = 1.75
    joints = skeleton(BodyPose(2.0, 0.2, 0.0, h, Posture.STANDING))
    cuts = plane_cuts(joints, h, 0.4)
    assert len(cuts) == 2
    ys = sorted(round(c[1], 4) for c in cuts)
    assert ys == pytest.approx([0.2 - 0.191 / 4 * h, 0.2 + 0.191 / 4 * h], abs=1e-4)
    for x, _, radius in cuts:
        assert x == pytest.approx(2.0)
        assert 0.045 < radius < 0.055  # a calf about 10 cm across


def test_a_higher_scan_plane_cuts_thighs_and_hanging_forearms_and_higher_still_the_trunk() -> None:
    h = 1.75
    joints = skeleton(BodyPose(0.0, 0.0, 0.0, h, Posture.STANDING))
    at_hands = plane_cuts(joints, h, 0.9)  # below the hips (0.93 m), above the wrists (0.85 m)
    assert len(at_hands) == 4
    assert sorted(round(abs(c[1]), 3) for c in at_hands) == pytest.approx(
        [0.191 / 4 * h] * 2 + [0.259 / 2 * h] * 2, abs=1e-3
    )
    at_chest = plane_cuts(joints, h, 1.2)  # trunk and upper arms... the elbows are at 1.1 m
    assert len(at_chest) == 3
