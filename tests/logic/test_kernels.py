"""The compiled kernels (logic/kernels.py) give the numpy path's bits: the closest pair, each joint's
distance, a body's check and the measured approach speed, over random scenes and a camera stage run
frame by frame both ways."""

from __future__ import annotations

import math

import numpy as np
import pytest

from plc_runtime.image import RobotGeometry, SkeletonFrame
from plc_runtime.logic import kernels
from plc_runtime.logic.camera import JOINTS, CameraStage
from plc_runtime.logic.capsules import Capsules, ClosestPair, capsules_of, columns_of, pair_distances_m
from plc_runtime.logic.distances import SeparationModel
from tests.logic.bench import cell

pytest.importorskip("numba")
COMPILED = kernels.load()


def scene(rng: np.random.Generator, joints: int, capsules: int) -> tuple[np.ndarray, Capsules]:
    scale = float(rng.choice([0.01, 1.0, 3.0]))
    points = rng.normal(0.0, 1.0, (joints, 3)) * scale
    segments = rng.normal(0.0, 1.0, (capsules, 2, 3))
    if rng.random() < 0.3:
        segments[:, 1] = segments[:, 0]  # spheres: an axis of length 0
    return points, Capsules.of(segments, rng.uniform(0.0, 0.1, capsules))


def test_the_kernels_load_with_numba_installed() -> None:
    assert COMPILED is not None and COMPILED.version.startswith("numba ")


@pytest.mark.parametrize("seed", range(4))
def test_closest_and_joint_distances_are_the_numpy_bits(seed: int) -> None:
    assert COMPILED is not None
    rng = np.random.default_rng(seed)
    numpy_pairs, compiled_pairs = ClosestPair(compiled=False), ClosestPair(compiled=True)
    for _ in range(500):
        points, capsules = scene(rng, int(rng.integers(1, 40)), int(rng.integers(1, 12)))
        columns = columns_of(points)
        expected = pair_distances_m(points, capsules, 0.0)
        got = compiled_pairs.closest_m(columns, capsules, 0.05)
        assert got == numpy_pairs.closest_m(columns, capsules, 0.05) == float(expected.min()) - 0.05
        each = np.empty(len(points))
        COMPILED.joint_closest(columns[:, :, 0], capsules.segments_m, capsules.radius_m, each)
        assert np.array_equal(each, expected.min(axis=1))


def test_extent_is_min_and_max_and_nan_for_a_nan() -> None:
    assert COMPILED is not None
    values = np.array([[0.5, -2.0, 3.0], [1.0, 7.5, -0.25]])
    assert COMPILED.extent(values) == (-2.0, 7.5)
    values[1, 1] = math.nan
    low, high = COMPILED.extent(values)
    assert math.isnan(low) and math.isnan(high)


def test_a_body_is_checked_and_copied_as_numpy_does() -> None:
    assert COMPILED is not None
    rng = np.random.default_rng(5)
    joints = rng.normal(0.0, 1.0, (JOINTS, 3))
    valid = rng.random(JOINTS) < 0.7
    used, clean = np.empty((JOINTS, 3)), np.empty((JOINTS, 3))
    count = COMPILED.body(joints, valid, 1000.0, used, clean)
    assert count == int(valid.sum())
    assert np.array_equal(used[:count], joints[valid])
    assert np.array_equal(clean, np.where(valid[:, None], joints, 0.0))
    joints[np.flatnonzero(valid)[0], 2] = math.nan
    assert COMPILED.body(joints, valid, 1000.0, used, clean) == -1
    joints[np.flatnonzero(valid)[0], 2] = 1500.0
    assert COMPILED.body(joints, valid, 1000.0, used, clean) == -1
    joints[np.flatnonzero(~valid)[0]] = math.nan  # an invalid joint may hold anything
    joints[np.flatnonzero(valid)[0], 2] = 0.0
    assert COMPILED.body(joints, valid, 1000.0, used, clean) == count


def frames(rng: np.random.Generator, count: int) -> list[SkeletonFrame]:
    """A person walking towards the robot and back, with some joints invalid and now and then a
    frame with a NaN joint or too few joints."""
    result = []
    for k in range(count):
        x = 1.2 + 0.8 * math.cos(0.15 * k)
        joints = np.array([[x, 0.1, 0.1 + 1.7 * j / 31] for j in range(JOINTS)])
        joints += rng.normal(0.0, 0.02, (JOINTS, 3))
        valid = rng.random(JOINTS) < 0.9
        if k % 17 == 5:
            joints[np.flatnonzero(valid)[0], 0] = math.nan
        if k % 23 == 7:
            valid[:] = False
            valid[:3] = True
        result.append(SkeletonFrame(frame=k, capture_t_s=k / 30.0, joints_m=joints, valid=valid))
    return result


