"""The robot client's control laws (the seed's eq. 5 and its PD joint loop) and Lyapunov monitoring.

Pure: plain functions and small state objects; no clock, socket or logging, ``dt`` is passed in.

- Eq. 5: q_dot = J+ v + (I - J+ J) k_0 dw/dq, with J+ = J'(J J' + lambda^2 I)^-1 the damped
  pseudo-inverse (``np.linalg.solve``, never ``inv``) and a damping that grows as the
  manipulability sqrt(det(J J')) falls below a threshold (Nakamura's rule), then uniform
  scaling so no joint exceeds its speed limit while the direction is kept.
- The joint loop: each joint a double integrator q_ddot = u with u = K_p e + K_d e_dot on the
  reference (q_d, qd_d), evaluated at the end of the step (implicit Euler: unconditionally
  stable at 125 Hz, and for a fixed target V below never increases from one step to the next),
  accelerations then speeds clamped to their limits before integrating.
- Lyapunov: V = 1/2 e'K_p e + 1/2 e_dot'e_dot, for which dV/dt = -e_dot'K_d e_dot <= 0 with a
  fixed target; the seed's V = 1/2 e'K_p e + 1/2 e_dot'K_d e_dot is computed beside it (it can
  rise under this law: docs/robot.md).
- The applied speed fraction follows speed_scaling x target_speed_fraction through ramps:
  slowing down at the category 2 deceleration, a stop at its category's deceleration, speeding
  up at ``speed_up_acceleration_mps2``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, cast

import numpy as np
import numpy.typing as npt
from pinocchio import log3

from plc_runtime.robot import kernels, linalg
from plc_runtime.robot.ur5 import ArmModel

FloatArray = npt.NDArray[np.float64]
Objective = Literal["energy", "joint_limits"]


# -- eq. 5 ----------------------------------------------------------------------------------------
def manipulability(jacobian: FloatArray) -> float:
    """Yoshikawa's measure sqrt(det(J J')); 0 at a singularity."""
    return gram_manipulability(jacobian @ jacobian.T)


def gram_manipulability(gram: FloatArray) -> float:
    """sqrt(det(G)) of the Gram matrix G = J J' (the step forms G once for this and eq. 5)."""
    return math.sqrt(max(linalg.det(gram), 0.0))


def damping(manipulability_value: float, threshold: float, damping_max: float) -> float:
    """lambda: 0 above the threshold, growing to ``damping_max`` at a singularity.

    lambda^2 = lambda_max^2 (1 - (w / w_0)^2) for w < w_0 (Nakamura and Hanafusa).
    """
    if manipulability_value >= threshold:
        return 0.0
    ratio = manipulability_value / threshold
    return damping_max * math.sqrt(1.0 - ratio * ratio)


def damped_inverse(jacobian: FloatArray, damping_value: float) -> FloatArray:
    """J+ = J'(J J' + lambda^2 I)^-1; its norm is at most 1 / (2 lambda)."""
    rows = jacobian.shape[0]
    gram = jacobian @ jacobian.T
    if damping_value > 0.0:
        gram = gram + (damping_value * damping_value) * np.eye(rows)
    return cast(FloatArray, np.linalg.solve(gram, jacobian).T)


def resolved_rate(
    jacobian: FloatArray,
    task_velocity: FloatArray,
    gradient: FloatArray,
    null_space_gain: float,
    damping_value: float,
    gram: FloatArray | None = None,
) -> FloatArray:
    """Eq. 5: J+ v + (I - J+ J) k_0 dw/dq.

    Computed as z + J'(J J' + lambda^2 I)^-1 (v - J z) with z = k_0 dw/dq: the same vector, with
    one linear solve for one right-hand side instead of forming J+. ``gram`` is J J' when the
    caller has it already (the same product, so the same bits).
    """
    secondary = null_space_gain * gradient
    if gram is None:
        gram = jacobian @ jacobian.T
    if damping_value > 0.0:
        gram = gram + (damping_value * damping_value) * _identity(jacobian.shape[0])
    return secondary + jacobian.T @ linalg.solve(gram, task_velocity - jacobian @ secondary)


_IDENTITIES: dict[int, FloatArray] = {}


def _identity(rows: int) -> FloatArray:
    """np.eye(rows), made once per size and never written."""
    eye = _IDENTITIES.get(rows)
    if eye is None:
        eye = _IDENTITIES[rows] = np.eye(rows)
        eye.flags.writeable = False
    return eye


