"""``plc-runtime stop`` and ``plc-runtime reset`` end to end: the daemon as a child process, the real
ur_rtde client reading what the program commands, our RTDE client standing in for the robot client."""

from __future__ import annotations

import asyncio
import json
import subprocess
import sys

import pytest

rtde_receive = pytest.importorskip("rtde_receive")

from plc_runtime.image import FAULT_BITS  # noqa: E402
from plc_runtime.rtde import registers  # noqa: E402
from plc_runtime.rtde.client import RtdeClient  # noqa: E402
from tests.conftest import CONFIGS, poll, role_claim  # noqa: E402

NORMAL, PROTECTIVE_STOP, SAFEGUARD_STOP = 1, 3, 5


def command(host: str, *args: str) -> str:
    result = subprocess.run(
        [sys.executable, "-m", "plc_runtime.app.cli", *args, "--host", host],
        capture_output=True,
        text=True,
        timeout=20,
    )
    assert result.returncode == 0, result.stderr
    return result.stdout


def state(receive) -> tuple[float, int, int, int]:  # type: ignore[no-untyped-def]
    """(speed_scaling, safety_mode, stop category, fault bits) as a UR client reads them."""
    return (
        receive.getSpeedScaling(),
        receive.getSafetyMode(),
        receive.getOutputIntRegister(38),
        receive.getOutputIntRegister(39),
    )


async def write_robot_status(host: str, bits: int) -> None:
    """What the robot client does: write input int register 26 (bit 0 = Lyapunov violation)."""
    client = RtdeClient(host, role_claim=role_claim(host, "robot"))
    await client.connect()
    try:
        await client.negotiate()
        recipe = await client.setup_inputs([registers.IN_ROBOT_STATUS])
        await client.send(recipe, [bits])
        await asyncio.sleep(0.05)
    finally:
        await client.close()


def test_stop_is_a_category_2_stop_until_released(daemon_factory) -> None:  # type: ignore[no-untyped-def]
    daemon = daemon_factory(str(CONFIGS / "cell.yaml"))
    receive = rtde_receive.RTDEReceiveInterface(daemon.host, -1.0, [], False, True)
    try:
        poll(lambda: state(receive) == (1.0, NORMAL, -1, 0), 5.0, what="running")
        assert "input_bit_register_65" in command(daemon.host, "stop")
        poll(lambda: state(receive) == (0.0, SAFEGUARD_STOP, 2, 0), 5.0, what="category 2 stop")
        assert receive.getOutputIntRegister(41) == 0  # no block failed: it is a stop, not a fault
        command(daemon.host, "stop", "--release")
        poll(lambda: state(receive) == (1.0, NORMAL, -1, 0), 5.0, what="running again")
    finally:
        receive.disconnect()
    daemon.stop()
    events = [json.loads(line) for line in daemon.journal.read_text().splitlines()]
    modes = [
        (e["new"], e["cause"]) for e in events if e["event"] == "transition" and e["what"] == "safety_mode"
    ]
    assert ("SAFEGUARD_STOP", "stop_request") in modes and modes[-1][0] == "NORMAL"
    commands = [e["name"] for e in events if e["event"] == "command"]
    assert commands == ["stop", "stop_release"]


def test_reset_clears_a_latched_fault_only_after_its_cause_is_gone(daemon_factory) -> None:  # type: ignore[no-untyped-def]
    daemon = daemon_factory(str(CONFIGS / "cell.yaml"))
    receive = rtde_receive.RTDEReceiveInterface(daemon.host, -1.0, [], False, True)
    bit = FAULT_BITS["lyapunov_violation"]
    try:
        poll(lambda: state(receive) == (1.0, NORMAL, -1, 0), 5.0, what="running")
        asyncio.run(write_robot_status(daemon.host, 0b01))
        poll(lambda: state(receive) == (0.0, PROTECTIVE_STOP, 1, bit), 5.0, what="latched fault")
        command(daemon.host, "reset")  # the cause is still there: nothing changes
        asyncio.run(write_robot_status(daemon.host, 0b00))
        written = receive.getTimestamp()
        poll(lambda: receive.getTimestamp() > written + 0.1, 3.0, what="packages after the status change")
        assert state(receive) == (0.0, PROTECTIVE_STOP, 1, bit)  # cause gone, still latched
        command(daemon.host, "reset")
        poll(lambda: state(receive) == (1.0, NORMAL, -1, 0), 5.0, what="cleared by the Reset edge")
    finally:
        receive.disconnect()
    daemon.stop()
    events = [json.loads(line) for line in daemon.journal.read_text().splitlines()]
    faults = [(e["old"], e["new"], e["cause"]) for e in events if e.get("what") == "fault:lyapunov_violation"]
    assert faults == [("clear", "active", "robot.lyapunov"), ("active", "clear", "reset")]
    assert [e["name"] for e in events if e["event"] == "command"] == ["reset", "reset"]
