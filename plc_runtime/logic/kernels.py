"""The scan's compiled kernels: the closest pair between the arm's capsules and the person's joints,
the extent check of the robot's geometry, and the camera's largest safe speed (distances.py's
bisection over the stopping table), compiled with numba when the ``jit`` extra is installed.

Each kernel does the same floating-point operations in the same order as the numpy path of
logic/capsules.py (no fast-math: no reassociation, no fused multiply-add), so both give the same
bits (tests/logic/test_kernels.py compares them); the numpy path costs one ufunc call per step,
about 2 us each on a 2-core VM, the kernel one call for the whole query (docs/PERFORMANCE.md).
``load()`` imports numba and compiles (or loads from numba's cache) on first use, which takes
about a second: the program calls it when it is built, never inside a scan.
Without numba (the ``jit`` extra not installed) the numpy path runs, with the same results.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from plc_runtime.image import FloatArray
from plc_runtime.logic import distances


@dataclass(frozen=True, slots=True)
class Kernels:
    """The compiled functions (numba dispatchers)."""

    closest: Callable[[FloatArray, FloatArray, FloatArray], float]
    joint_closest: Callable[[FloatArray, FloatArray, FloatArray, FloatArray], None]
    extent: Callable[[FloatArray], tuple[float, float]]
    approach: Callable[[FloatArray, FloatArray, np.ndarray, FloatArray, FloatArray, float, float], float]
    body: Callable[[FloatArray, np.ndarray, float, FloatArray, FloatArray], int]
    # distances.largest_safe_mps compiled: (distance, v_h, the model's numbers, the stopping
    # table's rows as an (N, 3) array)
    largest_safe: Callable[..., float]
    version: str


_COMPILED_DTYPES = (np.dtype(np.float64), np.dtype(np.bool_))
_loaded: list[Kernels | None] = []  # [] until load() ran, then [the kernels or None]


def _surface(x: float, y: float, z: float, segments: FloatArray, radii: FloatArray, c: int) -> float:
    """Centre-to-surface distance of the point (x, y, z) to capsule c: the steps of the numpy path
    (capsules.Capsules.rows and capsules._Tiles.surface_m), one scalar at a time."""
    sx, sy, sz = segments[c, 0, 0], segments[c, 0, 1], segments[c, 0, 2]
    ax, ay, az = segments[c, 1, 0] - sx, segments[c, 1, 1] - sy, segments[c, 1, 2] - sz
    length2 = (ax * ax + ay * ay) + az * az
    inverse = 1.0 / (length2 if length2 > 1e-18 else 1e-18)
    ox, oy, oz = x - sx, y - sy, z - sz
    along = ((ox * ax + oy * ay) + oz * az) * inverse
    along = along if along > 0.0 else 0.0
    along = along if along < 1.0 else 1.0
    ox, oy, oz = ox - along * ax, oy - along * ay, oz - along * az
    return float(math.sqrt((ox * ox + oy * oy) + oz * oz) - radii[c])


def _closest(columns: FloatArray, segments: FloatArray, radii: FloatArray) -> float:
    """The smallest centre-to-surface distance over (3, J) joint columns and N capsules."""
    best = math.inf
    for j in range(columns.shape[1]):
        x, y, z = columns[0, j], columns[1, j], columns[2, j]
        for c in range(radii.shape[0]):
            distance = _surface(x, y, z, segments, radii, c)
            if distance < best:
                best = distance
    return best


def _joint_closest(columns: FloatArray, segments: FloatArray, radii: FloatArray, out: FloatArray) -> None:
    """``out[j]`` = the smallest centre-to-surface distance of joint j over the N capsules."""
    for j in range(columns.shape[1]):
        x, y, z = columns[0, j], columns[1, j], columns[2, j]
        best = math.inf
        for c in range(radii.shape[0]):
            distance = _surface(x, y, z, segments, radii, c)
            if distance < best:
                best = distance
        out[j] = best


def _approach(
    now: FloatArray,
    before: FloatArray,
    near: np.ndarray,
    segments: FloatArray,
    radii: FloatArray,
    joint_radius_m: float,
    warning_m: float,
) -> float:
    """The largest decrease of the distance (each joint to its nearest capsule, minus the joint's
    radius) from ``before`` to ``now`` (both (J, 3)) among the joints marked in ``near`` (valid in
    both frames) whose distance now is below ``warning_m``; -inf if there is none. The steps of
    camera.CameraStage._update_speed's numpy path."""
    largest = -math.inf
    for j in range(now.shape[0]):
        if not near[j]:
            continue
        d_now, d_before = math.inf, math.inf
        for c in range(radii.shape[0]):
            distance = _surface(now[j, 0], now[j, 1], now[j, 2], segments, radii, c)
            if distance < d_now:
                d_now = distance
            distance = _surface(before[j, 0], before[j, 1], before[j, 2], segments, radii, c)
            if distance < d_before:
                d_before = distance
        if joint_radius_m != 0.0:
            d_now -= joint_radius_m
            d_before -= joint_radius_m
        if d_now < warning_m and d_before - d_now > largest:
            largest = d_before - d_now
    return largest