def cross(a: FloatArray, b: FloatArray) -> FloatArray:
    """a x b for 3-vectors (np.cross costs about 20 us a call; this about 2)."""
    a0, a1, a2 = a
    b0, b1, b2 = b
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def scale_to_limits(qd: FloatArray, speed_limits: FloatArray) -> tuple[FloatArray, float]:
    """Uniform scaling s = min(1, min_i v_max,i / |qd_i|): every joint within its limit, same direction."""
    scaled = [0.0] * len(qd)
    scale = kernels.scale_into(qd.tolist(), speed_limits.tolist(), scaled)
    return np.array(scaled), scale


def joint_limit_gradient(q: FloatArray, lower: FloatArray, upper: FloatArray) -> FloatArray:
    """dw/dq of w(q) = -1/2 sum(((q_i - c_i) / h_i)^2), c the middle and h half the range of joint i."""
    centre = 0.5 * (upper + lower)
    half = 0.5 * (upper - lower)
    return -(q - centre) / (half * half)


def energy_gradient(
    gravity_nm: FloatArray, gravity_derivative: FloatArray, effort_limits_nm: FloatArray
) -> FloatArray:
    """dw/dq of w(q) = -1/2 sum((g_i(q) / tau_max,i)^2): the motor currents that holding the arm
    against gravity costs (current ~ torque), the seed's energy objective."""
    weighted = gravity_nm / (effort_limits_nm * effort_limits_nm)
    return -(gravity_derivative.T @ weighted)


# -- the joint loop -------------------------------------------------------------------------------
def pd_step(
    q: FloatArray,
    qd: FloatArray,
    q_ref: FloatArray,
    qd_ref: FloatArray,
    kp: FloatArray,
    kd: FloatArray,
    acceleration_limits: FloatArray,
    speed_limits: FloatArray,
    dt_s: float,
) -> tuple[FloatArray, FloatArray]:
    """One step of q_ddot = K_p (q_d - q) + K_d (qd_d - qd), evaluated at the end of the step.

    Solving the implicit equations per joint gives qd' = (qd + dt (K_p (q_d - q) + K_d qd_d)) /
    (1 + dt K_d + dt^2 K_p); the acceleration and then the speed are clamped before q integrates.
    """
    rows = [
        kp.tolist(),
        kd.tolist(),
        acceleration_limits.tolist(),
        speed_limits.tolist(),
        (-speed_limits).tolist(),
    ]
    q_next, qd_next = [0.0] * len(q), [0.0] * len(q)
    kernels.pd_into(q.tolist(), qd.tolist(), q_ref.tolist(), qd_ref.tolist(), rows, dt_s, q_next, qd_next)
    return np.array(q_next), np.array(qd_next)


def lyapunov(
    error: FloatArray, error_rate: FloatArray, kp: FloatArray, kd: FloatArray
) -> tuple[float, float]:
    """(V, the seed's V): 1/2 e'K_p e + 1/2 e_dot'e_dot and 1/2 e'K_p e + 1/2 e_dot'K_d e_dot."""
    zero = [0.0] * len(error)  # e - 0.0 is e, to the bit
    return kernels.lyapunov_of(error.tolist(), zero, error_rate.tolist(), zero, kp.tolist(), kd.tolist())


@dataclass
class LyapunovMonitor:
    """Checks online that V does not increase while the target is fixed; a violation is held.

    A violation (V rising by more than the rounding tolerance over one step with the same
    fixed target) sets ``violation`` for at least ``hold_s`` so that the daemon, which reads
    the status register once per scan, cannot miss it; ``violations`` counts them all.
    """

    relative_tolerance: float = 1e-9
    hold_s: float = 0.1
    violation: bool = False
    violations: int = 0
    _previous_v: float | None = None
    _held_s: float = 0.0

    def update(self, v: float, target_fixed: bool, dt_s: float) -> bool:
        previous = self._previous_v
        rose = (
            previous is not None
            and target_fixed
            and v > previous + self.relative_tolerance * max(previous, 1.0)
        )
        if rose:
            self.violations += 1
            self._held_s = self.hold_s
        else:
            self._held_s = max(0.0, self._held_s - dt_s)
        self._previous_v = v if target_fixed else None
        self.violation = rose or self._held_s > 0.0
        return rose


# -- the applied speed ----------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class SpeedRamp:
    """How fast the applied fraction may change, as TCP accelerations at full speed."""

    full_tcp_mps: float
    category_1_deceleration_mps2: float
    category_2_deceleration_mps2: float
    speed_up_acceleration_mps2: float

    def next_fraction(self, applied: float, commanded: float, stop_category: int, dt_s: float) -> float:
        """The applied fraction after ``dt_s``: towards 0 in a stop (category 1 or 2), else the command."""
        target = 0.0 if stop_category in (1, 2) else commanded
        if target < applied:
            deceleration = (
                self.category_1_deceleration_mps2 if stop_category == 1 else self.category_2_deceleration_mps2
            )
            return max(target, applied - deceleration / self.full_tcp_mps * dt_s)
        return min(target, applied + self.speed_up_acceleration_mps2 / self.full_tcp_mps * dt_s)


