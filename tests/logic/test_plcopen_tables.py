"""The PLCopen safety blocks, state table by state table (PLCopen Safety v2.01 DiagCodes, see
docs/safety.md), plus invariants.

Each row puts a block in a state (with the Reset level it saw last scan), applies one scan of
inputs and names the state it must be in afterwards. The rows are written from the PLCopen
tables, not read off the code's ``TRANSITIONS``; test_plcopen_transitions.py checks that they
fire every row of those tables.
"""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from plc_runtime.logic.plcopen import (
    Antivalent,
    EmergencyStop,
    Equivalent,
    EquivalentDiag,
    Espe,
    EStopDiag,
    OutControl,
    OutControlDiag,
    SafetyRequest,
    SafetyRequestDiag,
)

DT = 0.002
DISCREPANCY = 0.010

E = EquivalentDiag
# (from, A, B, waited before this scan, to)
EQUIVALENT_ROWS = [
    (E.IDLE, False, False, 0.0, E.INIT),
    (E.INIT, True, False, 0.0, E.WAIT_FOR_B),
    (E.INIT, False, True, 0.0, E.WAIT_FOR_A),
    (E.INIT, True, True, 0.0, E.ENABLED),
    (E.INIT, False, False, 0.0, E.INIT),
    (E.WAIT_FOR_B, True, False, 0.004, E.WAIT_FOR_B),
    (E.WAIT_FOR_B, True, True, 0.004, E.ENABLED),
    (E.WAIT_FOR_B, False, False, 0.004, E.INIT),
    (E.WAIT_FOR_B, True, False, DISCREPANCY - DT, E.DISCREPANCY_WAITING_FOR_B),
    (E.WAIT_FOR_B, True, True, DISCREPANCY - DT, E.DISCREPANCY_WAITING_FOR_B),  # elapsed is checked first
    (E.WAIT_FOR_A, False, True, 0.004, E.WAIT_FOR_A),
    (E.WAIT_FOR_A, True, True, 0.004, E.ENABLED),
    (E.WAIT_FOR_A, False, False, 0.004, E.INIT),
    (E.WAIT_FOR_A, False, True, DISCREPANCY - DT, E.DISCREPANCY_WAITING_FOR_A),
    (E.ENABLED, True, True, 0.0, E.ENABLED),
    (E.ENABLED, False, False, 0.0, E.INIT),
    (E.ENABLED, True, False, 0.0, E.FROM_ACTIVE_WAIT),
    (E.ENABLED, False, True, 0.0, E.FROM_ACTIVE_WAIT),
    (E.FROM_ACTIVE_WAIT, True, False, 0.004, E.FROM_ACTIVE_WAIT),
    (E.FROM_ACTIVE_WAIT, True, True, 0.004, E.FROM_ACTIVE_WAIT),  # both must drop before re-enabling
    (E.FROM_ACTIVE_WAIT, False, False, 0.004, E.INIT),
    (E.FROM_ACTIVE_WAIT, True, False, DISCREPANCY - DT, E.DISCREPANCY_FROM_ACTIVE),
    (E.DISCREPANCY_WAITING_FOR_B, True, True, 0.0, E.DISCREPANCY_WAITING_FOR_B),
    (E.DISCREPANCY_WAITING_FOR_B, False, False, 0.0, E.INIT),
    (E.DISCREPANCY_WAITING_FOR_A, True, False, 0.0, E.DISCREPANCY_WAITING_FOR_A),
    (E.DISCREPANCY_WAITING_FOR_A, False, False, 0.0, E.INIT),
    (E.DISCREPANCY_FROM_ACTIVE, True, True, 0.0, E.DISCREPANCY_FROM_ACTIVE),
    (E.DISCREPANCY_FROM_ACTIVE, False, False, 0.0, E.INIT),
]


