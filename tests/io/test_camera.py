"""The depth camera: what it sees of a reach over the table, view limits, latency, noise, lost
frames, several bodies, its faults; and the e-stop and Reset buttons."""

from __future__ import annotations

import numpy as np
import pytest

from plc_runtime.config.faults import FaultConfig
from plc_runtime.config.scenario import load_scenario
from plc_runtime.io.body import J
from tests.conftest import CONFIGS
from tests.io.helpers import cell, devices, standing

EXACT = cell("camera.noise_m=0")
ROBOT_POINT = np.array([0.45, 0.30, 0.90])  # the robot's pick point in the left quadrant


def test_a_hand_reaching_over_the_table_is_in_no_scanner_field_and_near_the_robot_for_the_camera() -> None:
    scenario = load_scenario(CONFIGS / "scenarios" / "intrusion_reach.yaml")
    device_set = devices(EXACT, scenario.persons)
    target = np.array([0.5, 0.5, 0.95])
    t = 5.5  # the middle of the reach: arm fully out
    frames = device_set.sample(t)
    for scanner in frames.scanners:
        assert all(p.level_a and p.level_b for p in scanner.ossd) and all(scanner.warning_free)
    skeleton = frames.skeleton
    assert skeleton is not None and t - 0.05 - 1 / 30 <= skeleton.capture_t_s <= t - 0.05
    hand = J["HAND_LEFT"]  # facing -x from beside the corridor, the target (lower y) is on the left
    assert skeleton.valid[hand] and skeleton.joints_m[hand] == pytest.approx(target, abs=1e-9)
    true_joints = device_set.world.bodies(skeleton.capture_t_s)[0][2]
    distances = np.linalg.norm(skeleton.joints_m[skeleton.valid] - ROBOT_POINT, axis=1)
    expected = np.linalg.norm(true_joints - ROBOT_POINT, axis=1).min()
    assert distances.min() == pytest.approx(expected, abs=1e-9)
    assert distances.min() <= np.linalg.norm(target - ROBOT_POINT) + 1e-9 < EXACT.camera.warning_distance_m


def test_frames_arrive_latency_after_capture_and_none_before_the_first() -> None:
    device_set = devices(EXACT, [standing(2.0, 0.2)])
    camera = device_set.camera
    assert device_set.sample(0.0).skeleton is None
    first = camera.capture_s(0) + EXACT.camera.latency_s
    assert device_set.sample(first - 1e-4).skeleton is None
    seen = set()
    for k in range(1, 500):
        t = k * 0.002
        frame = device_set.sample(t).skeleton
        if frame is None:
            assert t < first
            continue
        seen.add(frame.frame)
        assert (
            frame.capture_t_s + EXACT.camera.latency_s
            <= t + 1e-9
            < frame.capture_t_s + EXACT.camera.latency_s + 1 / 30
        )
    assert len(seen) == pytest.approx((1.0 - first) * 30, abs=1.5)


def test_joints_out_of_view_are_invalid_and_nan() -> None:
    behind = devices(EXACT, [standing(-1.5, 0.0)]).sample(1.0).skeleton
    assert behind is not None and not behind.valid.any() and np.isnan(behind.joints_m).all()  # nobody in view
    far = devices(EXACT, [standing(6.2, 0.0)]).sample(1.0).skeleton
    assert far is not None and not far.valid.any()  # beyond max_range_m
    below = devices(EXACT, [standing(0.2, 0.0)]).sample(1.0).skeleton  # almost under the camera
    assert below is not None
    assert not below.valid[J["FOOT_LEFT"]] and np.isnan(below.joints_m[J["FOOT_LEFT"]]).all()
    assert below.valid[J["HEAD"]]
    aside = (
        devices(cell("camera.horizontal_fov_deg=40", "camera.noise_m=0"), [standing(1.5, 1.5)])
        .sample(1.0)
        .skeleton
    )
    assert aside is not None and not aside.valid.any()


def test_joint_noise_is_seeded_and_grows_with_distance_squared() -> None:
    cfg = cell("camera.noise_m=0.02")
    person = standing(1.2, 0.0)  # the head is about 2 m from the camera
    device_set = devices(cfg, [person], seed=5)
    heads = []
    for k in range(300):
        frame = device_set.camera.build(k)
        heads.append(frame.joints_m[J["HEAD"]])
    spread = np.std(np.array(heads), axis=0)
    distance = np.linalg.norm(device_set.world.bodies(1.0)[0][2][J["HEAD"]] - device_set.camera.position)
    assert spread == pytest.approx([0.02 * (distance / 2.0) ** 2] * 3, rel=0.2)
    again = devices(cfg, [person], seed=5).camera.build(17)
    assert np.array_equal(again.joints_m, device_set.camera.build(17).joints_m)
    other = devices(cfg, [person], seed=6).camera.build(17)
    assert not np.array_equal(other.joints_m, again.joints_m)


