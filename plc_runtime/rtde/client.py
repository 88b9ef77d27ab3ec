"""An asyncio RTDE client on the same codec as the server (``codec.ClientSession``).

Negotiates the protocol (2, or 1 when asked or when 2 is refused), sets up an output recipe
and input recipes, starts and pauses the stream, always hands out the newest data package,
sends inputs and can reconnect with the same recipes (retrying while the controller still
reports the inputs ``IN_USE`` by the old connection). ``plc-runtime reset`` / ``stop``, the
robot client and the tests use it. Every failure is an ``RtdeError`` naming what failed.
"""

from __future__ import annotations

import asyncio
import contextlib
import time
from collections.abc import Callable, Sequence
from typing import Any, TypeVar

from plc_runtime.rtde import codec

ReplyT = TypeVar("ReplyT")


class RtdeError(Exception):
    """The controller refused a request, or the connection failed."""


class InputsInUse(RtdeError):
    """An input recipe was refused with IN_USE: another connection holds the names, or this
    connection's role may not write them (docs/rtde.md, "Roles")."""


class _Closed:
    """Put in the reply queue when the connection ends, so waiting requests fail at once."""


class RtdeClient:
    """One RTDE connection to ``host:port``."""

    def __init__(
        self,
        host: str = "127.0.0.1",
        port: int = 30004,
        timeout_s: float = 2.0,
        role_claim: str | Callable[[], str | None] | None = None,
    ):
        self.host = host
        # a text message sent after every negotiation (a role's token); a callable is asked each
        # time, so that a reconnection to a restarted daemon presents the new token
        self.role_claim = role_claim
        self.port = port
        self.timeout_s = timeout_s
        self.session = codec.ClientSession()
        self._reader: asyncio.StreamReader | None = None
        self._writer: asyncio.StreamWriter | None = None
        self._replies: asyncio.Queue[codec.ClientEvent | _Closed] = asyncio.Queue()
        self._data_event = asyncio.Event()
        self._read_task: asyncio.Task[None] | None = None
        self.latest: codec.DataReceived | None = None
        self.packages_received = 0  # newest packages decoded (skipped ones: session.skipped_packages)
        self._returned = 0  # packages_received when receive() last returned
        self.messages: list[codec.TextReceived] = []
        self.undecoded: list[codec.UndecodedPackage] = []
        self.closed_reason: str | None = None
        self._protocol_wanted = 2
        self._outputs: tuple[tuple[str, ...], float] | None = None
        self._inputs: list[tuple[str, ...]] = []
        self._started = False

    # -- connection ---------------------------------------------------------------------------
    async def connect(self) -> None:
        try:
            self._reader, self._writer = await asyncio.wait_for(
                asyncio.open_connection(self.host, self.port), self.timeout_s
            )
        except (OSError, TimeoutError) as exc:
            raise RtdeError(f"cannot connect to {self.host}:{self.port}: {exc or 'timed out'}") from None
        self.session = codec.ClientSession()
        self._replies = asyncio.Queue()
        self.closed_reason = None
        self.latest = None
        self._started = False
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
                    if isinstance(event, codec.DataReceived):
                        self.latest = event
                        self.packages_received += 1
                        self._data_event.set()
                    elif isinstance(event, codec.TextReceived):
                        self.messages.append(event)
                    elif (
                        isinstance(event, codec.UndecodedPackage)
                        and event.package_type == codec.DATA_PACKAGE
                    ):
                        self.undecoded.append(event)
                    else:
                        self._replies.put_nowait(event)
        except (OSError, codec.FramingError) as exc:
            self.closed_reason = f"connection failed: {exc}"
        finally:
            if self.closed_reason is None:
                self.closed_reason = "connection closed"
            self._replies.put_nowait(_Closed())
            self._data_event.set()

    @property
    def connected(self) -> bool:
        return self._writer is not None and self.closed_reason is None

    @property
    def protocol_version(self) -> int:
        return self.session.protocol

    async def close(self) -> None:
        """Pause if streaming, then close the socket."""
        if self._writer is None:
            return
        if self.connected and self._started:
            with contextlib.suppress(RtdeError):
                await self.pause()
        await self._drop_connection()

    async def _drop_connection(self) -> None:
        writer, self._writer = self._writer, None
        if writer is not None:
            writer.close()
            with contextlib.suppress(OSError):
                await writer.wait_closed()
        if self._read_task is not None:
            self._read_task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._read_task
            self._read_task = None

    async def reconnect(self) -> None:
        """Close, connect again and repeat the setup: same protocol, recipes, frequency and state.

        Input recipes get the same ids as before (they are set up in the same order). A
        recipe still ``IN_USE`` by the old connection is retried until ``timeout_s``.
        """
        outputs, inputs, started = self._outputs, list(self._inputs), self._started
        deadline = time.monotonic() + self.timeout_s
        try:
            while True:
                await self._drop_connection()
                await self.connect()
                try:
                    await self.negotiate(self._protocol_wanted, fallback=False)
                    if outputs is not None:
                        await self.setup_outputs(*outputs)
                    self._inputs = []
                    for names in inputs:
                        await self.setup_inputs(names)
                    break
                except RtdeError as exc:
                    # The controller may not have noticed the old connection's end yet; a refused
                    # recipe used up its number, so start over on a new connection to keep the ids.
                    if codec.IN_USE not in str(exc) or time.monotonic() > deadline:
                        raise
                    self._inputs = inputs
                    await asyncio.sleep(0.05)
            if started:
                await self.start()
        except BaseException:
            # A failed attempt (e.g. a dying controller whose kernel still completed the TCP
            # handshake) must leave the plan intact, or the next attempt would set up no inputs
            # and never start the stream.
            self._inputs, self._started = inputs, started
            raise

    # -- requests -----------------------------------------------------------------------------
    def _write(self, data: bytes) -> None:
        if self._writer is None or self.closed_reason is not None:
            raise RtdeError(
                f"not connected to {self.host}:{self.port} ({self.closed_reason or 'no connection'})"
            )
        self._writer.write(data)

    async def _reply(self, kind: type[ReplyT], request: str) -> ReplyT:
        deadline = asyncio.get_running_loop().time() + self.timeout_s
        while True:
            remaining = deadline - asyncio.get_running_loop().time()
            try:
                event = await asyncio.wait_for(self._replies.get(), max(remaining, 0.0))
            except TimeoutError:
                raise RtdeError(f"{request}: no reply within {self.timeout_s:g} s") from None
            if isinstance(event, _Closed):
                self._replies.put_nowait(event)  # later requests fail at once too
                raise RtdeError(f"{request}: {self.closed_reason}")
            if isinstance(event, kind):
                return event

    async def negotiate(self, version: int = 2, fallback: bool = True) -> int:
        """Request protocol ``version``; with ``fallback``, try 1 when 2 is refused. Returns it."""
        self._write(self.session.request_protocol_version(version))
        reply = await self._reply(codec.ProtocolVersionReply, f"V {version}")
        if not reply.accepted:
            if fallback and version == 2:
                return await self.negotiate(1, fallback=False)
            raise RtdeError(f"protocol version {version} refused")
        self._protocol_wanted = version
        claim = self.role_claim() if callable(self.role_claim) else self.role_claim
        if claim is not None:
            self._write(self.session.text_message(claim))  # no reply: read before any setup
        return version

    async def controller_version(self) -> tuple[int, int, int, int]:
        self._write(self.session.get_controller_version())
        reply = await self._reply(codec.ControllerVersionReply, "v")
        return (reply.major, reply.minor, reply.bugfix, reply.build)

    async def setup_outputs(self, names: Sequence[str], frequency_hz: float = 125.0) -> codec.SetupReply:
        """Set up the output recipe (v1 ignores ``frequency_hz``). Raises RtdeError if refused."""
        self._write(self.session.setup_outputs(names, frequency_hz))
        reply = await self._reply(codec.SetupReply, "O")
        if not reply.valid or self.session.output_recipe is None:
            raise RtdeError(f"output recipe refused: {_why(names, reply)}")
        self._outputs = (tuple(names), frequency_hz)
        return reply

    async def setup_inputs(self, names: Sequence[str]) -> int:
        """Set up an input recipe; return its id. Raises RtdeError on NOT_FOUND / IN_USE."""
        self._write(self.session.setup_inputs(names))
        reply = await self._reply(codec.SetupReply, "I")
        self._inputs.append(tuple(names))
        if not reply.valid or reply.recipe_id not in self.session.input_recipes:
            error = InputsInUse if codec.IN_USE in reply.types else RtdeError
            raise error(f"input recipe refused: {_why(names, reply)}")
        return reply.recipe_id

    async def start(self) -> None:
        self._write(self.session.start())
        reply = await self._reply(codec.StartReply, "S")
        if not reply.accepted:
            raise RtdeError("start refused (no valid output recipe)")
        self._started = True
        self._returned = self.packages_received

    async def pause(self) -> None:
        self._write(self.session.pause())
        await self._reply(codec.PauseReply, "P")
        self._started = False

    async def send(self, recipe_id: int, values: Sequence[Any]) -> None:
        """Write one input data package with recipe ``recipe_id``."""
        try:
            data = self.session.send_inputs(recipe_id, values)
        except ValueError as exc:
            raise RtdeError(str(exc)) from None
        self._write(data)
        assert self._writer is not None
        try:
            await self._writer.drain()
        except OSError as exc:
            raise RtdeError(f"send to {self.host}:{self.port} failed: {exc}") from None

    # -- data ---------------------------------------------------------------------------------
    def latest_values(self) -> dict[str, Any] | None:
        """The newest data package as name -> value, without waiting (None before the first)."""
        if self.latest is None:
            return None
        return dict(zip(self.session.output_names, self.latest.values, strict=True))

    async def receive(self, timeout_s: float | None = None) -> dict[str, Any]:
        """The newest data package newer than the one returned last (waits for one if none is)."""
        wait_s = timeout_s or self.timeout_s
        deadline = asyncio.get_running_loop().time() + wait_s
        while self.packages_received == self._returned:
            if self.closed_reason is not None:
                raise RtdeError(f"no data: {self.closed_reason}")
            self._data_event.clear()
            remaining = deadline - asyncio.get_running_loop().time()
            try:
                await asyncio.wait_for(self._data_event.wait(), max(remaining, 0.0))
            except TimeoutError:
                raise RtdeError(f"no data package within {wait_s:g} s") from None
        self._returned = self.packages_received
        values = self.latest_values()
        assert values is not None
        return values


def _why(names: Sequence[str], reply: codec.SetupReply) -> str:
    refused = (codec.NOT_FOUND, codec.IN_USE)
    bad = [f"{n}={t}" for n, t in zip(names, reply.types, strict=False) if t in refused]
    return ", ".join(bad) or f"recipe id {reply.recipe_id}"