def test_a_camera_stage_gives_the_same_results_compiled_and_with_numpy(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Frame by frame and scan by scan, with the robot moving, the measured approach speed on."""
    cfg = cell("camera.enabled=true", "camera.measured_human_speed=true")
    rng = np.random.default_rng(11)
    scenes = frames(rng, 120)
    robots = []
    for k in range(120 * 4):
        y = 0.3 * math.sin(0.05 * k)
        segments = np.array([[[0.0, 0.0, 0.1], [0.0, y, 0.5]], [[0.0, y, 0.5], [0.4, y, 0.9]]])
        geometry = RobotGeometry(
            points_m=np.array([[0.4, y, 0.9], [0.3, y, 0.8], [0.0, y, 0.5]]),
            tcp_speed_mps=0.2,
            segments_m=segments,
            radii_m=np.array([0.06, 0.05]),
        )
        robots.append(capsules_of(geometry))
    compiled = CameraStage(cfg)
    results_compiled = [compiled(k / 120.0, scenes[k // 4], robots[k]) for k in range(len(robots))]
    monkeypatch.setattr(kernels, "loaded", lambda: None)
    plain = CameraStage(cfg)
    plain._pairs = ClosestPair(compiled=False)
    results_plain = [plain(k / 120.0, scenes[k // 4], robots[k]) for k in range(len(robots))]
    assert results_compiled == results_plain
    assert {r.view.value for r in results_plain} >= {"person", "invalid"}
    assert len({r.human_speed_mps for r in results_plain}) > 5  # the measured speed took part


def test_read_only_and_odd_arrays_never_compile_a_new_kernel_version() -> None:
    """A read-only, float32 or strided array (a frozen frame, a shared-memory buffer) would make numba
    compile inside a scan: such arrays take the numpy path, with the same result."""
    assert COMPILED is not None
    cfg = cell("camera.enabled=true", "camera.measured_human_speed=true")
    camera = CameraStage(cfg)
    before = {
        name: len(getattr(COMPILED, name).signatures) for name in ("closest", "extent", "body", "approach")
    }
    segments = np.array([[[0.0, 0.0, 0.1], [0.0, 0.2, 0.5]], [[0.0, 0.2, 0.5], [0.4, 0.2, 0.9]]])
    segments.flags.writeable = False
    radii = np.array([0.06, 0.05])
    radii.flags.writeable = False
    points = np.array([[0.4, 0.2, 0.9], [0.3, 0.2, 0.8], [0.0, 0.2, 0.5]])
    points.flags.writeable = False
    geometry = RobotGeometry(points_m=points, tcp_speed_mps=0.2, segments_m=segments, radii_m=radii)
    capsules = capsules_of(geometry)
    assert capsules is not None
    for k, dtype in enumerate((np.float64, np.float32, np.float64)):
        joints = np.array([[1.0 + 0.01 * k, 0.1, 0.1 + 1.7 * j / 31] for j in range(JOINTS)], dtype=dtype)
        if k == 2:
            joints = np.asfortranarray(joints)
        joints.flags.writeable = False
        valid = np.ones(JOINTS, dtype=bool)
        valid.flags.writeable = False
        frame = SkeletonFrame(frame=k, capture_t_s=k / 30.0, joints_m=joints, valid=valid)
        result = camera(k / 30.0, frame, capsules)
        assert result.view.value == "person" and math.isfinite(result.closest_m)
    after = {name: len(getattr(COMPILED, name).signatures) for name in before}
    assert after == before


@pytest.mark.parametrize("model", ["braking", "constant_speed"])
def test_the_largest_safe_speed_is_the_python_bisection_to_the_bit(model: str) -> None:
    assert COMPILED is not None
    rng = np.random.default_rng(11)
    tables = [(), ((0.25, 0.12, 0.02),), ((0.25, 0.12, 0.02), (0.5, 0.2, 0.06), (1.0, 0.35, 0.2))]
    for _ in range(3000):
        rows = tables[int(rng.integers(len(tables)))]
        separation = SeparationModel(
            float(rng.uniform(0.0, 0.3)), float(rng.uniform(0.2, 2.0)), float(rng.choice([0.0, 0.3, 0.6])),
            float(rng.uniform(0.0, 1.2)), float(rng.uniform(0.0, 0.2)), model, rows,  # type: ignore[arg-type]
        )  # fmt: skip
        distance = float(rng.choice([rng.uniform(-0.5, 5.0), math.inf, -math.inf, math.nan, 0.0]))
        human = float(rng.choice([1.6, 2.0, rng.uniform(0.0, 3.0)]))
        expected = separation.largest_safe_speed_mps(distance, human)
        got = COMPILED.largest_safe(
            distance, human, separation.numbers, np.array(rows, dtype=float).reshape(-1, 3)
        )
        assert got == expected or (math.isnan(got) and math.isnan(expected))
