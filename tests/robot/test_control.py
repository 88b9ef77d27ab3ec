"""The control laws: damped inverse near singularities, null-space leakage, scaling, PD, Lyapunov."""

from __future__ import annotations

import itertools

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from plc_runtime.robot.control import (
    LyapunovMonitor,
    SpeedRamp,
    commanded_fraction,
    damped_inverse,
    damping,
    energy_gradient,
    joint_limit_gradient,
    lyapunov,
    manipulability,
    pd_step,
    resolved_rate,
    scale_to_limits,
)
from plc_runtime.robot.ur5 import UR5, ArmModel

MODEL = ArmModel(UR5, (0.0, 0.0, 0.15), payload_kg=1.0)
LIMITS = MODEL.speed_limits_rad_s
THRESHOLD, DAMPING_MAX = 0.01, 0.05
angles = arrays(np.float64, 6, elements=st.floats(-np.pi, np.pi))
unit = arrays(np.float64, 6, elements=st.floats(-1.0, 1.0))


def task_jacobian(q: np.ndarray) -> np.ndarray:
    return MODEL.tcp_jacobian(q)[1]


def singular(joint: int, angle_rad: float) -> np.ndarray:
    """A pose 1 mrad from the elbow (joint 2 = 0: arm stretched) or wrist (joint 4 = 0) singularity."""
    q = np.array([np.pi, -1.2, 1.3, -1.6, -1.5708, 0.3])
    q[joint] = angle_rad
    return q


def test_damped_inverse_stays_bounded_near_the_elbow_and_wrist_singularities() -> None:
    rng = np.random.default_rng(3)
    for joint in (2, 4):  # elbow, wrist 2
        q = singular(joint, 1e-3)
        jacobian = task_jacobian(q)
        w = manipulability(jacobian)
        lam = damping(w, THRESHOLD, DAMPING_MAX)
        assert w < 1e-3 and lam > 0.9 * DAMPING_MAX
        plain = np.linalg.pinv(jacobian)
        for _ in range(50):
            v = rng.normal(size=6)
            v[:3] *= 1.0 / np.linalg.norm(v[:3])  # 1 m/s
            v[3:] *= 0.5 / np.linalg.norm(v[3:])  # 0.5 rad/s
            qd = resolved_rate(jacobian, v, np.zeros(6), 0.0, lam)
            assert np.linalg.norm(qd) <= np.linalg.norm(v) / (2 * lam) + 1e-9  # ||J+|| <= 1 / (2 lambda)
            scaled, _ = scale_to_limits(qd, LIMITS)
            assert np.all(np.abs(scaled) <= LIMITS + 1e-12)
        # the undamped pseudo-inverse would ask for far more than the arm can do
        assert np.abs(plain @ v).max() > 10 * LIMITS.max()


@settings(max_examples=200, deadline=None)
@given(angles, unit, st.sampled_from([1e-3, 1e-2, 0.05, 0.2]))
def test_null_space_term_disturbs_the_task_by_at_most_the_damping_bound(
    q: np.ndarray, z: np.ndarray, lam: float
) -> None:
    jacobian = task_jacobian(q)
    with_null = resolved_rate(jacobian, np.zeros(6), z, 1.0, lam)
    # task velocity caused by the null-space term alone: ||J (I - J+ J) z|| <= lambda / 2 ||z||
    assert np.linalg.norm(jacobian @ with_null) <= lam / 2 * np.linalg.norm(z) + 1e-9
    five = np.vstack((jacobian[:3], jacobian[3:5]))
    assert (
        np.linalg.norm(five @ resolved_rate(five, np.zeros(5), z, 1.0, lam))
        <= lam / 2 * np.linalg.norm(z) + 1e-9
    )


@settings(max_examples=200, deadline=None)
@given(arrays(np.float64, 6, elements=st.floats(-50.0, 50.0)))
def test_uniform_scaling_keeps_the_direction_and_every_joint_within_its_limit(qd: np.ndarray) -> None:
    scaled, scale = scale_to_limits(qd, LIMITS)
    assert 0.0 < scale <= 1.0
    assert np.all(np.abs(scaled) <= LIMITS * (1 + 1e-12))
    assert np.allclose(scaled, qd * scale)
    if np.abs(qd).max() > np.pi:
        assert np.isclose(np.abs(scaled).max(), np.pi)


def test_resolved_rate_equals_the_textbook_form_of_eq_5() -> None:
    rng = np.random.default_rng(5)
    for _ in range(20):
        jacobian = task_jacobian(rng.uniform(-np.pi, np.pi, 6))[:5]
        v, z, lam = rng.normal(size=5), rng.normal(size=6), 0.03
        inverse = damped_inverse(jacobian, lam)
        expected = inverse @ v + (np.eye(6) - inverse @ jacobian) @ (0.7 * z)
        assert np.allclose(resolved_rate(jacobian, v, z, 0.7, lam), expected)


def test_damping_grows_as_manipulability_falls() -> None:
    values = [damping(w, THRESHOLD, DAMPING_MAX) for w in (0.02, 0.01, 0.008, 0.004, 0.0)]
    assert values[0] == values[1] == 0.0
    assert values[2] < values[3] < values[4] == DAMPING_MAX


def _numeric_gradient(function, q: np.ndarray, step: float = 1e-6) -> np.ndarray:  # type: ignore[no-untyped-def]
    gradient = np.zeros(6)
    for j in range(6):
        dq = np.zeros(6)
        dq[j] = step
        gradient[j] = (function(q + dq) - function(q - dq)) / (2 * step)
    return gradient


