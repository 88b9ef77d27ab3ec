"""The PSENscan protocol over UDP with asyncio: the host's link to a scanner, and an emulated scanner.

``HostLink`` is the runtime's side of one ``type: psenscan`` scanner: it sends the start request
(naming this host's data port), feeds every datagram on that port to the scanner's receiver,
sends the start request again while the scanner stays silent, and a stop request on close.
``EmulatedScanner`` is a scanner on the network made from the device model: it answers start and
stop requests from any host and sends a revolution of monitoring frames every frame period to
the data port each start request names. Both are thin layers over ``codec`` and ``device``.
"""

from __future__ import annotations

import asyncio
import math
import socket
import time
from collections.abc import Callable, Sequence
from typing import Any

from plc_runtime.config.cell import psenscan_ip
from plc_runtime.io.psenscan.codec import (
    OPCODE_START,
    OPCODE_STOP,
    PsenscanCrcError,
    PsenscanDecodeError,
    Reply,
    StartRequest,
    decode_control,
    decode_reply,
    encode_reply,
    encode_start_request,
    encode_stop_request,
)
from plc_runtime.io.psenscan.device import (
    PsenscanScanner,
    beam_angles_tenth_deg,
    encode_revolution,
    ranges_m,
)
from plc_runtime.io.scanner import LaserScanner

Address = tuple[str, int]


class _Datagrams(asyncio.DatagramProtocol):
    """An endpoint that hands every datagram to a callback."""

    def __init__(self, on_datagram: Callable[[bytes, Address], None]):
        self.on_datagram = on_datagram

    def datagram_received(self, data: bytes, addr: Any) -> None:
        self.on_datagram(data, (str(addr[0]), int(addr[1])))

    def error_received(self, exc: Exception) -> None:  # ICMP port unreachable: the peer is not there yet
        pass


def local_address_towards(ip: str, port: int) -> str:
    """The address of this host that the OS would send from to reach ``ip``: what the start request names."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.connect((ip, port))
        return str(probe.getsockname()[0])


class HostLink:
    """This host's side of one network scanner."""

    def __init__(self, scanner: PsenscanScanner, restart_after_s: float = 1.0):
        cfg = scanner.cfg.psenscan
        self.scanner = scanner
        self.receiver = scanner.receiver
        self.clock = scanner.clock  # the stamps and the scan's reading of them share one clock
        self.restart_after_s = restart_after_s
        self.scanner_ip = psenscan_ip(cfg, scanner.index)
        self.control: Address = (self.scanner_ip, cfg.control_port)
        self.source: Address = (self.scanner_ip, cfg.data_port)
        self.host_ip = cfg.host_ip or local_address_towards(self.scanner_ip, cfg.control_port)
        self.host_data_port = cfg.host_data_port
        self.replies: list[Reply] = []
        self.start_requests = 0
        self._data: asyncio.DatagramTransport | None = None
        self._control: asyncio.DatagramTransport | None = None
        self._watch: asyncio.Task[None] | None = None
        self._last_frame_s = -math.inf

    async def start(self) -> None:
        loop = asyncio.get_running_loop()
        self._data, _ = await loop.create_datagram_endpoint(
            lambda: _Datagrams(self._on_data), local_addr=(self.host_ip, self.host_data_port)
        )
        self.host_data_port = int(self._data.get_extra_info("sockname")[1])
        self._control, _ = await loop.create_datagram_endpoint(
            lambda: _Datagrams(self._on_control), local_addr=(self.host_ip, 0)
        )
        self._send_start()
        self._watch = asyncio.create_task(self._keep_started())

    def _send_start(self) -> None:
        assert self._control is not None
        self.start_requests += 1
        request = StartRequest(self.host_ip, self.host_data_port, sequence=self.start_requests)
        self._control.sendto(encode_start_request(request), self.control)

    async def _keep_started(self) -> None:
        """A scanner that is silent (not yet up, restarted, or it lost our request) gets it again."""
        while True:
            await asyncio.sleep(self.restart_after_s / 2.0)
            if self.clock() - self._last_frame_s >= self.restart_after_s:
                self._send_start()

    def _on_data(self, data: bytes, addr: Address) -> None:
        if addr != self.source:
            self.receiver.reject(
                "foreign",
                f"a datagram from {addr[0]}:{addr[1]}, the scanner sends from "
                f"{self.source[0]}:{self.source[1]}",
            )
            return
        now = self.clock()
        frames = self.receiver.frames
        self.receiver.receive(data, now)
        if self.receiver.frames > frames:
            self._last_frame_s = now

    def _on_control(self, data: bytes, addr: Address) -> None:
        try:
            reply = decode_reply(data)
        except PsenscanCrcError as exc:
            self.receiver.reject("crc", str(exc))
            return
        except PsenscanDecodeError as exc:
            self.receiver.reject("malformed", str(exc))
            return
        self.replies.append(reply)
        if not reply.accepted:
            self.receiver.reject(
                "refused",
                f"the scanner refused the request 0x{reply.opcode:02x} (result 0x{reply.result:02x})",
            )

    async def close(self) -> None:
        if self._watch is not None:
            self._watch.cancel()
        if self._control is not None:
            self._control.sendto(encode_stop_request(), self.control)
            await asyncio.sleep(0)
            self._control.close()
        if self._data is not None:
            self._data.close()


