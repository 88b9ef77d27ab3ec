"""ISO 13855 and ISO/TS 15066: worked examples as exact values, and the rules."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from plc_runtime.logic.distances import (
    SeparationModel,
    StoppingModel,
    horizontal_intrusion_mm,
    horizontal_minimum_distance,
    largest_passing_time_s,
    orthogonal_minimum_distance,
    separation_terms,
    stopping_performance_s,
    stopping_time_at_s,
)


def test_psenscan_at_400_mm_has_c_1040_mm() -> None:
    c_mm, _, problems, notes = horizontal_intrusion_mm(400.0, 70.0)
    assert c_mm == 1040.0
    assert problems == ()
    assert any("crawl beneath" in note for note in notes)


def test_psenscan_worked_example_gives_1751_mm() -> None:
    t_s = stopping_performance_s(
        [("scanner", 0.062), ("PLC, 2 cycles of 10 ms", 0.020), ("robot stop", 0.30)]
    )
    assert t_s == pytest.approx(0.382)
    distance = horizontal_minimum_distance(t_s, 400.0, 70.0, z_mm=100.0)
    assert distance.k_mm_s == 1600.0
    assert distance.s_mm == pytest.approx(1751.2)


def test_light_curtain_14_mm_worked_example_gives_330_mm() -> None:
    distance = orthogonal_minimum_distance(0.015 + 0.150, 14.0)
    assert distance.c_mm == 0.0 and distance.k_mm_s == 2000.0
    assert distance.s_mm == pytest.approx(330.0)


def test_horizontal_c_never_goes_below_850_mm() -> None:
    assert horizontal_intrusion_mm(1000.0, 70.0)[0] == 850.0  # 1200 - 400 = 800 -> 850
    assert horizontal_intrusion_mm(875.0, 70.0)[0] == 850.0
    assert horizontal_intrusion_mm(0.0, 50.0)[0] == 1200.0


def test_scan_plane_below_the_resolution_limit_is_a_problem() -> None:
    _, _, problems, _ = horizontal_intrusion_mm(250.0, 70.0)  # H_min = 15 (70 - 50) = 300 mm
    assert problems and "H_min = 15 (d - 50) = 300 mm" in problems[0]
    assert horizontal_intrusion_mm(1200.0, 70.0)[2]  # above 1000 mm


def test_orthogonal_k_rules_500_and_100_mm() -> None:
    assert orthogonal_minimum_distance(0.02, 14.0).s_mm == 100.0  # 2000 x 0.02 = 40 -> the 100 mm minimum
    above = orthogonal_minimum_distance(0.30, 30.0)  # 2000 x 0.3 + 128 = 728 > 500 -> K = 1600
    assert above.k_mm_s == 1600.0 and above.s_mm == pytest.approx(1600 * 0.30 + 128)
    floor = orthogonal_minimum_distance(0.23, 30.0)  # 2000 T + C = 588 > 500, 1600 T + C = 496 -> 500
    assert floor.k_mm_s == 1600.0 and floor.s_mm == 500.0


def test_orthogonal_coarse_resolutions() -> None:
    assert orthogonal_minimum_distance(0.2, 60.0).s_mm == pytest.approx(1600 * 0.2 + 850)
    assert orthogonal_minimum_distance(0.2, 300.0).c_mm == 1200.0


def test_largest_passing_time_inverts_s() -> None:
    t_s = largest_passing_time_s(2000.0, 1600.0, 1040.0, 100.0)
    assert 1600.0 * t_s + 1140.0 == pytest.approx(2000.0)


def test_ts15066_worked_example_scanner_path_is_2_05_m() -> None:
    terms = separation_terms(1.0, 1.6, 0.1, 0.3, 1.04, 0.10, 0.02, "braking")
    assert (terms.s_h_m, terms.s_r_m, terms.s_s_m) == pytest.approx((0.64, 0.10, 0.15))
    assert terms.total_m == pytest.approx(2.05)


def test_ts15066_worked_example_at_0_25_mps_is_about_1_60_m() -> None:
    terms = separation_terms(0.25, 1.6, 0.1, 0.15, 1.04, 0.10, 0.02, "braking")
    assert terms.total_m == pytest.approx(0.4 + 0.025 + 0.01875 + 1.04 + 0.12)  # 1.604


def test_constant_speed_form_keeps_the_speed_through_the_stop() -> None:
    terms = separation_terms(1.0, 1.6, 0.1, 0.3, 1.04, 0.10, 0.02, "constant_speed")
    assert terms.s_s_m == pytest.approx(0.30)
    assert terms.total_m == pytest.approx(2.20)


def test_braking_model_scales_the_stopping_time_with_speed() -> None:
    assert stopping_time_at_s(0.5, 1.0, 0.35, "braking") == pytest.approx(0.175)
    assert stopping_time_at_s(0.5, 1.0, 0.35, "constant_speed") == 0.35
    assert stopping_time_at_s(2.0, 1.0, 0.35, "braking") == 0.35


models: st.SearchStrategy[StoppingModel] = st.sampled_from(["braking", "constant_speed"])


def model_of(t_r: float, t_stop: float, model: StoppingModel) -> SeparationModel:
    return SeparationModel(
        t_r_s=t_r, full_speed_mps=1.0, full_stopping_s=t_stop, c_m=0.1, z_m=0.06, model=model
    )


@given(
    distance=st.floats(min_value=0.0, max_value=5.0),
    v_h=st.floats(min_value=0.1, max_value=2.0),
    t_r=st.floats(min_value=0.01, max_value=0.5),
    t_stop=st.floats(min_value=0.0, max_value=1.0),
    model=models,
)
def test_largest_safe_speed_is_where_s_p_meets_the_distance(
    distance: float, v_h: float, t_r: float, t_stop: float, model: StoppingModel
) -> None:
    separation = model_of(t_r, t_stop, model)
    speed = separation.largest_safe_speed_mps(distance, v_h)
    assert speed >= 0.0
    if speed == 0.0:
        assert separation.separation_m(0.0, v_h) >= distance - 1e-9
    elif speed <= 1.0:
        assert separation.separation_m(speed, v_h) == pytest.approx(distance, abs=1e-7)
    else:
        assert separation.separation_m(1.0, v_h) <= distance + 1e-9


@given(st.floats(min_value=0.0, max_value=4.0), st.floats(min_value=0.0, max_value=4.0), models)
def test_largest_safe_speed_grows_with_the_distance(d1: float, d2: float, model: StoppingModel) -> None:
    low, high = sorted((d1, d2))
    separation = model_of(0.145, 0.35, model)
    assert separation.largest_safe_speed_mps(low, 1.6) <= separation.largest_safe_speed_mps(high, 1.6) + 1e-12


def test_an_infinite_distance_allows_any_speed() -> None:
    assert model_of(0.1, 0.3, "braking").largest_safe_speed_mps(math.inf, 1.6) == math.inf


def test_separation_model_matches_the_terms() -> None:
    separation = SeparationModel(0.1, 1.0, 0.3, 1.04, 0.12, "braking")
    assert separation.separation_m(1.0, 1.6) == pytest.approx(2.05)
    assert separation.separation_m(0.5, 1.6) == pytest.approx(
        separation_terms(0.5, 1.6, 0.1, 0.15, 1.04, 0.12, 0.0, "braking").total_m
    )
