"""Every fault kind of configs/scenarios/fault_catalogue.yaml, through the cell program.

One simulation of the catalogue (module fixture), then per kind: the journal names the injected
fault at the scans where it starts and ends, and the program reacts as the table agreed with
the safety-logic issue says (docs/scenarios.md, the fault plan table), within its bound.
"""

from __future__ import annotations

import csv
import itertools
import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from plc_runtime.config.cell import CellConfig
from plc_runtime.config.faults import FAULT_KINDS, FaultPlan, FaultWindow
from plc_runtime.config.scenario import ScenarioConfig, load_with_cell
from plc_runtime.sim.runner import simulate
from tests.conftest import CONFIGS

CATALOGUE = CONFIGS / "scenarios" / "fault_catalogue.yaml"
CAMERA_STALE_BOUND_S = 1.0  # the table gives the camera's max age no number; our outer bound


@dataclass
class Run:
    scenario: ScenarioConfig
    cfg: CellConfig
    plan: FaultPlan
    journal: list[dict[str, Any]]
    rows: list[dict[str, str]]
    times: list[float]

    @property
    def period_s(self) -> float:
        return self.cfg.scan.period_s

    def index_at(self, t_s: float) -> int:
        """The first scan at or after ``t_s``."""
        import bisect

        return bisect.bisect_left(self.times, t_s - 1e-9)

    def rows_between(self, t0: float, t1: float) -> list[dict[str, str]]:
        return self.rows[self.index_at(t0) : self.index_at(t1)]

    def detected(self, name: str, after_s: float) -> float | None:
        for e in self.journal:
            if (
                e["event"] == "transition"
                and e["what"] == f"fault:{name}"
                and e["new"] == "active"
                and e["t_s"] >= after_s - 1e-9
            ):
                return float(e["t_s"])
        return None

    def next_reset(self, after_s: float) -> FaultWindow:
        return min(
            (w for w in self.plan.of_kind("reset_edge") if w.start_s > after_s), key=lambda w: w.start_s
        )


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> Run:
    scenario, cfg = load_with_cell(CATALOGUE)
    out = tmp_path_factory.mktemp("catalogue")
    simulate(scenario, cfg, out)
    journal = [json.loads(line) for line in (out / "journal.jsonl").read_text().splitlines()]
    with (out / "trace.csv").open() as f:
        rows = list(csv.DictReader(f))
    return Run(scenario, cfg, FaultPlan(scenario.faults), journal, rows, [float(r["t_s"]) for r in rows])


def windows(run: Run, kind: str) -> list[FaultWindow]:
    found = run.plan.of_kind(kind)
    assert found, f"fault_catalogue has no {kind} entry"
    return found


def stopped(row: dict[str, str]) -> bool:
    return float(row["safe_fraction"]) == 0.0 and row["stop"] == "1"


@pytest.mark.parametrize("kind", FAULT_KINDS)
def test_the_journal_names_each_injected_fault_where_it_starts_and_ends(run: Run, kind: str) -> None:
    for w in windows(run, kind):
        events = [
            e
            for e in run.journal
            if e["event"] == "fault" and e["kind"] == kind and e["t_s"] >= w.start_s - 1e-9
        ]
        start, end = events[0], events[1]
        assert (start["phase"], end["phase"]) == ("start", "end")
        assert list(start)[:6] == ["scan", "t_s", "event", "kind", "phase", "device"]
        assert start["device"] == w.config.target
        assert start["scan"] == run.index_at(w.start_s)
        if kind == "scan_overrun":
            assert end["scan"] == start["scan"] + 1  # it ends with its one long scan
        else:
            assert end["scan"] == run.index_at(w.end_s)
        # the injected fault comes before what the program made of it in that scan
        same_scan = [e for e in run.journal if e["scan"] == start["scan"]]
        assert same_scan.index(start) == min(i for i, e in enumerate(same_scan) if e["event"] == "fault")
        assert kind in run.rows[start["scan"]]["injected"]


@dataclass(frozen=True)
class Latched:
    """A fault the program must latch: its name, and its bound after the injection starts."""

    fault: str
    bound_s: Callable[[Run, FaultWindow], float]


def safety_bound(key: str) -> Callable[[Run, FaultWindow], float]:
    return lambda run, w: float(getattr(run.cfg.safety, key))


def switch_over_bound(run: Run, w: FaultWindow) -> float:
    return next(s.switch_over_delay_s for s in run.cfg.scanners if s.name == w.config.device)


LATCHED = {
    "ossd_stuck_low": Latched("discrepancy", safety_bound("discrepancy_s")),
    "ossd_stuck_high": Latched("test_pulse_missing", safety_bound("test_pulse_timeout_s")),
    "discrepancy": Latched("discrepancy", safety_bound("discrepancy_s")),
    "test_pulse_missing": Latched("test_pulse_missing", safety_bound("test_pulse_timeout_s")),
    "scanner_frozen": Latched("scanner_stale", safety_bound("max_frame_age_s")),
    "scanner_dropout": Latched("scanner_stale", safety_bound("max_frame_age_s")),
    "field_set_wrong": Latched("field_set_mismatch", switch_over_bound),
    "robot_link_loss": Latched("robot_link_lost", safety_bound("robot_link_timeout_s")),
    "scan_overrun": Latched("watchdog", lambda run, w: 0.0),
    "estop": Latched("estop", lambda run, w: 0.0),
}