class Epoch:
    """When the scenario began for a set of emulated scanners: at the first start request any of
    them answers, so the people walk in once a runtime listens (and every scanner agrees on it)."""

    def __init__(self, clock: Callable[[], float] = time.monotonic):
        self.clock = clock
        self.t0: float | None = None

    def begin(self) -> None:
        if self.t0 is None:
            self.t0 = self.clock()

    def scenario_s(self) -> float:
        return 0.0 if self.t0 is None else self.clock() - self.t0


class EmulatedScanner:
    """A simulated scanner of the cell served as a PSENscan device at ``ip`` (control and data port)."""

    def __init__(
        self,
        model: LaserScanner,
        ip: str,
        control_port: int,
        data_port: int,
        epoch: Epoch | None = None,
    ):
        self.model = model
        self.ip = ip
        self.control_port = control_port
        self.data_port = data_port
        self.epoch = epoch if epoch is not None else Epoch()
        self.clock = self.epoch.clock
        self.targets: dict[str, Address] = {}  # requesting host -> where its frames go
        self.revolutions = 0
        self.bad_requests = 0
        self._angles = beam_angles_tenth_deg(model.cfg)
        self._control: asyncio.DatagramTransport | None = None
        self._data: asyncio.DatagramTransport | None = None
        self._stream: asyncio.Task[None] | None = None
        self._t0 = 0.0

    async def start(self) -> None:
        loop = asyncio.get_running_loop()
        self._control, _ = await loop.create_datagram_endpoint(
            lambda: _Datagrams(self._on_control), local_addr=(self.ip, self.control_port)
        )
        self._data, _ = await loop.create_datagram_endpoint(
            lambda: _Datagrams(lambda data, addr: None), local_addr=(self.ip, self.data_port)
        )
        self.control_port = int(self._control.get_extra_info("sockname")[1])
        self.data_port = int(self._data.get_extra_info("sockname")[1])
        self._t0 = self.clock()  # the revolutions' own schedule; the scenario's time is the epoch's
        self._stream = asyncio.create_task(self._run())

    def _on_control(self, data: bytes, addr: Address) -> None:
        assert self._control is not None
        try:
            request = decode_control(data)
        except PsenscanDecodeError:
            self.bad_requests += 1  # a scanner ignores what it cannot read
            return
        if request is None:
            self.targets.pop(addr[0], None)
            self._control.sendto(encode_reply(Reply(OPCODE_STOP)), addr)
        else:
            self.targets[addr[0]] = (request.host_ip, request.host_data_port)
            self.epoch.begin()
            self._control.sendto(encode_reply(Reply(OPCODE_START)), addr)

    def revolution(self, t_s: float) -> list[bytes]:
        """The datagrams of the revolution on the wires at ``t_s`` (scenario time); none during a
        ``scanner_dropout`` (a ``scanner_frozen`` scanner keeps sending its last revolution)."""
        if any(w.kind == "scanner_dropout" and w.active(t_s) for w in self.model.faults):
            return []
        frame = self.model.frame(t_s)
        world = self.model.world
        circles = world.cuts(frame.capture_t_s, self.model.cfg.height_m) if world.persons else []
        return encode_revolution(frame, ranges_m(self.model.cfg, circles, self._angles))

    async def _run(self) -> None:
        period_s = self.model.period_s
        k = 0
        while True:
            k += 1
            delay = self._t0 + k * period_s - self.clock()
            if delay < 0:  # late: skip the missed revolutions, never send a burst
                k += math.ceil(-delay / period_s)
                continue
            await asyncio.sleep(delay)
            if not self.targets or self._data is None:
                continue
            datagrams = self.revolution(self.epoch.scenario_s())
            self.revolutions += bool(datagrams)
            for target in list(self.targets.values()):
                for datagram in datagrams:
                    self._data.sendto(datagram, target)

    async def close(self) -> None:
        if self._stream is not None:
            self._stream.cancel()
        for transport in (self._control, self._data):
            if transport is not None:
                transport.close()


async def open_links(scanners: Sequence[PsenscanScanner]) -> list[HostLink]:
    """Start a ``HostLink`` for each network scanner (on the running loop)."""
    links = [HostLink(scanner) for scanner in scanners]
    for link in links:
        await link.start()
    return links


async def close_links(links: Sequence[HostLink]) -> None:
    for link in links:
        await link.close()
