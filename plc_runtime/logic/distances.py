"""Minimum distances: ISO 13855 (S = K T + C + Z) and ISO/TS 15066 (protective separation S_p).

Pure functions of numbers, each returning its terms so that ``plc-runtime check`` can print every
one. ISO 13855 works in millimetres and mm/s, as the standard writes it; ISO/TS 15066 in metres
and m/s, as the runtime does inside. Formulas and worked examples: docs/safety.md,
docs/safety.md.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

StoppingModel = Literal["braking", "constant_speed"]
Rows = Any  # the stopping table's (speed, time, distance) rows: a sequence of them, or an (N, 3) array
# (T_r, full speed, full stopping time, C, Z, braking): a SeparationModel's ``numbers``
ModelNumbers = tuple[float, float, float, float, float, bool]

# ISO 13855 constants (mm, mm/s)
K_HAND_MM_S = 2000.0  # hand / arm approach, orthogonal fields, where S <= 500 mm
K_WALK_MM_S = 1600.0  # walking approach; parallel (horizontal) fields
S_HAND_LIMIT_MM = 500.0
S_FINGER_MIN_MM = 100.0
C_HORIZONTAL_MIN_MM = 850.0
H_MAX_MM = 1000.0
CRAWL_UNDER_H_MM = 300.0


@dataclass(frozen=True, slots=True)
class Iso13855Distance:
    """S = K T + C + Z with the rule that chose each term."""

    t_s: float
    k_mm_s: float
    k_rule: str
    c_mm: float
    c_rule: str
    z_mm: float
    s_mm: float
    problems: tuple[str, ...] = ()  # a problem fails the check whatever the distance
    notes: tuple[str, ...] = ()


def stopping_performance_s(parts: Sequence[tuple[str, float]]) -> float:
    """T of ISO 13855: the sum of the response and stopping times along the chain."""
    return math.fsum(seconds for _, seconds in parts)


def horizontal_intrusion_mm(
    height_mm: float, resolution_mm: float
) -> tuple[float, str, tuple[str, ...], tuple[str, ...]]:
    """C for a horizontal field (parallel approach): 1200 - 0.4 H, at least 850 mm.

    The height H must satisfy 15 (d - 50) <= H <= 1000 mm for the detection capability d.
    Returns (C, rule, problems, notes).
    """
    problems: list[str] = []
    notes: list[str] = []
    h_min_mm = max(0.0, 15.0 * (resolution_mm - 50.0))
    if height_mm < h_min_mm:
        problems.append(
            f"H = {height_mm:.0f} mm is below H_min = 15 (d - 50) = {h_min_mm:.0f} mm "
            f"for d = {resolution_mm:.0f} mm"
        )
    if height_mm > H_MAX_MM:
        problems.append(f"H = {height_mm:.0f} mm is above the {H_MAX_MM:.0f} mm that ISO 13855 allows")
    if height_mm > CRAWL_UNDER_H_MM:
        notes.append(
            f"H = {height_mm:.0f} mm > {CRAWL_UNDER_H_MM:.0f} mm: a person may crawl beneath the field "
            "(ISO 13855: consider it in the risk assessment; the 2024 edition reportedly says 200 mm)"
        )
    raw_mm = 1200.0 - 0.4 * height_mm
    c_mm = max(C_HORIZONTAL_MIN_MM, raw_mm)
    rule = f"C = 1200 - 0.4 H = 1200 - 0.4 x {height_mm:.0f} = {raw_mm:.0f} mm"
    rule += (
        f", raised to the minimum {C_HORIZONTAL_MIN_MM:.0f} mm"
        if raw_mm < C_HORIZONTAL_MIN_MM
        else " (>= 850)"
    )
    return c_mm, rule, tuple(problems), tuple(notes)


def horizontal_minimum_distance(
    t_s: float, height_mm: float, resolution_mm: float, z_mm: float
) -> Iso13855Distance:
    """ISO 13855 for a horizontal protective field (a safety laser scanner): S = 1600 T + C + Z."""
    c_mm, c_rule, problems, notes = horizontal_intrusion_mm(height_mm, resolution_mm)
    s_mm = K_WALK_MM_S * t_s + c_mm + z_mm
    return Iso13855Distance(
        t_s=t_s,
        k_mm_s=K_WALK_MM_S,
        k_rule="K = 1600 mm/s (parallel approach to a horizontal field)",
        c_mm=c_mm,
        c_rule=c_rule,
        z_mm=z_mm,
        s_mm=s_mm,
        problems=problems,
        notes=notes,
    )


def orthogonal_minimum_distance(t_s: float, resolution_mm: float, z_mm: float = 0.0) -> Iso13855Distance:
    """ISO 13855 for a vertical ESPE (light curtain, multi-beam grid) approached orthogonally.

    d <= 40 mm: S = 2000 T + 8 (d - 14), at least 100 mm; if that exceeds 500 mm, S = 1600 T +
    8 (d - 14), but not below 500 mm. 40 < d <= 70 mm: S = 1600 T + 850. Coarser (beams): C =
    1200 mm, the single-beam value, which is also the most conservative.
    """
    if resolution_mm <= 40.0:
        c_mm = max(0.0, 8.0 * (resolution_mm - 14.0))
        c_rule = f"C = 8 (d - 14) = 8 x ({resolution_mm:.0f} - 14) = {c_mm:.0f} mm (d <= 40 mm)"
        s_hand_mm = K_HAND_MM_S * t_s + c_mm
        if s_hand_mm <= S_HAND_LIMIT_MM:
            s_mm = max(S_FINGER_MIN_MM, s_hand_mm)
            k_mm_s = K_HAND_MM_S
            k_rule = "K = 2000 mm/s (S <= 500 mm)"
            if s_hand_mm < S_FINGER_MIN_MM:
                k_rule += f"; S raised to the minimum {S_FINGER_MIN_MM:.0f} mm"
        else:
            s_walk_mm = K_WALK_MM_S * t_s + c_mm
            s_mm = max(S_HAND_LIMIT_MM, s_walk_mm)
            k_mm_s = K_WALK_MM_S
            k_rule = "K = 1600 mm/s (S with 2000 mm/s was above 500 mm)"
            if s_walk_mm < S_HAND_LIMIT_MM:
                k_rule += f"; S raised to {S_HAND_LIMIT_MM:.0f} mm"
        return Iso13855Distance(t_s, k_mm_s, k_rule, c_mm, c_rule, z_mm, s_mm + z_mm)
    if resolution_mm <= 70.0:
        c_mm, c_rule = 850.0, "C = 850 mm (40 < d <= 70 mm: arm / leg detection)"
    else:
        c_mm, c_rule = 1200.0, "C = 1200 mm (d > 70 mm: beams, the single-beam value)"
    s_mm = K_WALK_MM_S * t_s + c_mm + z_mm
    return Iso13855Distance(t_s, K_WALK_MM_S, "K = 1600 mm/s", c_mm, c_rule, z_mm, s_mm)


def normal_approach_distance_mm(t_s: float, c_mm: float) -> tuple[float, float, str]:
    """(S, K, rule) of ISO 13855 for an approach normal to a detection zone: S = 2000 T + C where that
    is 500 mm or less, else S = 1600 T + C, but not below 500 mm."""
    s_hand_mm = K_HAND_MM_S * t_s + c_mm
    if s_hand_mm <= S_HAND_LIMIT_MM:
        return s_hand_mm, K_HAND_MM_S, f"K = 2000 mm/s (2000 T + C = {s_hand_mm:.0f} mm <= 500 mm)"
    s_mm = max(S_HAND_LIMIT_MM, K_WALK_MM_S * t_s + c_mm)
    return s_mm, K_WALK_MM_S, f"K = 1600 mm/s (2000 T + C = {s_hand_mm:.0f} mm > 500 mm)"


def approach_speed_mps(distance_m: float, v_h_mps: float) -> float:
    """The human speed of an S_p that must fit ``distance_m``: ISO 13855's hand speed 2.0 m/s where
    the distance is 500 mm or less, the given speed (1.6 m/s, or measured) beyond; never below it."""
    if distance_m <= S_HAND_LIMIT_MM / 1e3:
        return max(v_h_mps, K_HAND_MM_S / 1e3)
    return v_h_mps


def largest_passing_time_s(available_mm: float, k_mm_s: float, c_mm: float, z_mm: float) -> float:
    """The largest T with K T + C + Z <= available (negative: no T passes)."""
    return (available_mm - c_mm - z_mm) / k_mm_s


# -- ISO/TS 15066 ------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class SeparationTerms:
    """S_p = S_h + S_r + S_s + C + Z_d + Z_r (ISO/TS 15066 5.5.4), constant speeds over each interval."""

    v_r_mps: float
    v_h_mps: float
    t_r_s: float
    t_s_s: float
    s_h_m: float
    s_r_m: float
    s_s_m: float
    c_m: float
    z_d_m: float
    z_r_m: float

    @property
    def total_m(self) -> float:
        return self.s_h_m + self.s_r_m + self.s_s_m + self.c_m + self.z_d_m + self.z_r_m


def stopping_time_at_s(
    speed_mps: float, full_speed_mps: float, full_stopping_s: float, model: StoppingModel
) -> float:
    """T_s at a speed: ``braking`` = constant deceleration (T_s scales with the speed); ``constant_speed`` =
    the stopping time from full speed whatever the speed."""
    return _stopping_time_s(speed_mps, full_speed_mps, full_stopping_s, model == "braking")


# The separation model as functions of floats (and the stopping table's rows, a sequence of
# (speed, time, distance) rows or an (N, 3) array): Python runs them as they are, and
# logic/kernels.py compiles them with numba when the jit extra is there, the same operations in
# the same order, so the same bits. ``_max`` and ``_min`` are Python's max and min of two values
# (the first one on a tie or a NaN in the second), written out so that both give them.
def _max(a: float, b: float) -> float:
    return b if b > a else a


def _min(a: float, b: float) -> float:
    return b if b < a else a


def _stopping_time_s(speed_mps: float, full_speed_mps: float, full_stopping_s: float, braking: bool) -> float:
    if not braking:
        return full_stopping_s
    return full_stopping_s * _min(1.0, _max(0.0, speed_mps) / full_speed_mps)


def stop_at_s_m(
    v_r_mps: float, full_speed_mps: float, full_stopping_s: float, braking: bool, rows: Rows
) -> tuple[float, float]:
    """``SeparationModel.stop_at``."""
    t_s_s = _stopping_time_s(v_r_mps, full_speed_mps, full_stopping_s, braking)
    s_s_m = (0.5 if braking else 1.0) * v_r_mps * t_s_s
    if len(rows) == 0 or v_r_mps <= 0.0:
        return t_s_s, s_s_m
    for i in range(len(rows)):
        if rows[i][0] >= v_r_mps - 1e-12:
            return _max(t_s_s, rows[i][1]), _max(s_s_m, rows[i][2])
    last = len(rows) - 1
    ratio = v_r_mps / rows[last][0]
    return _max(t_s_s, rows[last][1] * ratio), _max(s_s_m, rows[last][2] * ratio * ratio)


def separation_at_m(v_r_mps: float, v_h_mps: float, model: ModelNumbers, rows: Rows) -> float:
    """``SeparationModel.separation_m`` (without its cache); ``model`` is its ``numbers``."""
    t_r_s, full_speed_mps, full_stopping_s, c_m, z_m, braking = model
    t_s_s, s_s_m = stop_at_s_m(v_r_mps, full_speed_mps, full_stopping_s, braking, rows)
    return v_h_mps * (t_r_s + t_s_s) + v_r_mps * t_r_s + s_s_m + c_m + z_m


def largest_safe_mps(distance_m: float, v_h_mps: float, model: ModelNumbers, rows: Rows) -> float:
    """``SeparationModel.largest_safe_speed_mps``; ``model`` is its ``numbers``."""
    bound = specified_largest_mps(distance_m, v_h_mps, model)
    if len(rows) == 0 or bound <= 0.0:
        return bound
    if separation_at_m(0.0, v_h_mps, model, rows) > distance_m:
        return 0.0
    low, high = 0.0, _min(bound, 10.0 * model[1])
    if separation_at_m(high, v_h_mps, model, rows) <= distance_m:
        return high
    while high - low > 1e-4:
        middle = 0.5 * (low + high)
        if separation_at_m(middle, v_h_mps, model, rows) <= distance_m:
            low = middle
        else:
            high = middle
    return low


def specified_largest_mps(distance_m: float, v_h_mps: float, model: ModelNumbers) -> float:
    """``largest_safe_mps`` in closed form, for the specified stopping model alone (see
    ``SeparationModel.largest_safe_speed_mps``)."""
    if not math.isfinite(distance_m):
        return math.inf if distance_m > 0 else 0.0
    t_r_s, full_speed_mps, full_stopping_s, c_m, z_m, braking = model
    if not braking:
        horizon_s = t_r_s + full_stopping_s
        slack_m = distance_m - v_h_mps * horizon_s - c_m - z_m
        if slack_m < 0.0:
            return 0.0
        return slack_m / horizon_s if horizon_s > 0.0 else math.inf
    slack_m = distance_m - v_h_mps * t_r_s - c_m - z_m
    if slack_m < 0.0:
        return 0.0
    if full_stopping_s <= 0.0:  # stops at once: S_p(v) = v T_r + v_h T_r + C + Z
        return slack_m / t_r_s if t_r_s > 0.0 else math.inf
    inverse_deceleration = full_stopping_s / full_speed_mps  # 1 / a
    quadratic = 0.5 * inverse_deceleration
    linear = t_r_s + v_h_mps * inverse_deceleration
    # the positive root of quadratic v^2 + linear v - slack, in the form that does not cancel
    denominator = linear + math.sqrt(linear * linear + 4.0 * quadratic * slack_m)
    return 2.0 * slack_m / denominator if denominator > 0.0 else math.inf


def _terms(
    v_r_mps: float, v_h_mps: float, t_r_s: float, t_s_s: float, model: StoppingModel
) -> tuple[float, float, float]:
    """(S_h, S_r, S_s): S_h = v_h (T_r + T_s); S_r = v_r T_r; S_s = v_r T_s / 2 (``braking``: linear
    deceleration to standstill within T_s) or v_r T_s (``constant_speed``: the robot assumed to keep
    its speed through T_s, the bound when no braking data are known)."""
    braking_factor = 0.5 if model == "braking" else 1.0
    return v_h_mps * (t_r_s + t_s_s), v_r_mps * t_r_s, braking_factor * v_r_mps * t_s_s


def separation_terms(
    v_r_mps: float,
    v_h_mps: float,
    t_r_s: float,
    t_s_s: float,
    c_m: float,
    z_d_m: float,
    z_r_m: float,
    model: StoppingModel,
) -> SeparationTerms:
    """The terms of S_p for a robot at v_r with stopping time T_s (see ``_terms``)."""
    s_h_m, s_r_m, s_s_m = _terms(v_r_mps, v_h_mps, t_r_s, t_s_s, model)
    return SeparationTerms(v_r_mps, v_h_mps, t_r_s, t_s_s, s_h_m, s_r_m, s_s_m, c_m, z_d_m, z_r_m)


@dataclass(frozen=True, slots=True)
class SeparationModel:
    """What S_p needs besides the two speeds, fixed for one sensing loop: its reaction time T_r, the
    robot's braking (full speed, stopping time from it, the stopping model), C and Z = Z_d + Z_r."""

    t_r_s: float
    full_speed_mps: float
    full_stopping_s: float
    c_m: float
    z_m: float
    model: StoppingModel
    # the measured stopping table of the zone stop: (speed, time, distance) rows, speeds ascending,
    # monotone; where a row exceeds the specified T_s or S_s, the row counts (docs/safety.md)
    rows: tuple[tuple[float, float, float], ...] = ()
    # (v_r, v_h, S_p) of the last ``separation_m``: a cache of a pure function, not part of the model
    _last: list[tuple[float, float, float] | None] = field(
        default_factory=lambda: [None], init=False, repr=False, compare=False
    )

    @property
    def braking(self) -> bool:
        return self.model == "braking"

    @property
    def numbers(self) -> ModelNumbers:
        """(T_r, full speed, full stopping time, C, Z, braking): the model's arguments to the
        module's functions (``separation_at_m``, ``largest_safe_mps``)."""
        return self.t_r_s, self.full_speed_mps, self.full_stopping_s, self.c_m, self.z_m, self.braking

    def stop_at(self, v_r_mps: float) -> tuple[float, float]:
        """(T_s, S_s) at robot speed v_r: the specified model's, raised to the measured row of the
        next faster speed (above the table: the last row, time scaled with v, distance with v^2)."""
        return stop_at_s_m(v_r_mps, self.full_speed_mps, self.full_stopping_s, self.braking, self.rows)

    def separation_m(self, v_r_mps: float, v_h_mps: float) -> float:
        """S_p at robot speed v_r, with T_s and S_s from ``stop_at`` (the last answer is kept: the
        scan asks for the same two speeds scan after scan)."""
        last = self._last[0]
        if last is not None and last[0] == v_r_mps and last[1] == v_h_mps:
            return last[2]
        separation = separation_at_m(v_r_mps, v_h_mps, self.numbers, self.rows)
        self._last[0] = (v_r_mps, v_h_mps, separation)
        return separation

    def largest_safe_speed_mps(self, distance_m: float, v_h_mps: float) -> float:
        """The largest robot speed v >= 0 with S_p(v) <= distance (0 if even a standing robot is too close).

        ``constant_speed``: S_p(v) = (v_h + v)(T_r + T_s) + C + Z is linear in v. ``braking``: with the
        deceleration a = full speed / full stopping time, T_s(v) = v / a and S_p(v) = v^2 / (2a) +
        v (T_r + v_h / a) + v_h T_r + C + Z, a quadratic whose positive root is the answer. Not capped
        at full speed: the caller turns it into a fraction. With measured rows S_p only grows, so the
        answer lies below the specified model's: bisection on the monotone S_p(v) (to 0.1 mm/s).
        """
        return largest_safe_mps(distance_m, v_h_mps, self.numbers, self.rows)