def commanded_fraction(speed_scaling: float, target_speed_fraction: float) -> float:
    """speed_scaling x target_speed_fraction in [0, 1]; anything not finite counts as 0 (safe)."""
    product = speed_scaling * target_speed_fraction
    if not np.isfinite(product):
        return 0.0
    return min(1.0, max(0.0, float(product)))


# -- the arm: reference by eq. 5, joints by the PD loop -------------------------------------------
TaskSpace = Literal["pose", "position_and_axis"]
# Once at standstill in a stop, the arm counts as standing while every joint stays this close to
# where it came to rest (a safe operating stop's position window): the settling arm may swing
# through its reference once by a few 1e-5 rad, which must not take the acknowledgement back.
STANDSTILL_WINDOW_RAD = 1e-3


@dataclass(frozen=True, slots=True)
class Setpoint:
    """Where the task wants the TCP now (base frame): pose, and velocity per unit of path time.

    ``moving`` False means hold: the reference stays where it is (a dwell, the end of the work).
    """

    position_m: FloatArray
    rotation: FloatArray
    velocity_mps: FloatArray
    moving: bool


@dataclass(frozen=True, slots=True)
class ControlGains:
    kp_per_s2: FloatArray
    kd_per_s: FloatArray
    path_gain_per_s: float
    damping_max: float
    manipulability_threshold: float
    null_space_gain: float
    objective: Objective
    task_space: TaskSpace
    speed_limits_rad_s: FloatArray
    acceleration_limits_rad_s2: FloatArray
    standstill_rad_s: float


@dataclass(frozen=True, slots=True)
class StepReport:
    """What one step did: the path-time rate for the task, the monitor, the arm's state flags."""

    path_rate: float
    applied_fraction: float
    lyapunov_v: float
    lyapunov_v_seed: float
    violation: bool
    standstill: bool
    braked: bool
    limit_scale: float


