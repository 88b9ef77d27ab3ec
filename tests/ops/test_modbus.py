"""Modbus TCP with pymodbus's own client against a live daemon: the map of docs/registers.md, the zone
change when a scenario person walks in, the PSS 4000-style block pilz_robots reads, writes refused."""

from __future__ import annotations

import asyncio
from pathlib import Path

import pytest

from tests.conftest import CONFIGS, DATA, DaemonProcess, free_loopback_host, wait_for_port
from tests.ops.support import PATIENT, free_port

pymodbus_client = pytest.importorskip("pymodbus.client")

from plc_runtime.image import SafetyMode  # noqa: E402
from plc_runtime.ops.modbus_map import DISCRETE_INPUTS, INPUT_REGISTERS  # noqa: E402

IR = {entry.name: entry.address for entry in INPUT_REGISTERS}
DI = {entry.name: entry.address for entry in DISCRETE_INPUTS}


async def test_modbus_map_follows_the_scan_and_refuses_writes(tmp_path: Path) -> None:
    host = free_loopback_host()
    port = free_port(host)
    daemon = DaemonProcess(
        tmp_path, str(CONFIGS / "cell.yaml"), "--scenario", str(DATA / "fast_walk.yaml"), *PATIENT,
        "--modbus", f"{host}:{port}", host=host,
    )  # fmt: skip
    client = pymodbus_client.AsyncModbusTcpClient(host, port=port, timeout=2)
    try:
        wait_for_port(host, port)
        assert await client.connect()

        async def registers() -> list[int]:
            reply = await client.read_input_registers(0, count=len(INPUT_REGISTERS))
            assert not reply.isError(), reply
            return list(reply.registers)

        for _ in range(200):  # the program comes up running once its blocks are ready
            first = await registers()
            if first[IR["safe_fraction"]] == 10_000:
                break
            await asyncio.sleep(0.01)
        assert first[IR["zone_left"]] == 0 and first[IR["safe_fraction"]] == 10_000, first
        assert first[IR["safety_mode"]] == SafetyMode.NORMAL and first[IR["stop_category"]] == 0xFFFF
        bits = (await client.read_discrete_inputs(0, count=len(DISCRETE_INPUTS))).bits
        assert bits[DI["left_normal"]] and bits[DI["robot_enable"]] and not bits[DI["stop"]]
        assert bits[DI["estop_closed"]] and bits[DI["scanner_0_protective_free"]]
        # pilz_robots' PSS 4000 read spec: holding registers 970 (mode), 973, 974 (STO), 977 (version)
        pss = (await client.read_holding_registers(970, count=8)).registers
        assert (pss[0], pss[3], pss[4], pss[7]) == (3, 0, 1, 2)
        assert (await client.read_input_registers(970, count=8)).registers == pss

        seen: list[tuple[int, int, int, int]] = []

        async def danger() -> bool:
            values = await registers()
            seen.append(
                (
                    values[IR["zone_left"]],
                    values[IR["safe_fraction"]],
                    values[IR["stop"]],
                    values[IR["fault_bits_low"]],
                )
            )
            return seen[-1][0] == 2

        loop = asyncio.get_running_loop()
        deadline_s = loop.time() + 30.0
        while not await danger():
            assert loop.time() < deadline_s, f"left danger not seen within 30 s: {seen[-5:]}"
            await asyncio.sleep(0.005)
        # warning on the way in: reduced speed (a fault latched by a loaded machine's watchdog stops instead)
        warning = [(fraction, stop, faults) for zone, fraction, stop, faults in seen if zone == 1]
        assert warning, seen[-50:]
        assert all(
            (0 < f < 10_000 and not s) if not faults else (f == 0 and s) for f, s, faults in warning
        ), warning
        assert seen[-1][1] == 0 and seen[-1][2] == 1
        bits = (await client.read_discrete_inputs(0, count=len(DISCRETE_INPUTS))).bits
        assert bits[DI["left_danger"]] and bits[DI["stop"]] and not bits[DI["scanner_0_protective_free"]]
        scan = (await registers())[IR["scan_low"]]
        for _ in range(100):  # live: the scan number moves between requests
            if (await registers())[IR["scan_low"]] != scan:
                break
            await asyncio.sleep(0.01)
        else:
            raise AssertionError("the scan number did not change in 1 s of requests")
        # read-only: every write is refused, the values stay
        assert (await client.write_register(0, 7)).isError()
        assert (await client.write_register(974, 1)).isError()
        assert (await client.write_coil(0, True)).isError()
        assert (await registers())[IR["zone_left"]] == 2
    finally:
        client.close()
        code, out, err = daemon.stop()
    assert code == 0, err[-2000:]
    assert f"Modbus TCP: {host}:{port}" in out