@pytest.mark.parametrize(("start", "a", "b", "waited", "end"), EQUIVALENT_ROWS)
def test_sf_equivalent_state_table(start: E, a: bool, b: bool, waited: float, end: E) -> None:
    block = Equivalent(DISCREPANCY)
    block.state, block.waited_s = start, waited
    out = block(True, a, b, DT)
    assert E(block.state) is end
    assert out is (end is E.ENABLED)
    assert block.error is (end.value >= 0xC000)


@pytest.mark.parametrize("start", list(E))
def test_sf_equivalent_activate_false_goes_idle_from_any_state(start: E) -> None:
    block = Equivalent(DISCREPANCY)
    block.state = start
    assert block(False, True, True, DT) is False
    assert block.state == E.IDLE and not block.ready


def test_sf_equivalent_discrepancy_elapses_exactly_at_the_discrepancy_time() -> None:
    block = Equivalent(0.1)
    block.state = E.ENABLED
    block(True, True, False, DT)  # enters 8806 with the timer at 0
    scans = 0
    while block.state == E.FROM_ACTIVE_WAIT:
        block(True, True, False, DT)
        scans += 1
    assert block.state == E.DISCREPANCY_FROM_ACTIVE and scans == 50


# (from, NC, NO, to)
ANTIVALENT_ROWS = [
    (E.INIT, True, False, E.ENABLED),
    (E.INIT, True, True, E.WAIT_FOR_B),  # NC active, waiting for NO to drop
    (E.INIT, False, False, E.WAIT_FOR_A),  # NO active, waiting for NC to rise
    (E.ENABLED, False, True, E.INIT),
    (E.ENABLED, True, True, E.FROM_ACTIVE_WAIT),
]


@pytest.mark.parametrize(("start", "nc", "no", "end"), ANTIVALENT_ROWS)
def test_sf_antivalent_is_equivalent_with_the_no_channel_inverted(
    start: E, nc: bool, no: bool, end: E
) -> None:
    block = Antivalent(DISCREPANCY)
    block.state = start
    block(True, nc, no, DT)
    assert E(block.state) is end


S = EStopDiag
# (from, S_In, S_StartReset, S_AutoReset, Reset last scan, Reset now, to)
ESTOP_ROWS = [
    (S.IDLE, True, False, False, False, False, S.INIT),
    (S.INIT, True, False, False, False, False, S.START_INHIBIT),
    (S.INIT, False, False, False, False, False, S.START_INHIBIT),
    (S.INIT, False, True, False, False, False, S.DEMAND),
    (S.INIT, True, True, False, False, False, S.ENABLED),
    (S.START_INHIBIT, False, False, False, False, False, S.START_INHIBIT),
    (S.START_INHIBIT, True, False, False, False, False, S.WAIT_FOR_RESET_1),
    (S.WAIT_FOR_RESET_1, True, False, False, False, False, S.WAIT_FOR_RESET_1),
    (S.WAIT_FOR_RESET_1, True, False, False, False, True, S.ENABLED),  # rising edge
    (S.WAIT_FOR_RESET_1, True, False, False, True, True, S.STATIC_RESET_1),  # static TRUE
    (S.WAIT_FOR_RESET_1, False, False, False, False, False, S.START_INHIBIT),
    (S.WAIT_FOR_RESET_1, False, False, False, False, True, S.START_INHIBIT),
    (S.STATIC_RESET_1, True, False, False, True, True, S.STATIC_RESET_1),
    (S.STATIC_RESET_1, True, False, False, True, False, S.WAIT_FOR_RESET_1),
    (S.ENABLED, True, False, False, False, False, S.ENABLED),
    (S.ENABLED, False, False, False, False, False, S.DEMAND),
    (S.ENABLED, False, False, False, False, True, S.DEMAND),
    (S.DEMAND, False, False, True, False, False, S.DEMAND),
    (S.DEMAND, True, False, False, False, False, S.WAIT_FOR_RESET_2),
    (
        S.DEMAND,
        True,
        False,
        False,
        False,
        True,
        S.WAIT_FOR_RESET_2,
    ),  # a reset during the demand does not count
    (S.DEMAND, True, False, True, False, False, S.ENABLED),
    (S.WAIT_FOR_RESET_2, True, False, False, False, False, S.WAIT_FOR_RESET_2),
    (S.WAIT_FOR_RESET_2, True, False, False, False, True, S.ENABLED),
    (S.WAIT_FOR_RESET_2, True, False, False, True, True, S.STATIC_RESET_2),
    (S.WAIT_FOR_RESET_2, False, False, False, False, False, S.DEMAND),  # not C011 (a known model bug)
    (S.WAIT_FOR_RESET_2, False, False, False, False, True, S.DEMAND),
    (S.WAIT_FOR_RESET_2, True, False, True, False, False, S.ENABLED),
    (S.STATIC_RESET_2, True, False, False, True, True, S.STATIC_RESET_2),
    (S.STATIC_RESET_2, True, False, False, True, False, S.WAIT_FOR_RESET_2),
]


