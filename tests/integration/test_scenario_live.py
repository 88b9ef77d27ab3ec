"""``plc-runtime run CELL --scenario S``: the scenario's person and fault plan live, watched by ur_rtde."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

rtde_receive = pytest.importorskip("rtde_receive")

from tests.conftest import CONFIGS, poll  # noqa: E402

REDUCED, SAFEGUARD_STOP, PROTECTIVE_STOP = 2, 5, 3

# The operator waits in the left warning field; a stuck OSSD channel is a demand at once and a
# latched discrepancy fault soon after; the operator walks through the protective field (both
# channels inactive: PLCopen SF_Equivalent may leave its error), Reset; then a long scan.
SCENARIO = """
name: live_faults
duration_s: 12
seed: 2
persons:
  - name: operator
    waypoints:
      - {x_m: 4.6, y_m: 0.22, dwell_s: 1.0}
      - {x_m: 3.6, y_m: 0.22, speed_mps: 1.0, dwell_s: 3.2}
      - {x_m: 2.6, y_m: 0.22, speed_mps: 1.0}
      - {x_m: 3.6, y_m: 0.22, speed_mps: 1.0}
faults:
  - {kind: ossd_stuck_low, start_s: 3.0, duration_s: 1.5, device: scanner_left, channel: a}
  - {kind: reset_edge, start_s: 7.5}
  - {kind: scan_overrun, start_s: 9.0, overrun_s: 0.5}
"""


def test_a_scenario_runs_live_with_its_faults_journalled_and_seen_over_rtde(
    daemon_factory, tmp_path: Path
) -> None:  # type: ignore[no-untyped-def]
    scenario = tmp_path / "live.yaml"
    scenario.write_text(SCENARIO)
    # a watchdog of 0.25 s: a shared machine may stall a scan for tens of ms; the injected overrun is 0.5 s
    daemon = daemon_factory(
        str(CONFIGS / "cell.yaml"), "--scenario", str(scenario), "--set", "scan.watchdog_s=0.25"
    )
    receive = rtde_receive.RTDEReceiveInterface(daemon.host)
    seen: list[tuple[float, int]] = []

    def reached(scaling: float, mode: int, after_s: float = 0.0) -> bool:
        state = (receive.getSpeedScaling(), receive.getSafetyMode())
        if not seen or seen[-1] != state:
            seen.append(state)
        # RTDE timestamp = 42 s + the scan time: a stall of the shared machine's scan thread also
        # shows PROTECTIVE_STOP for a moment (scan_stalled); the injected overrun comes at 6.5 s
        return state == (scaling, mode) and receive.getTimestamp() >= 42.0 + after_s

    try:
        for scaling, mode, after_s, what in (
            (0.5, REDUCED, 0.0, "warning field: 0.5 / REDUCED"),
            (0.0, SAFEGUARD_STOP, 3.0, "stuck OSSD channel: a demand, 0 / SAFEGUARD_STOP"),
            (0.0, PROTECTIVE_STOP, 3.0, "discrepancy: a latched fault, 0 / PROTECTIVE_STOP"),
            (0.5, REDUCED, 7.5, "field walked through, Reset: REDUCED again"),
            (0.0, PROTECTIVE_STOP, 9.0, "overrun: the watchdog's latched stop"),
        ):
            def at(s: float = scaling, m: int = mode, a: float = after_s) -> bool:
                return reached(s, m, a)

            poll(at, 10.0, what=f"{what} (seen so far: {seen})")
    finally:
        receive.disconnect()
    poll(lambda: daemon.proc.poll() is not None, 20.0, what="the daemon ends with the scenario")
    code, _, err = daemon.stop()
    assert code == 0, err
    events = [json.loads(line) for line in daemon.journal.read_text().splitlines()]
    faults = [e for e in events if e["event"] == "fault"]
    injected = [(e["kind"], e["phase"]) for e in faults if e.get("device") != "rtde"]
    # the injected overrun stalls the scan: the RTDE side's fallback shows as start / end pairs
    stalls = [e["phase"] for e in events if e["event"] == "fault" and e["kind"] == "scan_stalled"]
    assert stalls == ["start", "end"] * (len(stalls) // 2)
    assert injected == [
        ("ossd_stuck_low", "start"),
        ("ossd_stuck_low", "end"),
        ("reset_edge", "start"),
        ("reset_edge", "end"),
        ("scan_overrun", "start"),
        ("scan_overrun", "end"),
    ]
    watchdog = next(e for e in events if e["event"] == "transition" and e["what"] == "fault:watchdog")
    overrun = next(e for e in events if e["event"] == "fault" and e["kind"] == "scan_overrun")
    assert watchdog["scan"] == overrun["scan"]  # the injected overrun and its detection in one scan
