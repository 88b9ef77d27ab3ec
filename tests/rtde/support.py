"""Helpers for RTDE tests: an in-process server on loopback, images, a raw package client."""

from __future__ import annotations

import asyncio
import dataclasses
import struct
from collections.abc import AsyncIterator, Awaitable, Callable
from typing import Any

from plc_runtime.config.cell import RolesConfig, RtdeConfig
from plc_runtime.image import OutputImage, SafetyMode, Zone
from plc_runtime.rtde import codec
from plc_runtime.rtde.controller import ControllerState, RobotSample, RtdeInputs
from plc_runtime.rtde.server import RtdeServer

E_SERIES = {"controller_version": (5, 15, 0, 0), "base_rate_hz": 500.0}
# The protocol tests write every register from 127.0.0.1: by default their server grants every
# role by address. The role tests pass ``roles=NO_ROLES`` (tokens only, as the shipped cells).
EVERY_ROLE = RolesConfig(robot=("127.0.0.0/8",), operator=("127.0.0.0/8",))
NO_ROLES = RolesConfig()


def image(t_s: float = 0.0, fraction: float = 1.0, mode: SafetyMode = SafetyMode.NORMAL) -> OutputImage:
    return OutputImage(
        scan=int(t_s * 500),
        t_s=t_s,
        safe_fraction=fraction,
        stop=fraction == 0.0,
        stop_category=2 if fraction == 0.0 else -1,
        safety_mode=mode,
        zones=(Zone.NORMAL, Zone.NORMAL),
        robot_quadrant=0,
    )


class ImageSource:
    """The latest image, replaceable by a test; counts how often the server asks."""

    def __init__(self) -> None:
        self.current = image()
        self.calls = 0

    def __call__(self) -> OutputImage:
        self.calls += 1
        return self.current


ServeFactory = Callable[..., Awaitable[RtdeServer]]


async def serve_factory() -> AsyncIterator[ServeFactory]:
    servers: list[RtdeServer] = []

    async def serve(
        images: ImageSource | None = None,
        paced_by_scan: bool = False,
        robot_mirror: Callable[[RtdeInputs], RobotSample] | None = None,
        **cfg: Any,
    ) -> RtdeServer:
        settings: dict[str, Any] = {"host": "127.0.0.1", "port": 0, "roles": EVERY_ROLE, **E_SERIES, **cfg}
        server = RtdeServer(
            dataclasses.replace(RtdeConfig(), **settings),
            ControllerState(),
            images or ImageSource(),
            robot_mirror=robot_mirror or (lambda inputs: RobotSample()),
            paced_by_scan=paced_by_scan,
        )
        await server.start()
        servers.append(server)
        return server

    yield serve
    for server in servers:
        await server.close()


async def until(predicate: Callable[[], Any], timeout_s: float = 2.0, what: str = "condition") -> None:
    """Poll ``predicate`` on the event loop (the server runs on it too) until true or fail."""
    loop = asyncio.get_running_loop()
    deadline = loop.time() + timeout_s
    while not predicate():
        if loop.time() > deadline:
            raise AssertionError(f"{what} not reached within {timeout_s} s")
        await asyncio.sleep(0.005)


class RawClient:
    """Bytes to the server, whole packages back: for hostile and hand-made traffic."""

    def __init__(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter):
        self.reader, self.writer = reader, writer
        self.framer = codec.Framer()
        self.packages: list[tuple[int, bytes]] = []

    @classmethod
    async def open(cls, server: RtdeServer, local_host: str | None = None) -> RawClient:
        local = (local_host, 0) if local_host else None
        reader, writer = await asyncio.open_connection("127.0.0.1", server.port, local_addr=local)
        return cls(reader, writer)

    async def send(self, data: bytes) -> None:
        self.writer.write(data)
        await self.writer.drain()

    async def package(self, package_type: int, timeout_s: float = 2.0) -> bytes:
        """The payload of the next package of ``package_type`` (others are kept in ``packages``)."""
        async with asyncio.timeout(timeout_s):
            while True:
                for index, (kind, payload) in enumerate(self.packages):
                    if kind == package_type:
                        del self.packages[index]
                        return payload
                data = await self.reader.read(65536)
                if not data:
                    raise ConnectionError("closed by the server")
                self.packages += self.framer.feed(data)

    async def request(self, package_type: int, payload: bytes = b"") -> bytes:
        await self.send(codec.frame(package_type, payload))
        return await self.package(package_type)

    async def closed_by_server(self, timeout_s: float = 2.0) -> bool:
        """True once the server has closed this connection (EOF or reset) within ``timeout_s``."""
        try:
            async with asyncio.timeout(timeout_s):
                while True:
                    data = await self.reader.read(65536)
                    if not data:
                        return True
        except TimeoutError:  # before OSError, of which it is a subclass
            return False
        except (ConnectionError, OSError):
            return True

    async def setup_outputs(self, names: str, frequency_hz: float = 500.0) -> bytes:
        await self.request(codec.REQUEST_PROTOCOL_VERSION, b"\x00\x02")
        return await self.request(codec.SETUP_OUTPUTS, struct.pack(">d", frequency_hz) + names.encode())

    def close(self) -> None:
        self.writer.transport.abort()
