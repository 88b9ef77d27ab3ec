"""The PSENscan transport on loopback: a host link against an emulated scanner, real UDP sockets.

Addresses 127.0.16.x are this suite's own (the user defaults 127.0.0.2 / .3 may be taken).
"""

from __future__ import annotations

import asyncio
import socket
import time
from collections.abc import Callable

from plc_runtime.config.cell import CellConfig, PsenscanConfig
from plc_runtime.config.load import load_cell
from plc_runtime.config.scenario import load_scenario
from plc_runtime.io.devices import DeviceSet
from plc_runtime.io.psenscan.codec import (
    OPCODE_START,
    OPCODE_STOP,
    StartRequest,
    decode_reply,
    encode_start_request,
    encode_stop_request,
)
from plc_runtime.io.psenscan.device import PsenscanScanner
from plc_runtime.io.psenscan.transport import EmulatedScanner, Epoch, HostLink
from tests.conftest import CONFIGS, DATA


async def _until(condition: Callable[[], bool], timeout_s: float = 5.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, "condition not met in time"
        await asyncio.sleep(0.01)


def _cell(ip: str) -> CellConfig:
    return load_cell(
        CONFIGS / "cell.yaml",
        ["scanners.0.type=psenscan", f"scanners.0.psenscan.ip={ip}"],
    )


async def test_host_link_receives_the_emulated_scanners_frames_and_stops_it() -> None:
    ip = "127.0.16.21"
    cfg = load_cell(CONFIGS / "cell.yaml")
    scenario = load_scenario(DATA / "fast_walk.yaml")
    model = DeviceSet.for_scenario(cfg, scenario).scanners[0]
    emulated = EmulatedScanner(model, ip, 0, 0, Epoch())
    await emulated.start()
    runtime_cfg = load_cell(
        CONFIGS / "cell.yaml",
        [
            "scanners.0.type=psenscan",
            f"scanners.0.psenscan.ip={ip}",
            f"scanners.0.psenscan.control_port={emulated.control_port}",
            f"scanners.0.psenscan.data_port={emulated.data_port}",
        ],
    )
    scanner = DeviceSet(runtime_cfg).sources[0]
    assert isinstance(scanner, PsenscanScanner)
    link = HostLink(scanner)
    try:
        await link.start()
        await _until(lambda: scanner.receiver.frames >= 5)
        assert [r.opcode for r in link.replies] == [OPCODE_START] and link.replies[0].accepted
        assert emulated.epoch.t0 is not None  # the scenario began with the request
        frame = scanner.frame(0.0)
        assert frame.frame >= 0 and all(p.level_a for p in frame.ossd)  # nobody in the field at t ~ 0
        assert scanner.receiver.counts == {"crc": 0, "malformed": 0}
    finally:
        await link.close()
    await _until(lambda: not emulated.targets)  # the stop request removed this host
    await emulated.close()


async def test_emulator_answers_any_host_and_ignores_garbage() -> None:
    ip = "127.0.16.22"
    cfg = load_cell(CONFIGS / "cell.yaml")
    emulated = EmulatedScanner(DeviceSet(cfg).scanners[1], ip, 0, 0)
    await emulated.start()
    with (
        socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as control,
        socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as data,
    ):
        control.settimeout(2.0)
        data.settimeout(2.0)
        control.bind(("127.0.16.23", 0))
        data.bind(("127.0.16.23", 0))
        control.sendto(b"\x01\x02\x03", (ip, emulated.control_port))
        start = StartRequest("127.0.16.23", data.getsockname()[1])
        control.sendto(encode_start_request(start), (ip, emulated.control_port))
        loop = asyncio.get_running_loop()
        reply = decode_reply(await loop.run_in_executor(None, control.recv, 64))
        assert reply.opcode == OPCODE_START and reply.accepted
        datagram, source = await loop.run_in_executor(None, data.recvfrom, 2048)
        assert source == (ip, emulated.data_port) and datagram[4] == 0xCA
        control.sendto(encode_stop_request(), (ip, emulated.control_port))
        reply = decode_reply(await loop.run_in_executor(None, control.recv, 64))
        assert reply.opcode == OPCODE_STOP
    assert emulated.bad_requests == 1
    await emulated.close()


async def test_frames_from_a_foreign_address_are_rejected_and_counted() -> None:
    ip = "127.0.16.24"
    runtime_cfg = load_cell(
        CONFIGS / "cell.yaml",
        [
            "scanners.0.type=psenscan",
            f"scanners.0.psenscan.ip={ip}",
            "scanners.0.psenscan.host_ip=127.0.16.25",
        ],
    )
    scanner = DeviceSet(runtime_cfg).sources[0]
    assert isinstance(scanner, PsenscanScanner)
    link = HostLink(scanner, restart_after_s=0.2)
    await link.start()
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as intruder:
            intruder.bind(("127.0.16.26", 0))
            for _ in range(20):
                intruder.sendto(b"garbage", (link.host_ip, link.host_data_port))
        await _until(lambda: scanner.receiver.counts.get("foreign", 0) == 20)
        assert scanner.receiver.frames == 0
        await _until(lambda: link.start_requests >= 3)  # nobody answers: the request goes out again
    finally:
        await link.close()


def test_default_addresses_are_the_loopback_pair() -> None:
    from plc_runtime.config.cell import psenscan_ip

    assert [psenscan_ip(PsenscanConfig(), i) for i in (0, 1)] == ["127.0.0.2", "127.0.0.3"]
    assert psenscan_ip(PsenscanConfig(ip="10.1.2.3"), 0) == "10.1.2.3"
    assert _cell("127.0.16.27").scanners[0].psenscan.ip == "127.0.16.27"


def test_a_dropout_sends_nothing_and_a_frozen_scanner_repeats_its_counter(tmp_path) -> None:  # type: ignore[no-untyped-def]
    scenario_file = tmp_path / "faults.yaml"
    scenario_file.write_text(
        "name: emulated_faults\nduration_s: 3\nfaults:\n"
        "  - {kind: scanner_dropout, start_s: 0.5, duration_s: 0.5, device: scanner_left}\n"
        "  - {kind: scanner_frozen, start_s: 2.0, duration_s: 0.5, device: scanner_left}\n"
    )
    cfg = load_cell(CONFIGS / "cell.yaml")
    model = DeviceSet.for_scenario(cfg, load_scenario(scenario_file)).scanners[0]
    emulated = EmulatedScanner(model, "127.0.16.30", 0, 0)
    assert emulated.revolution(0.2) and emulated.revolution(1.2)
    assert emulated.revolution(0.7) == []
    from plc_runtime.io.psenscan.codec import decode_monitoring_frame

    counters = {decode_monitoring_frame(emulated.revolution(t)[0]).scan_counter for t in (2.1, 2.2, 2.3)}
    assert len(counters) == 1