def check_latched(run: Run, w: FaultWindow, expected: Latched) -> float:
    """Detected within the bound, stopped from then until the Reset after the cause is gone, then clear."""
    bound = expected.bound_s(run, w)
    if w.kind != "scan_overrun":
        assert w.end_s - w.start_s > bound, f"the catalogue's {w.kind} must outlast its bound {bound} s"
    detected = run.detected(expected.fault, w.start_s)
    assert detected is not None, f"{w.kind}: fault:{expected.fault} never became active"
    assert detected <= w.start_s + bound + run.period_s + 1e-9, f"{w.kind}: detected at {detected}"
    reset = run.next_reset(max(w.end_s, detected))
    assert all(stopped(r) for r in run.rows_between(detected, reset.start_s)), f"{w.kind}: not latched"
    after = run.rows[run.index_at(reset.start_s) + 2]
    assert expected.fault not in after["faults"].split("+"), f"{w.kind}: the Reset edge did not clear it"
    return detected


@pytest.mark.parametrize("kind", sorted(LATCHED))
def test_a_latched_fault_stops_within_its_bound_until_a_reset_edge(run: Run, kind: str) -> None:
    for w in windows(run, kind):
        check_latched(run, w, LATCHED[kind])


def test_ossd_stuck_low_is_a_demand_at_once(run: Run) -> None:
    for w in windows(run, "ossd_stuck_low"):
        quadrant = next(s.quadrant for s in run.cfg.scanners if s.name == w.config.device)
        row = run.rows[run.index_at(w.start_s)]
        assert row[f"zone_{quadrant}"] == "danger" and stopped(row)


def test_estop_is_a_category_1_emergency_stop_at_once(run: Run) -> None:
    for w in windows(run, "estop"):
        row = run.rows[run.index_at(w.start_s)]
        assert stopped(row) and row["stop_category"] == "1" and row["safety_mode"] == "ROBOT_EMERGENCY_STOP"
        released = run.rows[run.index_at(w.end_s + 0.1)]
        assert stopped(released)  # released is not enough: it waits for the Reset edge


@pytest.mark.parametrize("kind", ["camera_dropout", "camera_frozen", "camera_nan", "camera_latency"])
def test_a_camera_fault_caps_the_fraction_while_stale_and_latches_nothing(run: Run, kind: str) -> None:
    cap = 0.0 if run.cfg.camera.stale_action == "stop" else run.cfg.speeds.warning_fraction
    for w in windows(run, kind):
        assert (
            float(run.rows[run.index_at(w.start_s) - 1]["safe_fraction"]) == 1.0
        )  # valid frames put no bound
        assert w.end_s - w.start_s > CAMERA_STALE_BOUND_S
        during = run.rows_between(w.start_s + CAMERA_STALE_BOUND_S, w.end_s)
        assert all(float(r["safe_fraction"]) <= cap for r in during)
        recovered = run.rows[run.index_at(w.end_s + CAMERA_STALE_BOUND_S)]
        assert float(recovered["safe_fraction"]) == 1.0 and recovered["faults"] == ""


def test_a_static_reset_never_resets_a_latched_fault(run: Run) -> None:
    (hold,) = windows(run, "reset_static")
    (link,) = [w for w in windows(run, "robot_link_loss") if hold.start_s < w.start_s < hold.end_s]
    detected = check_latched(run, link, LATCHED["robot_link_loss"])
    assert all(
        stopped(r) for r in run.rows_between(detected, hold.end_s)
    )  # the link came back; Reset held TRUE
    flagged = run.detected("reset_static", hold.start_s)
    assert flagged is not None and flagged < hold.end_s


def test_a_reset_edge_clears_latched_faults_whose_cause_is_gone(run: Run) -> None:
    for w in windows(run, "reset_edge"):
        before = run.rows[run.index_at(w.start_s) - 1]
        after = run.rows[run.index_at(w.start_s) + 2]
        if before["faults"]:
            assert after["faults"] == "", f"Reset at {w.start_s} s left {after['faults']}"
        normal = run.rows[run.index_at(w.start_s + 0.5)]
        assert normal["safety_mode"] == "NORMAL" and float(normal["safe_fraction"]) == 1.0


def test_the_catalogue_holds_every_kind_spaced_out(run: Run) -> None:
    kinds = {w.kind for w in run.plan.windows}
    assert kinds == set(FAULT_KINDS)
    starts = sorted(w.start_s for w in run.plan.windows if w.kind != "reset_edge")
    assert all(
        b - a >= 1.0
        for a, b in itertools.pairwise(starts)
        if b not in {w.start_s for w in run.plan.of_kind("robot_link_loss")}
    )  # the link loss sits in the static Reset
    assert Path(run.scenario.source).name == "fault_catalogue.yaml"