@pytest.mark.parametrize("block_type", [EmergencyStop, Espe])
@pytest.mark.parametrize(
    ("start", "safe_in", "start_reset", "auto_reset", "before", "reset", "end"), ESTOP_ROWS
)
def test_sf_emergency_stop_and_sf_espe_state_table(
    block_type: type[EmergencyStop],
    start: S,
    safe_in: bool,
    start_reset: bool,
    auto_reset: bool,
    before: bool,
    reset: bool,
    end: S,
) -> None:
    block = block_type()
    block.state, block._last_reset = start, before
    out = block(True, safe_in, start_reset, auto_reset, reset)
    assert S(block.state) is end
    assert out is (end is S.ENABLED)
    assert block.reset_request is (end in (S.WAIT_FOR_RESET_1, S.WAIT_FOR_RESET_2))
    assert block.safety_demand is (end in (S.START_INHIBIT, S.DEMAND))


@pytest.mark.parametrize("start", list(S))
def test_sf_emergency_stop_activate_false_goes_idle_from_any_state(start: S) -> None:
    block = EmergencyStop()
    block.state = start
    assert block(False, True, True, True, False) is False and block.state == S.IDLE


def test_type_names_are_the_plcopen_names() -> None:
    names = [
        cls.TYPE_NAME for cls in (Equivalent, Antivalent, EmergencyStop, Espe, OutControl, SafetyRequest)
    ]
    assert names == [
        "SF_Equivalent",
        "SF_Antivalent",
        "SF_EmergencyStop",
        "SF_ESPE",
        "SF_OutControl",
        "SF_SafetyRequest",
    ]