def test_lost_frames_are_seeded_and_about_the_configured_share() -> None:
    cfg = cell("camera.dropout_probability=0.25")

    def delivered(seed: int) -> set[int]:
        camera = devices(cfg, [standing(2.0, 0.2)], seed=seed).camera
        return {f.frame for k in range(12_000) if (f := camera.frame(k * 0.005)) is not None}

    numbers = delivered(2)
    share = 1 - len(numbers) / (max(numbers) + 1)
    assert share == pytest.approx(0.25, abs=0.04)
    assert delivered(2) == numbers
    assert delivered(3) != numbers


def test_the_body_nearest_the_robot_is_the_primary_one() -> None:
    far, near = standing(2.5, -0.2, name="far"), standing(1.3, 0.2, name="near")
    frame = devices(EXACT, [far, near]).sample(1.0).skeleton
    assert frame is not None and len(frame.other_bodies) == 1
    assert frame.joints_m[J["PELVIS"], 0] == pytest.approx(1.3)
    assert frame.other_bodies[0][0][J["PELVIS"], 0] == pytest.approx(2.5)


def test_a_disabled_camera_delivers_nothing() -> None:
    assert devices(cell("camera.enabled=false"), [standing(2.0, 0.2)]).sample(1.0).skeleton is None


def camera_fault(kind: str, **extra: object) -> FaultConfig:
    return FaultConfig(kind=kind, start_s=1.0, duration_s=1.0, **extra)  # type: ignore[arg-type]


@pytest.mark.parametrize("kind", ["camera_dropout", "camera_frozen"])
def test_dropout_and_frozen_keep_the_last_frame(kind: str) -> None:
    device_set = devices(EXACT, [standing(2.0, 0.2)], [camera_fault(kind)])
    last = device_set.sample(1.0 - 1e-6).skeleton
    assert all(device_set.sample(1.0 + k * 0.01).skeleton is last for k in range(100))
    after = device_set.sample(2.1).skeleton
    assert after is not None and last is not None and after.frame > last.frame


def test_camera_nan_delivers_frames_of_nan_joints_flagged_valid() -> None:
    device_set = devices(EXACT, [standing(2.0, 0.2)], [camera_fault("camera_nan")])
    frame = device_set.sample(1.5).skeleton
    assert frame is not None and frame.valid.all() and np.isnan(frame.joints_m).all()
    healthy = device_set.sample(2.5).skeleton
    assert healthy is not None and np.isfinite(healthy.joints_m[healthy.valid]).all() and healthy.valid.any()


def test_camera_latency_makes_frames_arrive_late() -> None:
    device_set = devices(EXACT, [standing(2.0, 0.2)], [camera_fault("camera_latency", latency_s=0.4)])
    ages = [k * 0.002 - device_set.sample(k * 0.002).skeleton.capture_t_s for k in range(400, 1200)]  # type: ignore[union-attr]
    # the last frame before the fault is still the newest when the first late one arrives
    assert max(ages) == pytest.approx(0.4 + 1 / 30, abs=0.003)
    settled = [k * 0.002 - device_set.sample(k * 0.002).skeleton.capture_t_s for k in range(700, 1000)]  # type: ignore[union-attr]
    assert min(settled) >= 0.4 - 1e-9
    assert (
        max(
            k * 0.002 - device_set.sample(k * 0.002).skeleton.capture_t_s  # type: ignore[union-attr]
            for k in range(1300, 1400)
        )
        <= 0.05 + 1 / 30 + 1e-9
    )


def test_estop_opens_both_channels_the_second_a_little_later_and_reset_presses() -> None:
    faults = [
        FaultConfig(kind="estop", start_s=1.0, duration_s=1.0, skew_s=0.004),
        FaultConfig(kind="reset_edge", start_s=3.0),
        FaultConfig(kind="reset_static", start_s=4.0, duration_s=2.0),
    ]
    device_set = devices(EXACT, faults=faults)
    at = {t: device_set.sample(t).estop for t in (0.9, 1.001, 1.005, 2.001, 2.005, 3.1, 3.4, 5.9, 6.1)}
    assert (at[0.9].channel_a, at[0.9].channel_b) == (True, True)
    assert (at[1.001].channel_a, at[1.001].channel_b) == (False, True)
    assert (at[1.005].channel_a, at[1.005].channel_b) == (False, False)
    assert (at[2.001].channel_a, at[2.001].channel_b) == (True, False)
    assert (at[2.005].channel_a, at[2.005].channel_b) == (True, True)
    assert at[3.1].reset_button and not at[3.4].reset_button  # a 0.3 s press
    assert at[5.9].reset_button and not at[6.1].reset_button
