"""Bad datagrams of a network scanner: counted, journalled at most once a second, never a crash."""

from __future__ import annotations

import json
from pathlib import Path

from plc_runtime.config.load import load_cell
from plc_runtime.journal import JournalWriter
from plc_runtime.scan.clock import VirtualClock
from plc_runtime.scan.cycle import ScanObserver
from plc_runtime.wiring import ScanParts, build_scan
from tests.conftest import CONFIGS


class Flood(ScanObserver):
    """Ten undecodable datagrams before every scan, as a broken network might deliver them."""

    def __init__(self, parts: ScanParts):
        self.receiver = parts.devices.receivers()[0]

    def before_scan(self, scan: int, t_ns: int) -> None:
        for n in range(10):
            self.receiver.receive(bytes([n]) * (n + 3), t_ns / 1e9)


def test_a_flood_of_bad_datagrams_is_journalled_at_a_bounded_rate(tmp_path: Path) -> None:
    cfg = load_cell(CONFIGS / "cell.yaml", ["scanners.0.type=psenscan", "scanners.0.psenscan.ip=127.0.16.40"])
    clock = VirtualClock()
    journal = JournalWriter(tmp_path / "journal.jsonl", threaded=False, fsync=False)
    scan = build_scan(
        cfg, None, clock=clock, journal=journal, stall=clock.advance, observers=lambda parts: [Flood(parts)]
    )
    scan.executor.run(until_t_s=3.0)
    journal.close()
    events = [json.loads(line) for line in journal.path.read_text().splitlines()]
    device = [e for e in events if e["event"] == "device"]
    assert 3 <= len(device) <= 4  # t = 0, 1, 2 (and maybe 3) s, out of 15000 bad datagrams
    assert all(e["device"] == "scanner_left" and e["problem"] == "malformed" for e in device)
    assert sum(e["count"] for e in device) <= 1500 * 10 and device[0]["count"] == 10
    assert list(device[0]) == ["scan", "t_s", "event", "device", "problem", "count", "detail"]
    # nothing good arrived: the scanner is stale, the fault latched, the scan kept running
    assert scan.executor.stats.scans == 1500
    assert "scanner_stale" in scan.cell.latest.active_faults  # type: ignore[union-attr]
    zones = [e for e in events if e.get("what") == "zone_left"]
    assert zones[0]["cause"] == "scanner_left.stale"
