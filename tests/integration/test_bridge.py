"""``plc-runtime bridge`` end to end on loopback, against the project's own daemon as the controller.

``plc-runtime run configs/cell.yaml --robot`` plays the UR controller (the UR5 client moving the
arm there); the bridge, with a scenario person, regulates its speed slider over RTDE.
"""

from __future__ import annotations

import asyncio
import json
import math
import signal
import subprocess
import sys
from pathlib import Path

import pytest

rtde_receive = pytest.importorskip("rtde_receive")

from plc_runtime.rtde.client import RtdeClient  # noqa: E402
from tests.conftest import CONFIGS, DATA, DaemonProcess, patient_watchdog, poll  # noqa: E402

CELL = str(CONFIGS / "cell.yaml")
# wide margins on a shared 2-core machine (both sides): a latched watchdog would hold the arm
# (and the bridge has no operator Reset)
MARGINS = patient_watchdog(0.5)


def _bridge(host: str, tmp_path: Path, *extra: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [
            sys.executable,
            "-m",
            "plc_runtime.app.cli",
            "bridge",
            CELL,
            "--robot",
            host,
            "--journal",
            str(tmp_path / "bridge.jsonl"),
            *MARGINS,
            *extra,
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=tmp_path,
    )


def _events(path: Path) -> list[dict]:  # type: ignore[type-arg]
    return [json.loads(line) for line in path.read_text().splitlines()]


def test_the_controller_slows_stops_and_recovers_with_the_bridges_person(
    daemon_factory, tmp_path: Path
) -> None:  # type: ignore[no-untyped-def]
    daemon = daemon_factory(CELL, "--robot", *MARGINS)
    receive = rtde_receive.RTDEReceiveInterface(daemon.host)
    bridge = _bridge(daemon.host, tmp_path, "--scenario", str(DATA / "fast_walk.yaml"), "--duration", "14")
    try:

        def speed() -> float:
            return math.hypot(*receive.getActualTCPSpeed()[:3])

        poll(lambda: receive.getTargetSpeedFraction() == 1.0, 15.0, what="the bridge's first write (1.0)")
        poll(lambda: speed() > 0.05, 30.0, what="the arm moving at full slider")
        poll(
            lambda: abs(receive.getTargetSpeedFraction() - 0.5) < 1e-9, 15.0, what="warning field: slider 0.5"
        )
        poll(
            lambda: receive.getTargetSpeedFraction() <= 0.01,
            15.0,
            what="protective field: slider at the floor",
        )
        poll(lambda: speed() <= 0.015, 3.0, what="the arm crawling at 1 %")
        poll(lambda: receive.getTargetSpeedFraction() == 1.0, 15.0, what="cleared: slider back to 1.0")
        poll(lambda: speed() > 0.05, 15.0, what="the arm at speed again")
        assert bridge.wait(timeout=30) == 0, bridge.stderr.read() if bridge.stderr else ""
    finally:
        if bridge.poll() is None:
            bridge.kill()
        bridge.communicate()
        receive.disconnect()
    events = _events(tmp_path / "bridge.jsonl")
    zones = [e["new"] for e in events if e.get("what") == "zone_left"]
    assert zones == ["normal", "warning", "danger", "warning", "normal"]
    assert not [e for e in events if e.get("what", "").startswith("fault:")]


def test_a_slider_held_by_another_client_is_in_use_and_exit_1(daemon_factory, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    daemon = daemon_factory(CELL, *MARGINS)

    async def hold_and_try() -> tuple[int, str]:
        owner = RtdeClient(daemon.host)
        await owner.connect()
        await owner.negotiate()
        await owner.setup_inputs(["speed_slider_mask", "speed_slider_fraction"])
        try:
            bridge = _bridge(daemon.host, tmp_path, "--duration", "10")
            loop = asyncio.get_running_loop()
            _, err = await loop.run_in_executor(None, lambda: bridge.communicate(timeout=30))
            return bridge.returncode, err
        finally:
            await owner.close()

    code, err = asyncio.run(hold_and_try())
    assert code == 1
    assert "IN_USE" in err and "speed_slider_mask" in err and "speed_slider_fraction" in err
    assert "never takes it over" in err


def test_link_loss_reconnects_and_writes_the_slider_again(tmp_path: Path) -> None:
    (tmp_path / "a").mkdir()
    first = DaemonProcess(tmp_path / "a", CELL, *MARGINS)
    host = first.host
    bridge = _bridge(host, tmp_path, "--duration", "40")
    second = None
    try:
        journal = tmp_path / "bridge.jsonl"
        poll(lambda: journal.exists() and journal.stat().st_size > 0, 15.0, what="the bridge's journal")
        receive = rtde_receive.RTDEReceiveInterface(host)
        poll(lambda: receive.getTargetSpeedFraction() == 1.0, 15.0, what="the first slider write")
        receive.disconnect()
        first.stop()
        poll(
            lambda: any(e.get("state") == "lost" for e in _events(journal) if e["event"] == "link"),
            15.0,
            what="the link loss journalled",
        )
        (tmp_path / "b").mkdir()
        second = DaemonProcess(tmp_path / "b", CELL, *MARGINS, host=host)
        poll(
            lambda: any(e.get("state") == "up" for e in _events(journal) if e["event"] == "link"),
            20.0,
            what="the reconnect journalled",
        )
        receive = rtde_receive.RTDEReceiveInterface(host)
        # the new controller starts at 1.0 too: the bridge's write is seen as its refresh keeping it
        poll(lambda: receive.getTargetSpeedFraction() == 1.0, 15.0, what="the slider written again")
        receive.disconnect()
        bridge.send_signal(signal.SIGTERM)
        out, err = bridge.communicate(timeout=20)
        assert bridge.returncode == 0, err
    finally:
        if bridge.poll() is None:
            bridge.kill()
            bridge.communicate()
        for daemon in (first, second):
            if daemon is not None and daemon.proc.poll() is None:
                daemon.proc.kill()
                daemon.proc.communicate()
    assert "1 reconnects" in out
    assert "LINK DOWN, reconnecting (robot in both quadrants)" in out  # the status line said so
