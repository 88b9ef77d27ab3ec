"""The control step's kernels (robot/kernels.py) give the same bits compiled and as Python: the
arm's update over random states (NaN, joints at their limits, ties, stops), the task's parts, and
a step whose arrays the kernels were not compiled for (it runs as Python, same result)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from plc_runtime.config.load import load_cell
from plc_runtime.robot import kernels
from plc_runtime.robot.step import RobotStep, clear_cell_package

pytest.importorskip("numba")
COMPILED = kernels.load()
ROOT = Path(__file__).resolve().parents[2]


def same(a: object, b: object) -> bool:
    """Equal to the bit, NaN included."""
    return (
        np.array_equal(np.asarray(a, dtype=float), np.asarray(b, dtype=float), equal_nan=True)
        and (np.signbit(np.asarray(a, dtype=float)) == np.signbit(np.asarray(b, dtype=float))).all()
    )


def random_update(rng: np.random.Generator) -> tuple[object, ...]:
    n = kernels.JOINTS
    vector = lambda scale: rng.normal(0.0, scale, n)  # noqa: E731
    velocity, q_ref, q, qd, rest = vector(3.0), vector(2.0), vector(2.0), vector(0.5), vector(2.0)
    limits = np.array([np.full(n, -2.5), np.full(n, 2.5)])
    for array in (velocity, q_ref, q, qd):
        if rng.random() < 0.1:
            array[rng.integers(n)] = math.nan
    if rng.random() < 0.2:
        q_ref[:] = limits[int(rng.integers(2))]  # at a limit: the clamp ties
    if rng.random() < 0.2:
        qd[:] = 0.0
        q[:] = q_ref
    speed = rng.uniform(0.5, 3.0, n)
    pd = np.array([rng.uniform(10, 900, n), rng.uniform(1, 60, n), rng.uniform(1, 20, n), speed, -speed])
    thresholds = np.array([rng.choice([1e-3, 10.0]), rng.choice([1e-6, 100.0]), rng.choice([1e-3, 10.0])])
    flags = [bool(b) for b in rng.integers(0, 2, 5)]
    move, braked, stopping, has_rest, brake_now = flags
    return (move, velocity, q_ref, q, qd, rest, limits, pd, float(rng.choice([0.002, 0.008])), braked,
            stopping, has_rest, brake_now, thresholds)  # fmt: skip


@pytest.mark.parametrize("seed", range(3))
def test_the_update_is_the_same_compiled_and_as_python(seed: int) -> None:
    assert COMPILED is not None
    rng = np.random.default_rng(seed)
    for _ in range(2000):
        args = random_update(rng)
        out_compiled, out_python = np.full((5, 6), 7.0), np.full((5, 6), 7.0)
        got = COMPILED.update(*args, out_compiled)
        expected = kernels.update(*args, out_python)
        assert len(got) == len(expected) and all(same(a, b) for a, b in zip(got, expected, strict=True))
        rows = slice(0, 5 if got[4] else 4)  # the rest row is written only when a rest is set
        assert same(out_compiled[rows], out_python[rows])


def test_the_task_parts_are_the_same_compiled_and_as_python() -> None:
    assert COMPILED is not None
    rng = np.random.default_rng(7)
    for _ in range(500):
        three = [rng.normal(0.0, 1.0, 3) for _ in range(3)]
        rotations = [np.asfortranarray(rng.normal(0.0, 1.0, (3, 3))) for _ in range(2)]
        jacobian = rng.normal(0.0, 1.0, (6, 6))
        outputs = [[np.zeros(5), np.zeros((5, 6)), np.zeros(3)] for _ in range(2)]
        fraction, gain = float(rng.uniform(0, 1)), float(rng.uniform(0, 5))
        COMPILED.task_parts(
            fraction, gain, *three[:2], rotations[0], three[2], rotations[1], jacobian, *outputs[0]
        )
        kernels.task_parts(
            fraction, gain, *three[:2], rotations[0], three[2], rotations[1], jacobian, *outputs[1]
        )
        assert all(same(a, b) for a, b in zip(*outputs, strict=True))


def test_a_step_with_arrays_the_kernels_were_not_compiled_for_runs_as_python_with_the_same_result() -> None:
    cfg = load_cell(ROOT / "configs" / "cell.yaml")
    usual, odd = RobotStep(cfg), RobotStep(cfg)
    for k in range(400):
        if k == 200:  # a read-only Fortran-order copy of the joints: numba would need a new version
            odd.arm.q = np.asfortranarray(odd.arm.q.copy())
            odd.arm.q.flags.writeable = False
        package = clear_cell_package(42.0 + k * 0.008)
        assert usual.step(package) == odd.step(package)
        assert same(usual.arm.q_ref, odd.arm.q_ref) and usual.report == odd.report
    assert usual.arm._update.compiled is not None and odd.arm._update.compiled is None  # Python from then on
