"""OPC UA with asyncua's own client against a live daemon: browse the address space, subscribe to the
left zone and see it change when the scenario person walks in, receive the e-stop fault as an
event, and find every variable read-only."""

from __future__ import annotations

import asyncio
from pathlib import Path
from typing import Any

import pytest

from tests.conftest import CONFIGS, DATA, DaemonProcess, free_loopback_host, wait_for_port
from tests.ops.support import PATIENT, free_port

asyncua = pytest.importorskip("asyncua")
from asyncua import ua  # noqa: E402

NS = "urn:plc-runtime:cell"


class _Handler:
    def __init__(self) -> None:
        self.changes: list[tuple[str, Any]] = []
        self.events: list[Any] = []

    def datachange_notification(self, node: Any, value: Any, data: Any) -> None:
        self.changes.append((str(node), value))

    def event_notification(self, event: Any) -> None:
        self.events.append(event)

    def status_change_notification(self, status: Any) -> None:
        """The subscription's status (asyncua calls it; nothing to record)."""


async def _until(predicate: Any, timeout_s: float, what: str) -> None:
    loop = asyncio.get_running_loop()
    deadline = loop.time() + timeout_s
    while not predicate():
        if loop.time() > deadline:
            raise AssertionError(f"{what} not reached within {timeout_s} s")
        await asyncio.sleep(0.02)


async def test_opcua_address_space_subscription_and_fault_event(tmp_path: Path) -> None:
    host = free_loopback_host()
    port = free_port(host)
    url = f"opc.tcp://{host}:{port}"
    daemon = DaemonProcess(
        tmp_path, str(CONFIGS / "cell.yaml"), "--scenario", str(DATA / "walk_estop.yaml"),
        "--opcua", url, *PATIENT, host=host, wait_s=90.0,
    )  # fmt: skip
    try:
        wait_for_port(host, port, timeout_s=60.0)
        client = asyncua.Client(url, timeout=30)
        async with client:
            idx = await client.get_namespace_index(NS)
            cell = await client.nodes.objects.get_child(f"{idx}:Cell")
            folders = {(await n.read_browse_name()).Name for n in await cell.get_children()}
            assert {"Inputs", "Outputs", "Program", "Diagnostics"} <= folders
            outputs = await cell.get_child(f"{idx}:Outputs")
            names = {(await n.read_browse_name()).Name for n in await outputs.get_children()}
            assert {"ZoneLeft", "ZoneRight", "SafeFraction", "Stop", "StopCategory", "SafetyMode"} <= names
            inputs = await cell.get_child(f"{idx}:Inputs")
            ossd = await inputs.get_child([f"{idx}:scanner_left", f"{idx}:Ossd1A"])
            assert await ossd.read_value() is True
            program = await cell.get_child(f"{idx}:Program")
            blocks = {(await n.read_browse_name()).Name for n in await program.get_children()}
            assert "estop" in blocks and "scanner_left.ossd1.equivalent" in blocks
            estop_diag = await program.get_child([f"{idx}:estop", f"{idx}:DiagCode"])
            assert await estop_diag.read_value() == 0x8000
            scans = await cell.get_child([f"{idx}:Diagnostics", f"{idx}:Scans"])
            first_scans = await scans.read_value()

            zone_left = await outputs.get_child(f"{idx}:ZoneLeft")
            value = await zone_left.read_data_value()
            assert value.SourceTimestamp is not None
            handler = _Handler()
            subscription = await client.create_subscription(50, handler)
            await subscription.subscribe_data_change(zone_left)
            event_type = await client.nodes.root.get_child(
                ["0:Types", "0:EventTypes", "0:BaseEventType", f"{idx}:JournalEventType"]
            )
            await subscription.subscribe_events(cell, event_type)

            zone = str(zone_left)
            await _until(lambda: (zone, 2) in handler.changes, 20.0, "ZoneLeft = 2 (danger)")
            await _until(lambda: handler.changes[-1] == (zone, 0), 20.0, "ZoneLeft back to 0")

            def fault_event() -> bool:
                events = handler.events
                return any(getattr(e, "What", "") == "fault:estop" and e.New == "active" for e in events)

            await _until(fault_event, 20.0, "the fault:estop event")
            whats = [e.What for e in handler.events]
            assert "zone_left" in whats and "safety_mode" in whats
            fault = next(e for e in handler.events if e.What == "fault:estop")
            assert fault.Severity >= 700 and fault.Scan > 0
            assert await scans.read_value() > first_scans
            # read-only: no write reaches the program
            with pytest.raises(ua.UaStatusCodeError):
                await zone_left.write_value(ua.DataValue(ua.Variant(0, ua.VariantType.Int32)))
            await subscription.delete()
    finally:
        code, out, err = daemon.stop()
    assert code == 0, err[-2000:]
    assert f"OPC UA: {url}" in out
