"""The scan in a process of its own: killed under a live daemon, the outputs go safe and stay safe."""

from __future__ import annotations

import asyncio
import json
import os
import re
import signal
import time
from pathlib import Path
from typing import Any

import pytest

from plc_runtime.rtde.client import RtdeClient
from tests.conftest import CONFIGS, DaemonProcess, free_loopback_host, patient_watchdog

rtde_receive = pytest.importorskip("rtde_receive")

NAMES = ["timestamp", "speed_scaling", "safety_mode", "output_bit_register_64"]
PROTECTIVE_STOP = 3
# a loaded 2-core machine must not latch a watchdog stop before the kill (the stall is what is tested)
PATIENT = patient_watchdog()


def _scan_pid(daemon: DaemonProcess) -> int:
    """The scan process's pid, from the line the daemon prints at start."""
    assert daemon.proc.stdout is not None
    deadline = time.monotonic() + 30.0
    while time.monotonic() < deadline:
        line = daemon.proc.stdout.readline()
        found = re.match(r"scan: a process of its own \(pid (\d+)\)", line)
        if found:
            return int(found.group(1))
        assert line, "the daemon ended before it said where its scan runs"
    raise AssertionError("the daemon did not say where its scan runs")


def _safe(values: dict[str, Any]) -> bool:
    return (
        values["speed_scaling"] == 0.0
        and values["output_bit_register_64"] is True
        and values["safety_mode"] == PROTECTIVE_STOP
    )


async def _watch_kill(host: str, pid: int) -> tuple[float, list[dict[str, Any]], list[dict[str, Any]]]:
    """Stream at 500 Hz, SIGKILL the scan process, keep streaming 1 s: (seconds from the kill to the
    first safe package, the packages before it, the packages from it on)."""
    client = RtdeClient(host)
    await client.connect()
    try:
        await client.negotiate()
        await client.setup_outputs(NAMES, 500.0)
        await client.start()
        before = [await client.receive(2.0) for _ in range(50)]
        assert all(v["speed_scaling"] == 1.0 and not v["output_bit_register_64"] for v in before[-10:])
        os.kill(pid, signal.SIGKILL)
        killed_s = time.monotonic()
        unsafe: list[dict[str, Any]] = []
        while True:
            values = await client.receive(1.0)  # the stream never stops: no package within 1 s fails
            if _safe(values):
                reaction_s = time.monotonic() - killed_s
                break
            unsafe.append(values)
            assert time.monotonic() - killed_s < 5.0, "no safe package 5 s after the scan process died"
        after = [values]
        end = time.monotonic() + 1.0
        while time.monotonic() < end:
            after.append(await client.receive(1.0))
        return reaction_s, unsafe, after
    finally:
        await client.close()


def test_killing_the_scan_process_makes_the_outputs_safe_and_the_daemon_exit_failed(tmp_path: Path) -> None:
    host = free_loopback_host()
    daemon = DaemonProcess(tmp_path, str(CONFIGS / "cell_ur5e.yaml"), *PATIENT, host=host)
    try:
        pid = _scan_pid(daemon)
        reaction_s, unsafe, after = asyncio.run(_watch_kill(host, pid))
        # what the first safe package may be preceded by: the last live images (a margin, not a figure)
        assert reaction_s < 1.0, f"the safe state came {reaction_s:.3f} s after the kill"
        assert len(unsafe) < 250
        # from the first safe package on, every package is safe and the stream goes on
        assert all(_safe(v) for v in after) and len(after) > 50
        stamps = [v["timestamp"] for v in after]
        assert stamps == sorted(stamps) and stamps[-1] > stamps[0]
        # an unmodified ur_rtde client that connects now sees the stop too
        receive = rtde_receive.RTDEReceiveInterface(host, 500.0)
        try:
            assert receive.getSpeedScaling() == 0.0 and receive.getSafetyMode() == PROTECTIVE_STOP
        finally:
            receive.disconnect()
        assert daemon.proc.poll() is None, "the daemon keeps serving the safe state until it is stopped"
    finally:
        code, out, _ = daemon.stop()
    assert code == 1, out
    assert "scan process died (killed by SIGKILL)" in out
    events = [json.loads(line) for line in daemon.journal.read_text().splitlines()]
    faults = [(e["kind"], e["phase"]) for e in events if e["event"] == "fault"]
    assert ("scan_process", "start") in faults and ("scan_stalled", "start") in faults
    died = next(e for e in events if e["event"] == "fault" and e["kind"] == "scan_process")
    assert died["cause"] == "killed by SIGKILL"


def test_a_daemon_with_scan_process_false_keeps_the_scan_on_its_main_thread(tmp_path: Path) -> None:
    daemon = DaemonProcess(
        tmp_path, str(CONFIGS / "cell_ur5e.yaml"), "--set", "scan.process=false", "--duration", "1"
    )
    out, _ = daemon.proc.communicate(timeout=30)
    assert daemon.proc.returncode == 0
    assert "scan: on the daemon's main thread (scan.process is false)" in out
    assert re.search(r"^scans \d+ at 2 ms, overruns \d+", out, re.MULTILINE)


def test_a_start_that_fails_before_go_lets_the_scan_process_end_by_itself() -> None:
    # a daemon whose start fails after the first image (a taken HMI port) closes the scan process
    # while it waits for "go": it must end on its own, not sit in its read until it is killed
    from plc_runtime.app.scan_process import ScanProcess
    from plc_runtime.config.load import load_cell
    from plc_runtime.robot.mirror import RobotMirror, controller_constants
    from plc_runtime.rtde.controller import ControllerState

    cfg = load_cell(CONFIGS / "cell.yaml")
    scan = ScanProcess(cfg, None, ControllerState(controller_constants(cfg)), RobotMirror(cfg), None)
    scan.start()
    try:
        scan.wait_first_image(timeout_s=60.0)
    finally:
        scan.close()
    assert scan.ended == "exit code 0"
