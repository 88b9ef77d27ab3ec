"""An asyncio RTDE client on the same codec as the server (``protocol.ClientSession``).

Negotiates the protocol, sets up an output recipe and input recipes, starts and pauses the
stream, always hands out the newest data package, sends inputs and can reconnect with the
same recipes. ``plc-runtime reset`` / ``stop``, the robot client and the tests use it.
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import Sequence
from typing import Any

from plc_runtime.rtde import protocol


class RtdeError(Exception):
    """The controller refused a request, or the connection failed."""


class RtdeClient:
    """One RTDE connection to ``host:port``."""

    def __init__(self, host: str = "127.0.0.1", port: int = 30004, timeout_s: float = 2.0):
        self.host = host
        self.port = port
        self.timeout_s = timeout_s
        self.session = protocol.ClientSession()
        self._reader: asyncio.StreamReader | None = None
        self._writer: asyncio.StreamWriter | None = None
        self._replies: asyncio.Queue[protocol.ClientEvent] = asyncio.Queue()
        self._data_event = asyncio.Event()
        self._read_task: asyncio.Task[None] | None = None
        self.latest: protocol.DataReceived | None = None
        self.packages_received = 0
        self.messages: list[protocol.TextReceived] = []
        self.closed_reason: str | None = None
        self._outputs: tuple[tuple[str, ...], float] | None = None
        self._inputs: list[tuple[str, ...]] = []
        self._started = False

    # -- connection ---------------------------------------------------------------------------
    async def connect(self) -> None:
        try:
            self._reader, self._writer = await asyncio.wait_for(
                asyncio.open_connection(self.host, self.port), self.timeout_s
            )
        except (OSError, asyncio.TimeoutError) as exc:
            raise RtdeError(f"cannot connect to {self.host}:{self.port}: {exc}") from None
        self.session = protocol.ClientSession()
        self._replies = asyncio.Queue()
        self.closed_reason = None
        self._read_task = asyncio.create_task(self._read_loop())

    async def _read_loop(self) -> None:
        assert self._reader is not None
        try:
            while True:
                data = await self._reader.read(65536)
                if not data:
                    self.closed_reason = "closed by the server"
                    break
                for event in self.session.receive_data(data):
                    if isinstance(event, protocol.DataReceived):
                        self.latest = event
                        self.packages_received += 1
                        self._data_event.set()
                    elif isinstance(event, protocol.TextReceived):
                        self.messages.append(event)
                    else:
                        self._replies.put_nowait(event)
        except (OSError, protocol.FramingError) as exc:
            self.closed_reason = f"connection failed: {exc}"
        finally:
            self._data_event.set()

    @property
    def connected(self) -> bool:
        return self._writer is not None and self.closed_reason is None

    async def close(self) -> None:
        """Pause if streaming, then close the socket."""
        if self._writer is None:
            return
        if self.connected and self._started:
            with contextlib.suppress(RtdeError):
                await self.pause()
        self._writer.close()
        with contextlib.suppress(OSError):
            await self._writer.wait_closed()
        if self._read_task is not None:
            self._read_task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._read_task
        self._writer = None

    async def reconnect(self) -> None:
        """Close, connect again and repeat the setup (same recipes, same frequency, same state)."""
        outputs, inputs, started = self._outputs, list(self._inputs), self._started
        if self._writer is not None:
            self._writer.close()
            if self._read_task is not None:
                self._read_task.cancel()
        self._writer = None
        await self.connect()
        await self.negotiate()
        if outputs is not None:
            await self.setup_outputs(*outputs)
        self._inputs = []
        for names in inputs:
            await self.setup_inputs(names)
        if started:
            await self.start()

    # -- requests -----------------------------------------------------------------------------
    def _write(self, data: bytes) -> None:
        if self._writer is None or self.closed_reason is not None:
            raise RtdeError(f"not connected ({self.closed_reason or 'no connection'})")
        self._writer.write(data)

    async def _reply(self, kind: type[Any]) -> Any:
        try:
            while True:
                event = await asyncio.wait_for(self._replies.get(), self.timeout_s)
                if isinstance(event, kind):
                    return event
        except asyncio.TimeoutError:
            raise RtdeError(f"no {kind.__name__} within {self.timeout_s:g} s ({self.closed_reason or 'no reply'})") from None

    async def negotiate(self, version: int = 2) -> None:
        self._write(self.session.request_protocol_version(version))
        reply: protocol.ProtocolVersionReply = await self._reply(protocol.ProtocolVersionReply)
        if not reply.accepted:
            raise RtdeError(f"protocol version {version} refused")

    async def controller_version(self) -> tuple[int, int, int, int]:
        self._write(self.session.get_controller_version())
        reply: protocol.ControllerVersionReply = await self._reply(protocol.ControllerVersionReply)
        return (reply.major, reply.minor, reply.bugfix, reply.build)

    async def setup_outputs(self, names: Sequence[str], frequency_hz: float = 125.0) -> protocol.SetupReply:
        self._write(self.session.setup_outputs(names, frequency_hz))
        reply: protocol.SetupReply = await self._reply(protocol.SetupReply)
        if not reply.valid:
            bad = [f"{n}={t}" for n, t in zip(names, reply.types) if t in (protocol.NOT_FOUND, protocol.IN_USE)]
            raise RtdeError(f"output recipe refused: {', '.join(bad) or 'recipe id 0'}")
        self._outputs = (tuple(names), frequency_hz)
        return reply

    async def setup_inputs(self, names: Sequence[str]) -> int:
        """Set up an input recipe; return its id. Raises RtdeError on NOT_FOUND / IN_USE."""
        self._write(self.session.setup_inputs(names))
        reply: protocol.SetupReply = await self._reply(protocol.SetupReply)
        self._inputs.append(tuple(names))
        if not reply.valid:
            bad = [f"{n}={t}" for n, t in zip(names, reply.types) if t in (protocol.NOT_FOUND, protocol.IN_USE)]
            raise RtdeError(f"input recipe refused: {', '.join(bad) or 'recipe id 0'}")
        return reply.recipe_id

    async def start(self) -> None:
        self._write(self.session.start())
        reply: protocol.StartReply = await self._reply(protocol.StartReply)
        if not reply.accepted:
            raise RtdeError("start refused")
        self._started = True

    async def pause(self) -> None:
        self._write(self.session.pause())
        await self._reply(protocol.PauseReply)
        self._started = False

    async def send(self, recipe_id: int, values: Sequence[Any]) -> None:
        self._write(self.session.send_inputs(recipe_id, values))
        assert self._writer is not None
        await self._writer.drain()

    # -- data ---------------------------------------------------------------------------------
    async def receive(self, timeout_s: float | None = None) -> dict[str, Any]:
        """Wait for a data package newer than the last one returned; return it as name -> value."""
        self._data_event.clear()
        try:
            await asyncio.wait_for(self._data_event.wait(), timeout_s or self.timeout_s)
        except asyncio.TimeoutError:
            raise RtdeError(f"no data package within {timeout_s or self.timeout_s:g} s") from None
        if self.closed_reason is not None or self.latest is None:
            raise RtdeError(self.closed_reason or "no data")
        return dict(zip(self.session.output_names, self.latest.values))