def _body(joints: FloatArray, valid: np.ndarray, limit_m: float, used: FloatArray, clean: FloatArray) -> int:
    """One tracked body's check and copies: its valid joints into the first rows of ``used`` and
    every joint into ``clean`` with the invalid ones zeroed; the number of valid joints, or -1 if a
    valid joint is NaN or not within ``limit_m`` of the cell origin on every axis (camera.py's
    _checked_body does the same with numpy)."""
    count = 0
    for j in range(joints.shape[0]):
        if valid[j]:
            for k in range(3):
                value = joints[j, k]
                if not (-limit_m < value < limit_m):  # also False for NaN
                    return -1
                used[count, k] = value
                clean[j, k] = value
            count += 1
        else:
            clean[j, 0] = clean[j, 1] = clean[j, 2] = 0.0
    return count


def _extent(values: FloatArray) -> tuple[float, float]:
    """(min, max) of every element; (nan, nan) if one is NaN (as numpy's min and max)."""
    flat = values.ravel()
    low, high = math.inf, -math.inf
    for value in flat:
        if value != value:
            return math.nan, math.nan
        if value < low:
            low = value
        if value > high:
            high = value
    return low, high


def fits(*arrays: np.ndarray) -> bool:
    """Whether the arrays have the types the kernels were compiled for (float64 or bool, C order,
    writeable): any other would make numba compile a new version, which takes a second, inside a
    scan (numba types a read-only array, a frozen or shared-memory buffer, as another type)."""
    for a in arrays:
        flags = a.flags  # a new flags object at every access: once per array
        if not (flags.c_contiguous and flags.writeable and flags.aligned and a.dtype in _COMPILED_DTYPES):
            return False
    return True


def loaded() -> Kernels | None:
    """The kernels if ``load()`` has run in this process and found numba, else None (never compiles:
    the paths that may run inside a scan take the kernels only once they are there)."""
    return _loaded[0] if _loaded else None


def load() -> Kernels | None:
    """The compiled kernels, compiled (or loaded from numba's on-disk cache) and run once on the
    first call; None without numba."""
    if not _loaded:
        _loaded.append(_compile())
    return _loaded[0]


def compile_with(
    helpers: Iterable[Callable[..., Any]], functions: Sequence[Callable[..., Any]]
) -> list[Any] | None:
    """``functions`` compiled by numba (no fast-math, cached on disk, without the GIL), or None
    without numba. The ``helpers`` they call as module globals are compiled into them, while Python
    keeps calling the same functions as they are (numba's ``register_jitable``): one source for
    the compiled path and the Python one (also robot/kernels.py's)."""
    try:
        import numba
        from numba.extending import register_jitable
    except ImportError:  # the jit extra is not installed
        return None
    for helper in helpers:
        register_jitable(helper)
    jit = numba.njit(cache=True, nogil=True)
    return [jit(function) for function in functions]


def _compile() -> Kernels | None:
    helpers = (_surface, distances._max, distances._min, distances._stopping_time_s, distances.stop_at_s_m,
               distances.separation_at_m, distances.specified_largest_mps)  # fmt: skip
    functions = (_closest, _joint_closest, _extent, _approach, _body, distances.largest_safe_mps)
    compiled = compile_with(helpers, functions)
    if compiled is None:  # the numpy path
        return None
    import numba

    closest, joint_closest, extent, approach, body, largest_safe = compiled
    kernels = Kernels(
        closest, joint_closest, extent, approach, body, largest_safe, version=f"numba {numba.__version__}"
    )
    _warm_up(kernels)
    return kernels


def _warm_up(kernels: Kernels) -> None:
    """Compile for the array layouts the scan passes (C-contiguous float64)."""
    columns, segments, radii = np.zeros((3, 1)), np.zeros((1, 2, 3)), np.zeros(1)
    kernels.closest(columns, segments, radii)
    kernels.joint_closest(columns, segments, radii, np.zeros(1))
    kernels.extent(segments)
    kernels.extent(radii)
    kernels.extent(columns)
    joints, valid = np.zeros((1, 3)), np.ones(1, dtype=np.bool_)
    kernels.approach(joints, joints, valid, segments, radii, 0.0, 1.0)
    kernels.body(joints, valid, 1.0, np.zeros((1, 3)), np.zeros((1, 3)))
    kernels.largest_safe(1.0, 1.6, (0.1, 1.0, 0.3, 0.1, 0.1, True), np.array([[0.5, 0.2, 0.05]]))
