"""Attacks on roles against the running daemon: a stop nobody else withdraws, registers nobody takes.

The daemon runs as a child process on its own loopback address; the attackers are plain RTDE
clients on 127.0.0.1 without a token, as any process of another user on the machine would be.
"""

from __future__ import annotations

import asyncio
import json
import subprocess
import sys
from typing import Any

from plc_runtime.rtde import registers
from plc_runtime.rtde.client import InputsInUse, RtdeClient
from tests.conftest import CONFIGS, patient_watchdog, poll, role_claim

CELL = str(CONFIGS / "cell.yaml")
# the suite may share the 2 cores with other processes: a slow scan must not latch a fault here
TOLERANT = patient_watchdog()


def cli(*args: str, timeout_s: float = 30.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "plc_runtime.app.cli", *args],
        capture_output=True,
        text=True,
        timeout=timeout_s,
    )


async def connected(host: str, claim: str | None = None) -> RtdeClient:
    client = RtdeClient(host, role_claim=claim)
    await client.connect()
    await client.negotiate()
    return client


async def withdraw_attempt(host: str) -> dict[str, Any]:
    """An observer writes bit 65 FALSE (and a marker); return what a reader sees once it landed."""
    attacker = await connected(host)
    reader = await connected(host)
    try:
        recipe = await attacker.setup_inputs([registers.IN_STOP_REQUEST, "input_int_register_30"])
        await reader.setup_outputs(
            [registers.OUT_STOP, "input_int_register_30", "input_bit_register_65"], 125.0
        )
        await reader.start()
        await attacker.send(recipe, [False, 4711])
        async with asyncio.timeout(5.0):
            while True:  # the marker shows the package was applied; read a few cycles after it
                values = await reader.receive(1.0)
                if values["input_int_register_30"] == 4711:
                    for _ in range(10):
                        values = await reader.receive(1.0)
                    return values
    finally:
        await attacker.close()
        await reader.close()


def test_a_second_client_cannot_withdraw_the_operators_stop(daemon_factory) -> None:  # type: ignore[no-untyped-def]
    daemon = daemon_factory(CELL, *TOLERANT)
    assert cli("stop", "--host", daemon.host).returncode == 0
    after = asyncio.run(withdraw_attempt(daemon.host))
    assert after[registers.OUT_STOP] is True and after["input_bit_register_65"] is True
    released = cli("stop", "--release", "--host", daemon.host)
    assert released.returncode == 0, released.stderr

    async def stop_output() -> bool:
        client = await connected(daemon.host)
        try:
            await client.setup_outputs([registers.OUT_STOP], 125.0)
            await client.start()
            for _ in range(50):
                if not (await client.receive(1.0))[registers.OUT_STOP]:
                    return False
            return True
        finally:
            await client.close()

    assert asyncio.run(stop_output()) is False
    daemon.stop()


def test_without_a_role_nobody_takes_the_robot_registers_or_resets(daemon_factory) -> None:  # type: ignore[no-untyped-def]
    daemon = daemon_factory(CELL, *TOLERANT)

    async def attack() -> list[str]:
        attacker = await connected(daemon.host)
        refused = []
        try:
            for names in (
                [registers.IN_HEARTBEAT],
                list(registers.IN_Q),
                [registers.IN_ROBOT_STATUS],
                [registers.IN_RESET],
            ):
                try:
                    await attacker.setup_inputs(names)
                except InputsInUse:
                    refused.append(names[0])
            assert attacker.connected  # refused as a UR refuses: the connection is kept
        finally:
            await attacker.close()
        return refused

    assert asyncio.run(attack()) == [
        registers.IN_HEARTBEAT,
        registers.IN_Q[0],
        registers.IN_ROBOT_STATUS,
        registers.IN_RESET,
    ]
    no_token = cli("reset", "--host", daemon.host, "--token-file", "/nonexistent/tokens")
    assert no_token.returncode == 1 and "no operator token" in no_token.stderr
    assert cli("reset", "--host", daemon.host).returncode == 0  # the real one finds its token
    daemon.stop()
    events = [json.loads(line) for line in daemon.journal.read_text().splitlines()]
    refusals = [(e["lacked"], e["names"][0]) for e in events if e["event"] == "refused"]
    assert refusals == [
        ("robot", registers.IN_HEARTBEAT),
        ("robot", registers.IN_Q[0]),
        ("robot", registers.IN_ROBOT_STATUS),
        ("operator", registers.IN_RESET),
        ("operator", registers.IN_RESET),  # the reset with no token, from the same address
    ]
    assert all(e["peer"].startswith("127.0.0.1:") for e in events if e["event"] == "refused")
    assert [e["name"] for e in events if e["event"] == "command"] == ["reset"]


def test_the_robot_client_exits_4_when_its_registers_are_held(daemon_factory) -> None:  # type: ignore[no-untyped-def]
    daemon = daemon_factory(CELL, *TOLERANT)

    async def hold_and_run_the_robot() -> subprocess.CompletedProcess[str]:
        holder = await connected(daemon.host, role_claim(daemon.host, "robot"))
        try:
            await holder.setup_inputs([registers.IN_HEARTBEAT])
            return await asyncio.to_thread(cli, "robot", CELL, "--host", daemon.host, "--duration", "5")
        finally:
            await holder.close()

    result = asyncio.run(hold_and_run_the_robot())
    assert result.returncode == 4, (result.returncode, result.stdout, result.stderr)
    assert "robot registers held by another client" in result.stderr
    assert "link lost" not in result.stdout
    daemon.stop()


def test_the_token_file_is_written_per_host_and_port_and_removed_at_exit(daemon_factory) -> None:  # type: ignore[no-untyped-def]
    from plc_runtime.rtde import roles

    daemon = daemon_factory(CELL, *TOLERANT)
    path = roles.default_token_path(daemon.host, 30004)
    poll(lambda: path.exists(), 10.0, what="token file")
    assert path.stat().st_mode & 0o777 == 0o600
    daemon.stop()
    assert not path.exists()
