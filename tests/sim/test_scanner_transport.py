"""``simulate --scanner-transport psenscan``: every scanner frame through encode -> decode, same journal."""

from __future__ import annotations

import json
from pathlib import Path

from plc_runtime.config.scenario import load_with_cell
from plc_runtime.io.psenscan.device import PsenscanLoopback
from plc_runtime.journal import JournalWriter
from plc_runtime.scan.clock import VirtualClock
from plc_runtime.sim.runner import simulate, standin_robot
from plc_runtime.wiring import build_scan
from tests.conftest import CONFIGS, DATA


def test_walk_through_journal_is_byte_identical(tmp_path: Path) -> None:
    scenario, cfg = load_with_cell(CONFIGS / "scenarios" / "walk_through.yaml", ["duration_s=18"])
    direct = simulate(scenario, cfg, tmp_path / "direct", robot=standin_robot, write_trace=False)
    routed = simulate(
        scenario,
        cfg,
        tmp_path / "psenscan",
        robot=standin_robot,
        write_trace=False,
        scanner_transport="psenscan",
    )
    data = direct.journal_path.read_bytes()
    assert routed.journal_path.read_bytes() == data
    zones = [json.loads(line)["new"] for line in data.splitlines() if b'"zone_left"' in line]
    assert zones == ["normal", "warning", "danger", "warning", "normal"]


def test_the_routed_scan_really_reads_the_receivers(tmp_path: Path) -> None:
    scenario, cfg = load_with_cell(DATA / "fast_walk.yaml", ["duration_s=4"])
    clock = VirtualClock()
    journal = JournalWriter(tmp_path / "j.jsonl", threaded=False, fsync=False)
    scan = build_scan(
        cfg, scenario, clock=clock, journal=journal, stall=clock.advance, scanner_transport="psenscan"
    )
    scan.executor.run(until_t_s=4.0)
    journal.close()
    loopbacks = [s for s in scan.parts.devices.sources if isinstance(s, PsenscanLoopback)]
    assert len(loopbacks) == 2
    # a revolution every 30 ms: at least one datagram each
    assert all(s.datagrams >= 4.0 / s.model.period_s - 2 for s in loopbacks)
    latest = scan.cell.latest_input
    assert latest is not None
    assert [f.frame for f in latest.scanners] == [s.receiver.frame_at(4.0, 4.0).frame for s in loopbacks]