def test_objective_gradients_match_finite_differences_of_their_objectives() -> None:
    effort = MODEL.effort_limits_nm

    def energy(q: np.ndarray) -> float:
        return -0.5 * float(np.sum((MODEL.gravity_nm(q) / effort) ** 2))

    def limits(q: np.ndarray) -> float:
        half = 0.5 * (MODEL.upper_rad - MODEL.lower_rad)
        return -0.5 * float(np.sum((q / half) ** 2))

    for q in np.random.default_rng(8).uniform(-np.pi, np.pi, (10, 6)):
        analytic = energy_gradient(MODEL.gravity_nm(q), MODEL.gravity_derivative(q), effort)
        assert np.allclose(analytic, _numeric_gradient(energy, q), atol=1e-7)
        assert np.allclose(
            joint_limit_gradient(q, MODEL.lower_rad, MODEL.upper_rad), _numeric_gradient(limits, q)
        )


def run_fixed_target(
    kp: float, kd: float, e0: np.ndarray, ed0: np.ndarray, dt: float, steps: int
) -> list[tuple[float, float]]:
    """The PD joints towards a fixed target (q_d = 0, qd_d = 0) with limits far away: (V, V_seed) per step."""
    kp_v, kd_v = np.full(6, kp), np.full(6, kd)
    big = np.full(6, 1e9)
    q, qd = -e0, -ed0  # e = q_d - q
    values = []
    for _ in range(steps):
        values.append(lyapunov(-q, -qd, kp_v, kd_v))
        q, qd = pd_step(q, qd, np.zeros(6), np.zeros(6), kp_v, kd_v, big, big, dt)
    return values


@settings(max_examples=150, deadline=None)
@given(
    st.floats(1.0, 5000.0),
    st.floats(0.1, 200.0),
    arrays(np.float64, 6, elements=st.floats(-1.0, 1.0)),
    arrays(np.float64, 6, elements=st.floats(-3.0, 3.0)),
    st.sampled_from([0.002, 0.008, 0.05]),
)
def test_v_never_increases_for_a_fixed_target_under_the_pd_law(
    kp: float, kd: float, e0: np.ndarray, ed0: np.ndarray, dt: float
) -> None:
    values = [v for v, _ in run_fixed_target(kp, kd, e0, ed0, dt, 200)]
    for before, after in itertools.pairwise(values):
        assert after <= before * (1 + 1e-12) + 1e-15


def test_the_seeds_v_rises_where_the_monitored_v_falls() -> None:
    # Shipped gains (K_p 2500, K_d 100), the arm at rest 0.1 rad from a fixed target (docs/robot.md).
    values = run_fixed_target(2500.0, 100.0, np.full(6, 0.1), np.zeros(6), 0.008, 40)
    energy = [v for v, _ in values]
    seed = [s for _, s in values]
    assert all(b <= a for a, b in itertools.pairwise(energy))
    rises = [i for i in range(len(seed) - 1) if seed[i + 1] > seed[i] * (1 + 1e-6)]
    assert rises and rises[0] == 0  # from the first step on: K_d e_dot'e_dot grows faster than K_p e'e falls
    assert max(seed) > 5 * seed[0]


def test_monitor_flags_a_rise_with_a_fixed_target_and_holds_the_bit() -> None:
    monitor = LyapunovMonitor(relative_tolerance=1e-9, hold_s=0.1)
    assert not monitor.update(1.0, True, 0.008)
    assert not monitor.update(0.5, True, 0.008)
    assert monitor.update(0.6, True, 0.008) and monitor.violation and monitor.violations == 1
    for _ in range(12):  # 96 ms: still held
        monitor.update(0.1, True, 0.008)
        assert monitor.violation
    monitor.update(0.05, True, 0.008)
    monitor.update(0.04, True, 0.008)
    assert not monitor.violation


def test_monitor_ignores_rises_while_the_target_moves() -> None:
    monitor = LyapunovMonitor()
    for v in (0.1, 0.5, 2.0, 0.3, 0.9):
        assert not monitor.update(v, False, 0.008)
    assert monitor.update(0.95, True, 0.008) is False  # the first fixed step has nothing to compare with
    assert monitor.update(1.0, True, 0.008) is True


def test_stops_ramp_down_at_their_category_deceleration_and_slow_downs_at_category_2s() -> None:
    ramp = SpeedRamp(1.0, 5.0, 4.0, 2.0)
    assert np.isclose(ramp.next_fraction(1.0, 1.0, 1, 0.01), 0.95)
    assert np.isclose(ramp.next_fraction(1.0, 1.0, 2, 0.01), 0.96)
    assert np.isclose(ramp.next_fraction(1.0, 0.5, -1, 0.01), 0.96)
    assert ramp.next_fraction(0.52, 0.5, -1, 0.01) == 0.5
    assert np.isclose(ramp.next_fraction(0.0, 1.0, -1, 0.01), 0.02)
    assert ramp.next_fraction(0.3, 1.0, 2, 1.0) == 0.0


def test_commanded_fraction_is_the_product_clamped_and_not_finite_means_zero() -> None:
    assert commanded_fraction(0.5, 0.3) == 0.15
    assert commanded_fraction(1.0, 1.0) == 1.0
    assert commanded_fraction(2.0, 1.0) == 1.0
    assert commanded_fraction(float("nan"), 1.0) == 0.0
    assert commanded_fraction(float("inf"), 1.0) == 0.0
    assert commanded_fraction(-1.0, 1.0) == 0.0
