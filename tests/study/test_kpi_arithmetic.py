"""The KPI arithmetic on a small hand-checked run, OEE's factors, pooling, and the files' round trip."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from plc_runtime.sim.lockstep import TraceRow
from plc_runtime.study.kpi import (
    Levels,
    Stop,
    aggregate,
    cycle_times,
    mode_spans,
    oee,
    run_kpi,
    speed_levels,
    stops,
)
from plc_runtime.study.recording import ReactionEdge, RunInfo, RunRecord, read_run, write_run
from plc_runtime.study.workflow import WorkflowEvent


def mode(t_s: float, new: str, cause: str) -> dict[str, object]:
    return {"scan": int(t_s / 0.002), "t_s": t_s, "event": "transition", "what": "safety_mode",
            "old": None, "new": new, "cause": cause}  # fmt: skip


def row(t_s: float, zones: tuple[int, int], moving: bool, scaling: float) -> TraceRow:
    return TraceRow(
        t_s=t_s, speed_scaling=scaling, safety_mode=1, stop_category=-1, zones=zones,
        applied_fraction=scaling, tcp_cell_m=(0.5, -0.2, 0.9), tcp_speed_mps=0.3 if moving else 0.0,
        max_joint_speed_rad_s=0.5 if moving else 0.0, standstill=not moving, target_quadrant=1,
        parts_sorted=0, units_done=0, lyapunov_v=1e-3, lyapunov_v_seed=2e-3, violation=False,
        job="wait" if t_s >= 8 else "sort gear",
    )  # fmt: skip


def hand_checked() -> RunRecord:
    """Ten seconds, rows one second apart (so every sum below is done by hand):

    - safety mode: NORMAL 0-2, REDUCED 2-4, SAFEGUARD_STOP 4-5 then PROTECTIVE_STOP 5-6 (one stop),
      NORMAL 6-8, SAFEGUARD_STOP 8-9, REDUCED 9-10: full 4 s, reduced 3 s, stopped 3 s, 2 stops;
    - units done at 4 s (good) and 9 s (a reject): CT 4 s and 5 s;
    - a person in the workspace (a zone not normal) in the rows at 2..7 s (6 s), the robot moving
      in those at 2, 3 and 6 s: FR = 3 / 6;
    - three edges: one whose new speed (0.5) the row at 2 s carries (1.5 ms + 0 ms); one zone-only
      reaction (right quadrant to warning) that the row at 7 s carries (2 ms + 498 ms); one whose
      speed (0.3) no row carries (not counted).
    """
    info = RunInfo("proposed", 5, 2, 10.0, 3.0, 0.062, 1.0, 0.002, False, "operator")
    journal = [
        mode(0.0, "NORMAL", "start"),
        mode(2.0, "REDUCED", "scanner_left.warning_field"),
        mode(4.0, "SAFEGUARD_STOP", "scanner_left.protective_field"),
        mode(5.0, "PROTECTIVE_STOP", "discrepancy"),
        mode(6.0, "NORMAL", "clear"),
        mode(8.0, "SAFEGUARD_STOP", "camera.separation"),
        mode(9.0, "REDUCED", "camera.k_s"),
        {"scan": 2000, "t_s": 4.0, "event": "transition", "what": "zone_left", "old": "warning",
         "new": "danger", "cause": "scanner_left.protective_field"},
    ]  # fmt: skip
    events = [
        WorkflowEvent(1000, 2.0, "kit_ready", "left", 1),
        WorkflowEvent(2000, 4.0, "unit_done", "left", 1, "operator", True),
        WorkflowEvent(4500, 9.0, "unit_done", "right", 2, "operator", False),
    ]
    person = {2, 3, 4, 5, 6, 7}
    moving = {0, 1, 2, 3, 6, 8}
    scaling = {0: 1.0, 1: 1.0, 2: 0.5, 3: 0.5}
    rows = [
        row(float(t), (int(t in person), int(t == 7)), t in moving, scaling.get(t, 0.7)) for t in range(10)
    ]
    edges = [
        ReactionEdge(1.9985, 2.0, "scanner_left", 0, "warning", True, 1.0, 0.5, 1),
        ReactionEdge(6.5, 6.502, "scanner_right", 1, "warning", True, 0.7, 0.7, 1),
        ReactionEdge(8.2, 8.204, "scanner_left", 0, "protective", True, 0.7, 0.3, 2),
    ]
    return RunRecord(info, events, journal, rows, [(math.nan, math.nan)] * len(rows), edges)


def test_kpis_of_the_hand_checked_run() -> None:
    kpi = run_kpi(hand_checked())
    assert kpi.cycle_times_s == (4.0, 5.0)
    assert kpi.units_done == 2 and kpi.good == 1 and kpi.complete
    assert kpi.levels == Levels(4.0, 3.0, 3.0)
    assert kpi.stops == (
        Stop(4.0, 2.0, "scanner_left.protective_field"),
        Stop(8.0, 1.0, "camera.separation"),
    )
    # availability loses the latched fault only (PROTECTIVE_STOP 5-6 s); the zone stops are minor stops
    assert kpi.breakdown_s == pytest.approx(1.0)
    assert kpi.oee.availability == pytest.approx(0.9)
    assert kpi.oee.performance == pytest.approx(3.0 * 2 / 9.0)
    assert kpi.oee.quality == pytest.approx(0.5)
    assert kpi.oee.oee == pytest.approx(0.3)
    assert kpi.fr == pytest.approx(0.5)
    assert [(r.input_ms, r.rtde_ms) for r in kpi.reactions] == [
        pytest.approx((1.5, 0.0)),
        pytest.approx((2.0, 498.0)),
    ]
    assert kpi.rt_sensor_ms == pytest.approx(62.0)
    assert kpi.robot_wait_s == pytest.approx(2.0)  # the rows at 8 and 9 s


def test_a_mode_of_one_run_is_that_run() -> None:
    kpi = run_kpi(hand_checked())
    pooled = aggregate([kpi])
    assert pooled.ct_mean_s == pytest.approx(4.5)
    assert pooled.ct_std_s == pytest.approx(math.sqrt(0.5))  # sample standard deviation of 4 and 5
    assert pooled.oee.oee == pytest.approx(kpi.oee.oee)
    assert pooled.fr == pytest.approx(kpi.fr)
    assert pooled.rt_controller_ms == pytest.approx((1.5 + 500.0) / 2)
    assert pooled.stops == 2
    assert pooled.stops_by_cause == {
        "camera.separation": (1.0, pytest.approx(1.0)),
        "scanner_left.protective_field": (1.0, pytest.approx(2.0)),
    }


def test_the_run_files_give_back_the_same_kpis(tmp_path: Path) -> None:
    record = hand_checked()
    (tmp_path / "journal.jsonl").write_text("".join(json.dumps(line) + "\n" for line in record.journal))
    write_run(tmp_path, record)
    assert run_kpi(read_run(tmp_path)) == run_kpi(record)


def test_the_mode_spans_are_clipped_to_the_run() -> None:
    spans = mode_spans(hand_checked().journal, end_s=5.0)
    assert spans[-1].end_s == 5.0 and sum(s.end_s - s.start_s for s in spans) == pytest.approx(5.0)
    assert speed_levels(spans) == Levels(2.0, 2.0, 1.0)
    assert stops(spans) == [Stop(4.0, 1.0, "scanner_left.protective_field")]


def test_cycle_times_are_start_to_start_from_the_task_start() -> None:
    assert cycle_times([30.0, 70.0, 100.0]) == [30.0, 40.0, 30.0]
    assert cycle_times([]) == []


@settings(max_examples=200, deadline=None)
@given(
    st.floats(1.0, 1e4),
    st.floats(0.0, 0.999),
    st.floats(0.1, 200.0),
    st.integers(1, 50),
    st.data(),
)
def test_oee_factors_multiply_to_oee(
    planned: float, stopped_share: float, ideal: float, units: int, data: st.DataObject
) -> None:
    good = data.draw(st.integers(0, units))
    result = oee(planned, planned * stopped_share, ideal, units, good)
    assert result.oee == pytest.approx(result.availability * result.performance * result.quality)
    assert 0.0 <= result.availability <= 1.0 and 0.0 <= result.quality <= 1.0
    # availability x performance is the ideal work over the planned time, whatever the stops
    assert result.availability * result.performance == pytest.approx(ideal * units / planned)


@settings(max_examples=50, deadline=None)
@given(st.lists(st.tuples(st.floats(0.0, 5.0), st.floats(0.0, 1.0)), min_size=1, max_size=4))
def test_pooled_oee_factors_multiply_to_the_pooled_oee(changes: list[tuple[float, float]]) -> None:
    runs = []
    for stretch, share in changes:
        record = hand_checked()
        record.info = dataclasses.replace(
            record.info, end_s=10.0 + stretch, ideal_ct_s=record.info.ideal_ct_s * (0.5 + share)
        )
        runs.append(run_kpi(record))
    pooled = aggregate(runs)
    assert pooled.oee.oee == pytest.approx(
        pooled.oee.availability * pooled.oee.performance * pooled.oee.quality
    )
    assert pooled.runs == len(runs) and pooled.units_done_mean == 2