class ArmController:
    """The simulated arm under the seed's hierarchical velocity control (state is explicit here).

    Two layers: the *reference* (q_d, qd_d) follows the task through eq. 5 on the Jacobian at
    q_d, with a path-error feedback (closed-loop inverse kinematics) so that integration never
    drifts; the *joints* (q, qd) follow the reference through the PD law. ``model`` is an
    ``ArmModel`` (ur5.py); only its ``tcp_jacobian``, gravity and limits are used.
    """

    def __init__(
        self, model: ArmModel, gains: ControlGains, ramp: SpeedRamp, q0: FloatArray, monitor: LyapunovMonitor
    ):
        self.model = model
        self.gains = gains
        self.ramp = ramp
        self.monitor = monitor
        self.q = np.array(q0, dtype=float)
        self.qd = np.zeros(6)
        self.q_ref = self.q.copy()
        self.qd_ref = np.zeros(6)
        self.applied_fraction = 0.0
        self._reference_speed_mps = 0.0  # fraction x the task's path speed, the last step
        self.braked = False
        self.rest_q: FloatArray | None = None  # where the arm came to rest in the current stop
        self._task_jacobian = np.zeros((5, 6))
        self._task_velocity = np.zeros(5)
        self._axis_error = np.zeros(3)
        self.speed_limits = np.minimum(gains.speed_limits_rad_s, model.speed_limits_rad_s)
        # kernels.update's constants: the joint limits; the PD loop's gains and limits; the
        # standstill speed, the settled limit of e'K_p e and the standstill window
        self._limits = np.array([model.lower_rad, model.upper_rad], dtype=np.float64)
        self._pd = np.array(
            [
                gains.kp_per_s2,
                gains.kd_per_s,
                gains.acceleration_limits_rad_s2,
                self.speed_limits,
                -self.speed_limits,
            ],
            dtype=np.float64,
        )
        self._thresholds = np.array(
            [gains.standstill_rad_s, gains.standstill_rad_s**2, STANDSTILL_WINDOW_RAD]
        )
        compiled = kernels.load()  # compiled here, never inside a step
        self._task_parts = kernels.Kernel(compiled.task_parts if compiled else None, kernels.task_parts)
        self._update = kernels.Kernel(compiled.update if compiled else None, kernels.update)

    def _gradient(self, q: FloatArray) -> FloatArray:
        model = self.model
        if self.gains.objective == "joint_limits":
            return joint_limit_gradient(q, model.lower_rad, model.upper_rad)
        return energy_gradient(model.gravity_nm(q), model.gravity_derivative(q), model.effort_limits_nm)

    def _reference_velocity(self, setpoint: Setpoint, fraction: float) -> FloatArray:
        gains = self.gains
        placement, jacobian = self.model.tcp_jacobian(self.q_ref)
        rotation = placement.rotation
        if gains.task_space == "pose":
            linear = fraction * (
                setpoint.velocity_mps + gains.path_gain_per_s * (setpoint.position_m - placement.translation)
            )
            angular = fraction * gains.path_gain_per_s * log3(setpoint.rotation @ rotation.T)
            task_jacobian, task_velocity = jacobian, np.concatenate((linear, angular))
        else:
            # Only the tool axis is a task: rotation about it is left to the null space.
            task_jacobian, task_velocity, axis_error = (
                self._task_jacobian,
                self._task_velocity,
                self._axis_error,
            )
            self._task_parts(
                fraction, gains.path_gain_per_s, setpoint.velocity_mps, setpoint.position_m,
                setpoint.rotation, placement.translation, rotation, jacobian, task_velocity,
                task_jacobian, axis_error,
            )  # fmt: skip
            plane = rotation[:, :2].T
            task_jacobian[3:] = plane @ jacobian[3:]
            task_velocity[3:] = plane @ axis_error
            task_velocity[3:] *= fraction * gains.path_gain_per_s
        gram = task_jacobian @ task_jacobian.T
        damping_value = damping(gram_manipulability(gram), gains.manipulability_threshold, gains.damping_max)
        gradient = self._gradient(self.q_ref)
        return resolved_rate(
            task_jacobian, task_velocity, gradient, fraction * gains.null_space_gain, damping_value, gram
        )

    def hold_at(self, q: FloatArray) -> None:
        """Stand still at ``q`` (a safety plane's protective stop): joints, reference and ramp."""
        self.q = np.array(q, dtype=float)
        self.qd = np.zeros(6)
        self.q_ref = self.q.copy()
        self.qd_ref = np.zeros(6)
        self.applied_fraction = 0.0
        self._reference_speed_mps = 0.0

    def step(self, setpoint: Setpoint, commanded: float, stop_category: int, dt_s: float) -> StepReport:
        """One control step: ramp the fraction, move the reference, move the joints, monitor V."""
        stopping = stop_category in (1, 2)
        fraction = self.applied_fraction = self.ramp.next_fraction(
            self.applied_fraction, commanded, stop_category, dt_s
        )
        path_speed = linalg.norm(setpoint.velocity_mps) if setpoint.moving else 0.0
        if stopping:
            # In a stop the TCP's reference speed only falls, by the category's deceleration: a
            # stop at a dwell or at the start of a segment holds at once, and a motion that
            # would speed up along its profile (a segment just begun) is not let to.
            deceleration = (
                self.ramp.category_1_deceleration_mps2
                if stop_category == 1
                else self.ramp.category_2_deceleration_mps2
            )
            allowed_mps = max(0.0, self._reference_speed_mps - deceleration * dt_s)
            fraction = min(fraction, allowed_mps / path_speed) if path_speed > 1e-9 else 0.0
            self.applied_fraction = fraction
        self._reference_speed_mps = fraction * path_speed
        if self.braked and not stopping:
            self.braked = False  # brakes released; the reference starts from where the arm is
        if not stopping:
            self.rest_q = None
        # The reference follows eq. 5, then the joints the PD loop; standstill and V
        # (kernels.update: the comments there say what each part does and why).
        move = setpoint.moving and fraction > 0.0 and not self.braked
        velocity = self._reference_velocity(setpoint, fraction) if move else self.q_ref
        has_rest = self.rest_q is not None
        out = np.empty((5, 6))
        result = self._update(
            move, velocity, self.q_ref, self.q, self.qd, self.rest_q if has_rest else self.q, self._limits,
            self._pd, dt_s, self.braked, stopping, has_rest, stop_category == 1 and fraction == 0.0,
            self._thresholds, out,
        )  # fmt: skip
        # as Python on numpy's elements the results are numpy scalars: the report holds floats and bools
        limit_scale, v, v_seed = float(result[0]), float(result[5]), float(result[6])
        target_fixed, standstill, self.braked, rest_set = (
            bool(result[1]),
            bool(result[2]),
            bool(result[3]),
            result[4],
        )
        self.q_ref, self.qd_ref = out[kernels.Q_REF], out[kernels.QD_REF]
        self.q, self.qd = out[kernels.Q], out[kernels.QD]
        if rest_set:
            self.rest_q = out[kernels.REST]
        self.monitor.update(v, target_fixed, dt_s)
        return StepReport(
            path_rate=fraction * limit_scale if setpoint.moving else (1.0 if fraction > 0.0 else 0.0),
            applied_fraction=fraction,
            lyapunov_v=v,
            lyapunov_v_seed=v_seed,
            violation=self.monitor.violation,
            standstill=standstill,
            braked=self.braked,
            limit_scale=limit_scale,
        )