C = OutControlDiag
# (from, S_SafeControl, ProcessControl, ProcessControl last scan, S_StartReset, S_AutoReset,
#  Reset last scan, Reset now, StaticControl, to)
OUT_CONTROL_ROWS = [
    (C.IDLE, True, True, True, True, True, False, False, True, C.INIT),
    (C.INIT, True, True, True, True, True, False, False, True, C.PROCESS_INACTIVE),
    (C.INIT, False, True, True, True, True, False, False, True, C.SAFETY_TRIGGERED),
    (C.INIT, True, False, False, False, True, False, False, True, C.INIT),
    (C.INIT, True, False, False, False, True, False, True, True, C.PROCESS_INACTIVE),
    (C.INIT, False, False, False, False, True, False, True, True, C.INIT),
    (C.INIT, True, False, False, False, True, True, True, True, C.STATIC_RESET_INIT),
    (C.INIT, True, True, False, False, True, False, True, True, C.RESET_WITH_PROCESS_INIT),
    (C.STATIC_RESET_INIT, True, False, False, False, True, True, True, True, C.STATIC_RESET_INIT),
    (C.STATIC_RESET_INIT, True, False, False, False, True, True, False, True, C.INIT),
    (C.RESET_WITH_PROCESS_INIT, True, True, True, False, True, False, False, True, C.RESET_WITH_PROCESS_INIT),
    (C.RESET_WITH_PROCESS_INIT, True, False, True, False, True, True, False, True, C.INIT),
    (C.PROCESS_INACTIVE, True, True, True, False, True, False, False, True, C.ENABLED),
    (C.PROCESS_INACTIVE, True, False, False, False, True, False, False, True, C.PROCESS_INACTIVE),
    (C.PROCESS_INACTIVE, False, True, True, False, True, False, False, True, C.SAFETY_TRIGGERED),
    (C.PROCESS_INACTIVE, True, True, False, False, True, False, False, False, C.ENABLED),  # an edge
    (C.PROCESS_INACTIVE, True, True, True, False, True, False, False, False, C.STATIC_PROCESS_CONTROL),
    (C.STATIC_PROCESS_CONTROL, True, True, True, False, True, False, False, False, C.STATIC_PROCESS_CONTROL),
    (C.STATIC_PROCESS_CONTROL, True, False, True, False, True, False, False, False, C.PROCESS_INACTIVE),
    (C.ENABLED, True, True, True, False, True, False, False, True, C.ENABLED),
    (C.ENABLED, False, True, True, False, True, False, False, True, C.SAFETY_TRIGGERED),
    (C.ENABLED, True, False, True, False, True, False, False, True, C.PROCESS_INACTIVE),
    (C.SAFETY_TRIGGERED, False, True, True, False, True, False, False, True, C.SAFETY_TRIGGERED),
    (C.SAFETY_TRIGGERED, True, True, True, False, True, False, False, True, C.PROCESS_INACTIVE),
    (C.SAFETY_TRIGGERED, True, True, True, False, False, False, False, True, C.RESTART_INHIBIT),
    (C.RESTART_INHIBIT, True, True, True, False, False, False, False, True, C.RESTART_INHIBIT),
    (C.RESTART_INHIBIT, True, True, True, False, False, False, True, True, C.PROCESS_INACTIVE),
    (C.RESTART_INHIBIT, False, True, True, False, False, False, True, True, C.SAFETY_TRIGGERED),
    (C.RESTART_INHIBIT, True, True, True, False, False, True, True, True, C.STATIC_RESET_LOCK),
    (C.RESTART_INHIBIT, True, True, False, False, False, False, True, True, C.RESET_WITH_PROCESS_LOCK),
    (C.STATIC_RESET_LOCK, True, True, True, False, False, True, False, True, C.RESTART_INHIBIT),
    (
        C.RESET_WITH_PROCESS_LOCK,
        True,
        True,
        True,
        False,
        False,
        False,
        False,
        True,
        C.RESET_WITH_PROCESS_LOCK,
    ),
    (C.RESET_WITH_PROCESS_LOCK, True, False, True, False, False, True, False, True, C.RESTART_INHIBIT),
]


@pytest.mark.parametrize(
    (
        "start",
        "safe",
        "process",
        "process_before",
        "start_reset",
        "auto_reset",
        "reset_before",
        "reset",
        "static",
        "end",
    ),
    OUT_CONTROL_ROWS,
)
def test_sf_out_control_state_table(
    start: C,
    safe: bool,
    process: bool,
    process_before: bool,
    start_reset: bool,
    auto_reset: bool,
    reset_before: bool,
    reset: bool,
    static: bool,
    end: C,
) -> None:
    block = OutControl(static_control=static)
    block.state, block._last_reset, block._last_process = start, reset_before, process_before
    out = block(True, safe, process, start_reset, auto_reset, reset)
    assert C(block.state) is end
    assert out is (end is C.ENABLED)


@pytest.mark.parametrize("start", list(C))
def test_sf_out_control_activate_false_goes_idle_from_any_state(start: C) -> None:
    block = OutControl(static_control=True)
    block.state = start
    assert block(False, True, True, True, True, False) is False and block.state == C.IDLE


