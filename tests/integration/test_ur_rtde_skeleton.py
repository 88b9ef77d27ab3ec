"""End to end over real sockets: the daemon as a process, the real ur_rtde client against it."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time

import pytest

rtde_receive = pytest.importorskip("rtde_receive")
rtde_io = pytest.importorskip("rtde_io")

from tests.conftest import CONFIGS, DATA, poll  # noqa: E402

NORMAL, REDUCED, SAFEGUARD_STOP = 1, 2, 5


def test_ur_rtde_sees_speed_scaling_follow_the_person(daemon_factory) -> None:  # type: ignore[no-untyped-def]
    daemon = daemon_factory(str(CONFIGS / "cell.yaml"), "--scenario", str(DATA / "fast_walk.yaml"))
    receive = rtde_receive.RTDEReceiveInterface(daemon.host)
    io = rtde_io.RTDEIOInterface(daemon.host)
    try:
        assert receive.isConnected()
        io.setSpeedSlider(0.3)
        poll(lambda: abs(receive.getTargetSpeedFraction() - 0.3) < 1e-9, 2.0, what="slider 0.3 read back")
        seen: list[tuple[float, int]] = []

        def observe(scaling: float, mode: int) -> bool:
            state = (receive.getSpeedScaling(), receive.getSafetyMode())
            if not seen or seen[-1] != state:
                seen.append(state)
            assert abs(receive.getTargetSpeedFraction() - 0.3) < 1e-9  # the slider never moves the scaling
            return state == (scaling, mode)

        poll(lambda: observe(0.5, REDUCED), 8.0, what="warning: 0.5 / REDUCED")
        poll(lambda: observe(0.0, SAFEGUARD_STOP), 8.0, what="danger: 0.0 / SAFEGUARD_STOP")
        poll(lambda: observe(1.0, NORMAL), 10.0, what="clear again: 1.0 / NORMAL")
        # walking out crosses the warning field again on the way
        assert seen[-4:] == [(0.5, REDUCED), (0.0, SAFEGUARD_STOP), (0.5, REDUCED), (1.0, NORMAL)]
        assert receive.getOutputIntRegister(12) == 0  # lower-range registers exist, unused
        assert receive.isConnected()
    finally:
        io.disconnect()
        receive.disconnect()
    # both gone: the daemon still serves a new client
    again = rtde_receive.RTDEReceiveInterface(daemon.host)
    try:
        first = again.getTimestamp()
        poll(lambda: again.getTimestamp() > first + 0.2, 3.0, what="a new client gets data")
        assert again.getTimestamp() > 40.0
    finally:
        again.disconnect()
    code, out, err = daemon.stop(signal.SIGTERM)
    assert code == 0, err
    assert "scans" in out and "lateness" in out and "transitions" in out
    events = [json.loads(line) for line in daemon.journal.read_text().splitlines()]
    news = [(e["what"], e["new"]) for e in events if e["event"] == "transition"]
    assert ("zone_left", "warning") in news and ("zone_left", "danger") in news
    assert ("safety_mode", "SAFEGUARD_STOP") in news and news[-1] == ("safety_mode", "NORMAL")


def test_sigterm_closes_clients_in_order_and_exits_zero(daemon_factory) -> None:  # type: ignore[no-untyped-def]
    daemon = daemon_factory(str(CONFIGS / "cell_ur5e.yaml"))
    receive = rtde_receive.RTDEReceiveInterface(daemon.host)
    assert receive.isConnected()
    code, _, _ = daemon.stop(signal.SIGTERM)
    assert code == 0
    poll(lambda: not receive.isConnected(), 3.0, what="client sees the close")
    lines = daemon.journal.read_text().splitlines()
    assert json.loads(lines[-1])["what"] == "safety_mode"  # flushed, whole lines only
    assert not any('"scan_stalled"' in line for line in lines)  # shutting down is no stall


def test_reset_command_reaches_the_running_daemon(daemon_factory) -> None:  # type: ignore[no-untyped-def]
    daemon = daemon_factory(str(CONFIGS / "cell.yaml"))
    result = subprocess.run(
        [sys.executable, "-m", "plc_runtime.app.cli", "reset", "--host", daemon.host],
        capture_output=True,
        text=True,
        timeout=20,
    )
    assert result.returncode == 0, result.stderr
    assert "input_bit_register_64" in result.stdout
    time.sleep(0.1)
    daemon.stop()
    events = [json.loads(line) for line in daemon.journal.read_text().splitlines()]
    assert any(e["event"] == "command" and e["name"] == "reset" and e["source"] == "rtde" for e in events)


def test_reset_without_a_daemon_fails_with_a_message() -> None:
    result = subprocess.run(
        [sys.executable, "-m", "plc_runtime.app.cli", "reset", "--host", "127.0.0.1", "--port", "9"],
        capture_output=True,
        text=True,
        timeout=20,
    )
    assert result.returncode == 1
    assert "cannot connect to 127.0.0.1:9" in result.stderr
