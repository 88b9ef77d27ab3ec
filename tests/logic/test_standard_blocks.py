"""IEC 61131-3 standard blocks: edge triggers, bistables and the three timers, as truth tables."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from plc_runtime.logic.standard import RS, SR, TOF, TON, TP, FTrig, RTrig

DT = 0.002


def run(block, inputs: list[bool]) -> list[bool]:  # type: ignore[no-untyped-def]
    return [block(value, DT) for value in inputs]


def test_r_trig_is_true_for_the_one_scan_of_the_rising_edge() -> None:
    trig = RTrig()
    assert [trig(v) for v in (False, True, True, False, True)] == [False, True, False, False, True]


def test_r_trig_sees_a_signal_true_at_the_first_call_as_an_edge() -> None:
    assert RTrig()(True) is True


def test_f_trig_is_true_for_the_one_scan_of_the_falling_edge() -> None:
    trig = FTrig()
    assert [trig(v) for v in (True, True, False, False, True, False)] == [
        False,
        False,
        True,
        False,
        False,
        True,
    ]


@pytest.mark.parametrize(
    ("q1", "s1", "r", "expected"),
    [
        (False, False, False, False),
        (False, True, False, True),
        (True, False, False, True),
        (True, False, True, False),
        (False, True, True, True),
        (True, True, True, True),
    ],
)
def test_sr_is_set_dominant(q1: bool, s1: bool, r: bool, expected: bool) -> None:
    assert SR(q1)(s1, r) is expected


@pytest.mark.parametrize(
    ("q1", "s", "r1", "expected"),
    [
        (False, False, False, False),
        (False, True, False, True),
        (True, False, False, True),
        (True, False, True, False),
        (False, True, True, False),
        (True, True, True, False),
    ],
)
def test_rs_is_reset_dominant(q1: bool, s: bool, r1: bool, expected: bool) -> None:
    assert RS(q1)(s, r1) is expected


def test_ton_switches_exactly_pt_after_in_was_first_seen() -> None:
    timer = TON(pt_s=0.010)
    outputs = run(timer, [True] * 7)
    assert outputs == [False, False, False, False, False, True, True]  # 5 x 2 ms after the first scan
    assert timer.et_s == pytest.approx(0.010)


def test_ton_restarts_from_zero_when_in_drops() -> None:
    timer = TON(pt_s=0.006)
    assert run(timer, [True, True, True, False, True, True, True, True]) == [
        False,
        False,
        False,
        False,
        False,
        False,
        False,
        True,
    ]


def test_ton_with_pt_zero_follows_in() -> None:
    assert run(TON(pt_s=0.0), [False, True, False]) == [False, True, False]


def test_ton_reaches_pt_despite_float_sums() -> None:
    timer = TON(pt_s=0.1)
    outputs = run(timer, [True] * 51)
    assert outputs.index(True) == 50  # 50 x 0.002 sums to 0.09999999999999999


def test_tof_holds_q_for_pt_after_in_falls() -> None:
    timer = TOF(pt_s=0.006)
    assert run(timer, [False, True, False, False, False, False, False]) == [
        False,
        True,
        True,
        True,
        True,
        False,
        False,
    ]


def test_tof_retriggers_while_in_comes_back() -> None:
    timer = TOF(pt_s=0.004)
    assert run(timer, [True, False, False, True, False, False, False]) == [
        True,
        True,
        True,
        True,
        True,
        True,
        False,
    ]


def test_tp_gives_one_pulse_of_pt_that_a_new_edge_does_not_extend() -> None:
    timer = TP(pt_s=0.006)
    outputs = run(timer, [True, False, True, False, False, False, True, False])
    assert outputs == [True, True, True, False, False, False, True, True]


def test_tp_et_returns_to_zero_only_after_the_pulse_and_in_false() -> None:
    timer = TP(pt_s=0.004)
    run(timer, [True, True, True, True])
    assert timer.q is False and timer.et_s == pytest.approx(0.004)
    timer(False, DT)
    assert timer.et_s == 0.0


@given(st.lists(st.booleans(), max_size=60), st.floats(min_value=0.0, max_value=0.05))
def test_ton_q_implies_in_held_for_pt(inputs: list[bool], pt_s: float) -> None:
    timer = TON(pt_s=pt_s)
    held = 0
    for value in inputs:
        held = held + 1 if value else 0
        q = timer(value, DT)
        if q:
            assert (held - 1) * DT >= pt_s - 1e-9
        elif value:
            assert (held - 1) * DT < pt_s + 1e-9
