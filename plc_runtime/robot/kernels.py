"""The robot client's control step, element by element: what eq. 5 needs of the task (the TCP's
linear velocity and its tool-axis error), and the arm's update after eq. 5 (the reference scaled to
the speed limits, integrated and clamped to the joint limits; the PD joint loop; the standstill
test; V).

One implementation, run two ways with the same bits:

- compiled with numba when the ``jit`` extra is installed (``load()``, called when an
  ``ArmController`` is built, never inside a step): one call each instead of some fifty numpy
  calls on 3- and 6-vectors, each costing about 1 us on a 2-core VM;
- as plain Python otherwise, on the same arrays (``Kernel``).

Both do the same IEEE double operations in the same order as the numpy expressions they replace:
element-wise arithmetic, numpy's NaN-propagating ``maximum`` / ``minimum`` / ``max`` (a NaN
wins), and dot products summed left to right from 0.0, which is what numpy's ``dot`` gives for
vectors this short (OpenBLAS's ddot; tests/robot/test_step_bits.py checks the recorded step both
ways). No fast-math: no reassociation, no fused multiply-add. The matrix products, the linear solve
and pin's kinematics stay in numpy and pin: their BLAS kernels fuse multiply-adds, so no loop here
would give their bits.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

import numpy as np
import numpy.typing as npt

from plc_runtime.logic import kernels as logic_kernels

FloatArray = npt.NDArray[np.float64]
Vector = Any  # a float64 array, or a list of floats (the standalone laws in control.py)
JOINTS = 6
# The rows of ``update``'s output: the next reference, its velocity, the joints, their speeds,
# and where the arm came to rest in the current stop.
Q_REF, QD_REF, Q, QD, REST = range(5)


def _maximum(a: float, b: float) -> float:
    """np.maximum of two values: a NaN wins, a tie gives ``a``."""
    return a if a >= b or a != a else b


def _minimum(a: float, b: float) -> float:
    """np.minimum of two values: a NaN wins, a tie gives ``a``."""
    return a if a <= b or a != a else b


def _peak_ratio(values: Vector, limits: Vector) -> float:
    """(np.abs(values) / limits).max(): NaN if one is NaN."""
    peak: float = abs(values[0]) / limits[0]
    for i in range(1, len(values)):
        ratio = abs(values[i]) / limits[i]
        if ratio > peak or ratio != ratio:
            peak = ratio
    return peak


def _largest_abs(values: Vector) -> float:
    """np.abs(values).max(): NaN if one is NaN."""
    largest: float = abs(values[0])
    for i in range(1, len(values)):
        value = abs(values[i])
        if value > largest or value != value:
            largest = value
    return largest


def _largest_difference(a: Vector, b: Vector) -> float:
    """np.abs(a - b).max(): NaN if one is NaN."""
    largest: float = abs(a[0] - b[0])
    for i in range(1, len(a)):
        difference = abs(a[i] - b[i])
        if difference > largest or difference != difference:
            largest = difference
    return largest


def _weighted_square(a: Vector, b: Vector, weights: Vector) -> float:
    """e'(W e) with e = a - b, summed as numpy's dot (control.ArmController's settled test)."""
    total = 0.0
    for i in range(len(a)):
        error = a[i] - b[i]
        total += error * (weights[i] * error)
    return total


def scale_into(qd: Vector, limits: Vector, out: Vector) -> float:
    """``out`` = qd scaled uniformly so that no joint exceeds its limit; the scale (1 if none does)."""
    peak = _peak_ratio(qd, limits)
    if peak <= 1.0:
        for i in range(len(qd)):
            out[i] = qd[i]
        return 1.0
    scale = 1.0 / peak
    for i in range(len(qd)):
        out[i] = qd[i] * scale
    return scale


def pd_into(
    q: Vector,
    qd: Vector,
    q_ref: Vector,
    qd_ref: Vector,
    pd: Vector,
    dt_s: float,
    q_out: Vector,
    qd_out: Vector,
) -> None:
    """One step of the PD joint loop (control.pd_step), into ``q_out`` and ``qd_out``.

    ``pd`` rows: K_p, K_d, a_max, v_max, -v_max. Solving q_ddot = K_p (q_d - q) + K_d (qd_d - qd)
    at the end of the step per joint gives qd' = (qd + dt (K_p (q_d - q) + K_d qd_d)) /
    (1 + dt K_d + dt^2 K_p); the change of speed is clamped to a_max dt, then the speed to v_max.
    """
    kp, kd, acceleration_limits, speed_limits, negative_speed_limits = pd[0], pd[1], pd[2], pd[3], pd[4]
    dt2_s = dt_s * dt_s
    for i in range(len(q)):
        denominator = 1.0 + dt_s * kd[i] + dt2_s * kp[i]
        change = acceleration_limits[i] * dt_s
        next_speed = (qd[i] + dt_s * (kp[i] * (q_ref[i] - q[i]) + kd[i] * qd_ref[i])) / denominator
        next_speed = _minimum(_maximum(next_speed, qd[i] - change), qd[i] + change)
        next_speed = _minimum(_maximum(next_speed, negative_speed_limits[i]), speed_limits[i])
        qd_out[i] = next_speed
        q_out[i] = q[i] + dt_s * next_speed


def lyapunov_of(
    q_ref: Vector, q: Vector, qd_ref: Vector, qd: Vector, kp: Vector, kd: Vector
) -> tuple[float, float]:
    """(V, the seed's V) of the error e = q_ref - q and its rate qd_ref - qd (control.lyapunov)."""
    potential, kinetic, kinetic_seed = 0.0, 0.0, 0.0
    for i in range(len(q)):
        error, rate = q_ref[i] - q[i], qd_ref[i] - qd[i]
        potential += error * (kp[i] * error)
        kinetic += rate * rate
        kinetic_seed += rate * (kd[i] * rate)
    potential = 0.5 * potential
    return potential + 0.5 * kinetic, potential + 0.5 * kinetic_seed


def task_parts(
    fraction: float,
    path_gain: float,
    setpoint_velocity: Vector,
    setpoint_position: Vector,
    setpoint_rotation: Vector,
    translation: Vector,
    rotation: Vector,
    jacobian: Vector,
    task_velocity: Vector,
    task_jacobian: Vector,
    axis_error: Vector,
) -> None:
    """The position part of the 5-D task (control.ArmController._reference_velocity).

    Into ``task_velocity[:3]`` the TCP's linear velocity, fraction (v + k (p_set - p)); into
    ``task_jacobian[:3]`` the Jacobian's linear rows; into ``axis_error`` the tool axis's error
    z x z_set (control.cross). The tool axis's rows are matrix products, left to numpy.
    """
    for i in range(3):
        task_velocity[i] = fraction * (
            setpoint_velocity[i] + path_gain * (setpoint_position[i] - translation[i])
        )
        for j in range(len(jacobian[i])):
            task_jacobian[i][j] = jacobian[i][j]
    a0, a1, a2 = rotation[0][2], rotation[1][2], rotation[2][2]
    b0, b1, b2 = setpoint_rotation[0][2], setpoint_rotation[1][2], setpoint_rotation[2][2]
    axis_error[0] = a1 * b2 - a2 * b1
    axis_error[1] = a2 * b0 - a0 * b2
    axis_error[2] = a0 * b1 - a1 * b0


def update(
    move: bool,
    velocity: Vector,
    q_ref: Vector,
    q: Vector,
    qd: Vector,
    rest: Vector,
    limits: Vector,
    pd: Vector,
    dt_s: float,
    braked: bool,
    stopping: bool,
    has_rest: bool,
    brake_now: bool,
    thresholds: Vector,
    out: Vector,
) -> tuple[float, bool, bool, bool, bool, float, float]:
    """The arm's step after eq. 5 (control.ArmController.step), into ``out`` (rows Q_REF .. REST).

    ``move``: the reference follows ``velocity`` (eq. 5's joint rates) this step, else it holds.
    ``rest``: where the arm came to rest in this stop, if ``has_rest``. ``limits`` rows: lower,
    upper (rad); ``pd`` rows as ``pd_into``'s. ``brake_now``: a category 1 stop with the applied
    fraction at 0 (the brakes close at standstill). ``thresholds``: the standstill speed, the
    settled limit of e'K_p e, the standstill position window.
    Returns (limit scale, target fixed, standstill, braked, rest set, V, the seed's V).
    """
    q_ref_out, qd_ref_out, q_out, qd_out, rest_out = out[Q_REF], out[QD_REF], out[Q], out[QD], out[REST]
    lower, upper = limits[0], limits[1]
    n = len(q)
    limit_scale = 1.0
    if move:
        limit_scale = scale_into(velocity, pd[3], qd_ref_out)
        for i in range(n):
            reference = _minimum(_maximum(q_ref[i] + dt_s * qd_ref_out[i], lower[i]), upper[i])
            qd_ref_out[i] = (reference - q_ref[i]) / dt_s
            q_ref_out[i] = reference
    else:
        for i in range(n):
            qd_ref_out[i] = 0.0
            q_ref_out[i] = q_ref[i]
    target_fixed = True
    for i in range(n):
        if qd_ref_out[i] != 0.0:  # also for a NaN, as ndarray.any()
            target_fixed = False
    if braked:
        for i in range(n):
            qd_out[i] = 0.0
            q_out[i] = q[i]
    else:
        pd_into(q, qd, q_ref_out, qd_ref_out, pd, dt_s, q_out, qd_out)
    slow = _largest_abs(qd_out) <= thresholds[0]
    rest_set = False
    if has_rest:
        standstill = slow and _largest_difference(q_out, rest) <= thresholds[2]
    else:
        settled = _weighted_square(q_ref_out, q_out, pd[0]) <= thresholds[1]
        standstill = target_fixed and slow and settled
        if stopping and standstill:
            rest_set = True
            for i in range(n):
                rest_out[i] = q_out[i]
    if brake_now and standstill and not braked:
        braked = True
        for i in range(n):
            qd_out[i] = 0.0
            q_ref_out[i] = q_out[i]
    v, v_seed = lyapunov_of(q_ref_out, q_out, qd_ref_out, qd_out, pd[0], pd[1])
    return limit_scale, target_fixed, standstill, braked, rest_set, v, v_seed


# -- the two ways to run it -----------------------------------------------------------------------
Update = Callable[..., tuple[float, bool, bool, bool, bool, float, float]]


@dataclass(frozen=True, slots=True)
class Compiled:
    """The numba dispatchers of ``task_parts`` and ``update``."""

    task_parts: Callable[..., None]
    update: Update


_loaded: list[Compiled | None] = []  # [] until load() ran, then [the compiled kernels or None]


def load() -> Compiled | None:
    """The compiled kernels, compiled (or loaded from numba's on-disk cache) and run once on the
    first call; None without numba (the plain-Python path then runs, with the same bits)."""
    if not _loaded:
        _loaded.append(_compile())
    return _loaded[0]


def _compile() -> Compiled | None:
    helpers = (_maximum, _minimum, _peak_ratio, _largest_abs, _largest_difference, _weighted_square,
               scale_into, pd_into, lyapunov_of)  # fmt: skip
    compiled = logic_kernels.compile_with(helpers, (task_parts, update))
    if compiled is None:
        return None
    task, step = compiled
    _warm_up(task, step)
    # Any other argument types raise TypeError instead of compiling a new version, which would
    # take seconds inside a step: the caller then takes the plain path.
    task.disable_compile()
    step.disable_compile()
    return Compiled(task_parts=task, update=step)


def _warm_up(task: Callable[..., None], step: Update) -> None:
    """Compile for the arrays the arm passes: C-contiguous float64, and pin's rotations in Fortran
    order, all writeable."""
    v, pd, out = np.ones(JOINTS), np.ones((5, JOINTS)), np.zeros((5, JOINTS))
    rotation, three = np.asfortranarray(np.eye(3)), np.ones(3)
    task(
        1.0, 1.0, three, three, rotation, three, rotation, np.ones((6, JOINTS)), np.zeros(5), out, np.zeros(3)
    )
    step(True, v, v, v, v, v, np.ones((2, JOINTS)), pd, 0.008, False, True, False, True, three, out)


R = TypeVar("R")


class Kernel(Generic[R]):
    """One of the functions above for one caller: compiled while the arguments are of the types it
    was compiled for, else as Python (the same bits, slower; numpy's float64 elements are IEEE
    doubles too). After the first arguments that do not fit, it stays with Python: numba's
    refusal costs about 2 ms, which must not recur at every step."""

    __slots__ = ("compiled", "function")

    def __init__(self, compiled: Callable[..., R] | None, function: Callable[..., R]):
        self.compiled = compiled
        self.function = function

    def __call__(self, *args: Any) -> R:
        if self.compiled is not None:
            try:
                return self.compiled(*args)
            except TypeError:  # arrays of another type (not float64, not C order, read-only)
                self.compiled = None
        return self.function(*args)