R = SafetyRequestDiag
MONITORING = 0.010
# (from, S_OpMode, S_Acknowledge, S_StartReset, Reset last scan, Reset now, waited before, to)
SAFETY_REQUEST_ROWS = [
    (R.IDLE, True, False, True, False, False, 0.0, R.INIT),
    (R.INIT, True, False, True, False, False, 0.0, R.OPERATION),
    (R.INIT, False, False, True, False, False, 0.0, R.WAIT_FOR_CONFIRMATION),
    (R.INIT, True, False, False, False, False, 0.0, R.INIT),
    (R.INIT, True, False, False, False, True, 0.0, R.OPERATION),
    (R.INIT, True, False, False, True, True, 0.0, R.STATIC_RESET_INIT),
    (R.STATIC_RESET_INIT, True, False, False, True, False, 0.0, R.INIT),
    (R.OPERATION, True, False, True, False, False, 0.0, R.OPERATION),
    (R.OPERATION, False, False, True, False, False, 0.0, R.WAIT_FOR_CONFIRMATION),
    (R.WAIT_FOR_CONFIRMATION, False, False, True, False, False, 0.004, R.WAIT_FOR_CONFIRMATION),
    (R.WAIT_FOR_CONFIRMATION, False, True, True, False, False, 0.004, R.SAFE_STATE_CONFIRMED),
    (R.WAIT_FOR_CONFIRMATION, True, False, True, False, False, 0.004, R.OPERATION),
    (R.WAIT_FOR_CONFIRMATION, False, False, True, False, False, MONITORING - DT, R.NOT_CONFIRMED_IN_TIME),
    (R.SAFE_STATE_CONFIRMED, False, True, True, False, False, 0.0, R.SAFE_STATE_CONFIRMED),
    (R.SAFE_STATE_CONFIRMED, False, False, True, False, False, 0.0, R.ACKNOWLEDGE_LOST),
    (R.SAFE_STATE_CONFIRMED, True, False, True, False, False, 0.0, R.OPERATION),
    (R.ACKNOWLEDGE_LOST, False, True, True, False, False, 0.0, R.ACKNOWLEDGE_LOST),
    (R.ACKNOWLEDGE_LOST, False, True, True, False, True, 0.0, R.ERROR_RESET),
    (R.ACKNOWLEDGE_LOST, False, True, True, True, True, 0.0, R.STATIC_RESET_ACKNOWLEDGE_LOST),
    (R.STATIC_RESET_ACKNOWLEDGE_LOST, False, True, True, True, False, 0.0, R.ACKNOWLEDGE_LOST),
    (R.NOT_CONFIRMED_IN_TIME, False, False, True, False, True, 0.0, R.ERROR_RESET),
    (R.NOT_CONFIRMED_IN_TIME, False, False, True, True, True, 0.0, R.STATIC_RESET_NOT_CONFIRMED),
    (R.STATIC_RESET_NOT_CONFIRMED, False, False, True, True, False, 0.0, R.NOT_CONFIRMED_IN_TIME),
    (R.ERROR_RESET, False, False, True, False, False, 0.0, R.ERROR_RESET),
    (R.ERROR_RESET, False, True, True, False, False, 0.0, R.SAFE_STATE_CONFIRMED),
    (R.ERROR_RESET, True, False, True, False, False, 0.0, R.OPERATION),
]


@pytest.mark.parametrize(
    ("start", "op_mode", "acknowledge", "start_reset", "reset_before", "reset", "waited", "end"),
    SAFETY_REQUEST_ROWS,
)
def test_sf_safety_request_state_table(
    start: R,
    op_mode: bool,
    acknowledge: bool,
    start_reset: bool,
    reset_before: bool,
    reset: bool,
    waited: float,
    end: R,
) -> None:
    block = SafetyRequest(MONITORING)
    block.state, block._last_reset, block.waited_s = start, reset_before, waited
    out = block(True, op_mode, acknowledge, start_reset, reset, DT)
    assert R(block.state) is end
    assert out is (end is R.SAFE_STATE_CONFIRMED)
    assert block.safety_request is (end is R.OPERATION)


@pytest.mark.parametrize("start", list(R))
def test_sf_safety_request_activate_false_goes_idle_from_any_state(start: R) -> None:
    block = SafetyRequest(MONITORING)
    block.state, block.waited_s = start, 0.004
    assert block(False, False, True, True, False, DT) is False and block.state == R.IDLE
    assert block.waited_s == 0.004  # the monitoring timer does not count while Activate is FALSE


# -- invariants over any input sequence ------------------------------------------------------

scans = st.lists(st.tuples(st.booleans(), st.booleans(), st.booleans(), st.booleans()), max_size=80)


@given(scans)
def test_equivalent_output_true_only_with_both_channels_active(
    steps: list[tuple[bool, bool, bool, bool]],
) -> None:
    block = Equivalent(0.006)
    for activate, a, b, _ in steps:
        out = block(activate, a, b, DT)
        if out:
            assert activate and a and b and block.state == E.ENABLED and not block.error
        if not activate:
            assert block.state == E.IDLE


@given(scans, st.booleans(), st.booleans())
def test_estop_output_needs_the_input_and_a_reset_edge_after_every_demand(
    steps: list[tuple[bool, bool, bool, bool]], start_reset: bool, auto_reset: bool
) -> None:
    block = EmergencyStop()
    previous_reset = False
    for activate, safe_in, reset, _ in steps:
        before = block.state
        out = block(activate, safe_in, start_reset, auto_reset, reset)
        edge = reset and not previous_reset
        previous_reset = reset
        if out:
            assert activate and safe_in and block.state == S.ENABLED and not block.error
            if before in (S.WAIT_FOR_RESET_1, S.STATIC_RESET_1):
                assert edge
            if before == S.WAIT_FOR_RESET_2:
                assert edge or auto_reset
            assert before not in (S.DEMAND, S.START_INHIBIT) or (before == S.DEMAND and auto_reset)


@given(
    st.lists(st.tuples(st.booleans(), st.booleans(), st.booleans()), max_size=80),
    st.booleans(),
    st.booleans(),
)
def test_estop_with_reset_held_true_never_leaves_a_wait_for_reset(
    steps: list[tuple[bool, bool, bool]], start_reset: bool, static: bool
) -> None:
    block = EmergencyStop()
    block.state, block._last_reset = S.WAIT_FOR_RESET_2, True
    for _, safe_in, _ in steps:
        assert not block(True, safe_in, start_reset, False, True)  # Reset held TRUE throughout


@given(
    st.lists(st.tuples(st.booleans(), st.booleans(), st.booleans(), st.booleans()), max_size=80),
    st.booleans(),
    st.booleans(),
    st.booleans(),
)
def test_out_control_output_is_process_control_and_safe_control(
    steps: list[tuple[bool, bool, bool, bool]], start_reset: bool, auto_reset: bool, static: bool
) -> None:
    block = OutControl(static)
    for activate, safe, process, reset in steps:
        if block(activate, safe, process, start_reset, auto_reset, reset):
            assert activate and safe and process and block.state == C.ENABLED


@given(st.lists(st.tuples(st.booleans(), st.booleans(), st.booleans(), st.booleans()), max_size=80))
def test_safety_request_confirms_only_an_acknowledged_request(
    steps: list[tuple[bool, bool, bool, bool]],
) -> None:
    block = SafetyRequest(0.008)
    for activate, op_mode, acknowledge, reset in steps:
        if block(activate, op_mode, acknowledge, True, reset, DT):
            assert activate and acknowledge and not op_mode
