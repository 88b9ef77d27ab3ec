"""The RTDE server: asyncio transport around ``protocol.ServerSession`` and ``ControllerState``.

Streams output data packages on the controller's own cycle (125 Hz CB3, 500 Hz e-Series)
against absolute deadlines, skipping missed cycles and always sending the latest state; each
connection gets every N-th cycle by the divider rule. One slow or hostile client never stalls
the others: writes never wait, a client whose unread output exceeds about ``send_buffer_s``
of data is dropped, a client that completes no setup within ``idle_timeout_s`` is closed,
connections beyond ``max_connections`` or from outside ``allowed_clients`` are refused.
The scan never waits on anything here: the server only reads the latest published image.
"""

from __future__ import annotations

import asyncio
import ipaddress
import threading
from collections.abc import Callable
from typing import Any

from plc_runtime import log
from plc_runtime.config import RtdeConfig
from plc_runtime.image import OutputImage, forced_safe
from plc_runtime.rtde import protocol
from plc_runtime.rtde.controller import UPTIME_ORIGIN_S, ControllerState, CycleView, Getter, RobotSample, RtdeInputs

_log = log.get("rtde.server")

ImageSource = Callable[[], OutputImage]
RobotMirror = Callable[[RtdeInputs], RobotSample]


def _home_robot(_: RtdeInputs) -> RobotSample:
    return RobotSample()


class _Connection(asyncio.Protocol):
    """One client: bytes to the session, replies back, inputs to the controller."""

    def __init__(self, server: RtdeServer):
        self.server = server
        self.transport: asyncio.Transport | None = None
        self.session: protocol.ServerSession | None = None
        self.peer = "?"
        self._getters: list[Getter] = []
        self._getters_for: protocol.OutputRecipe | None = None
        self._start_cycle = 0
        self._idle_handle: asyncio.TimerHandle | None = None
        self.closed = False

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        assert isinstance(transport, asyncio.Transport)
        self.transport = transport
        peer = transport.get_extra_info("peername")
        self.peer = f"{peer[0]}:{peer[1]}" if peer else "?"
        server = self.server
        if not server.allowed(peer[0] if peer else ""):
            _log.warning("connection refused", peer=self.peer, reason="address not in rtde.allowed_clients")
            transport.abort()
            self.closed = True
            return
        if len(server.connections) >= server.cfg.max_connections:
            _log.warning("connection refused", peer=self.peer, reason=f"rtde.max_connections={server.cfg.max_connections}")
            transport.abort()
            self.closed = True
            return
        server.next_id += 1
        self.session = protocol.ServerSession(
            server.next_id, server.cfg.controller_version, server.cfg.base_rate_hz, server.ownership
        )
        server.connections.add(self)
        loop = asyncio.get_running_loop()
        self._idle_handle = loop.call_later(server.cfg.idle_timeout_s, self._idle_check)
        _log.info("client connected", peer=self.peer, connection=self.session.connection_id)

    def _idle_check(self) -> None:
        if self.session is not None and not self.session.setup_done and not self.closed:
            _log.info("client closed", peer=self.peer, reason=f"no setup within {self.server.cfg.idle_timeout_s:g} s")
            self.abort()

    def data_received(self, data: bytes) -> None:
        session = self.session
        if session is None or self.closed:
            return
        try:
            reply, events = session.receive_data(data)
            if reply and self.transport is not None:
                self.transport.write(reply)
            for event in events:
                self._handle(event)
        except Exception as exc:  # never let one client's bytes take the server down
            _log.error("client dropped after an internal error", peer=self.peer, error=repr(exc))
            self.abort()

    def _handle(self, event: protocol.ServerEvent) -> None:
        if isinstance(event, protocol.InputsWritten):
            for notice in self.server.controller.apply(event.names, event.values):
                _log.warning("input refused", peer=self.peer, detail=notice)
        elif isinstance(event, protocol.StreamingChanged):
            if event.started:
                self._start_cycle = self.server.cycle + 1
            _log.info("streaming " + ("started" if event.started else "paused"), peer=self.peer)
        elif isinstance(event, protocol.Notice):
            _log.warning("package", peer=self.peer, detail=event.message)
        elif isinstance(event, protocol.CloseConnection):
            _log.warning("client closed", peer=self.peer, reason=event.reason)
            self.abort()

    def send_data(self, view: CycleView, cycle: int) -> None:
        session, transport = self.session, self.transport
        if session is None or transport is None or not session.started or session.output is None:
            return
        output = session.output
        if (cycle - self._start_cycle) % output.divider:
            return
        if self._getters_for is not output:
            self._getters = self.server.controller.getters(output.recipe.names)
            self._getters_for = output
        package = session.data_package([get(view) for get in self._getters])
        rate = self.server.cfg.base_rate_hz / output.divider
        cap = max(65536.0, len(package) * rate * self.server.cfg.send_buffer_s)
        if transport.get_write_buffer_size() > cap:
            _log.warning("client closed", peer=self.peer, reason=f"not reading: over {cap:.0f} bytes unsent")
            self.abort()
            return
        transport.write(package)

    def abort(self) -> None:
        if self.transport is not None and not self.closed:
            self.transport.abort()
        self._forget()

    def close(self) -> None:
        """Orderly close: buffered data is flushed, then FIN."""
        if self.transport is not None and not self.closed:
            self.transport.close()
        self._forget()

    def _forget(self) -> None:
        if self.closed:
            return
        self.closed = True
        if self._idle_handle is not None:
            self._idle_handle.cancel()
        if self.session is not None:
            self.session.close()
        self.server.connections.discard(self)

    def connection_lost(self, exc: Exception | None) -> None:
        if not self.closed:
            _log.info("client disconnected", peer=self.peer, reason=repr(exc) if exc else "closed")
        self._forget()


class RtdeServer:
    """Serves RTDE on ``cfg.host:cfg.port`` from the latest image and the shared controller state.

    Pacing: in the daemon the controller cycle follows the scan. Each scan whose time enters a
    new base-rate cycle calls ``notify_scan`` (from the scan thread), and the cycle's packages
    are built here right after, from the image just published; so the loop's work happens while
    the scan thread sleeps, and ``timestamp`` is 42 s + the scan time. If no scan does so for
    ``stall_s``, the server's own timer takes over at the base rate and streams the last image
    forced to the safe state (``scan_stalled``): a stalled scan means a stop, never a silent
    stream, which ur_rtde would drop for good after 2.5 s. Without ``paced_by_scan`` the timer
    always drives the cycle (absolute deadlines, missed cycles skipped).
    """

    def __init__(
        self,
        cfg: RtdeConfig,
        controller: ControllerState,
        images: ImageSource,
        robot_mirror: RobotMirror = _home_robot,
        paced_by_scan: bool = False,
    ):
        self.cfg = cfg
        self.controller = controller
        self.images = images
        self.robot_mirror = robot_mirror
        self.paced_by_scan = paced_by_scan
        self.ownership = protocol.InputOwnership()
        self.connections: set[_Connection] = set()
        self.next_id = 0
        self.cycle = 0
        self.period_s = 1.0 / cfg.base_rate_hz
        self.stall_s = max(3 * self.period_s, 0.05)
        self.skipped_cycles = 0
        self.stalled_cycles = 0
        self._networks = [ipaddress.ip_network(n, strict=False) for n in cfg.allowed_clients]
        self._server: asyncio.base_events.Server | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._timer: asyncio.TimerHandle | None = None
        self._next_s = 0.0
        self._last_cycle_s = 0.0
        self._last_notified = -1
        self.port = cfg.port

    def allowed(self, address: str) -> bool:
        try:
            ip = ipaddress.ip_address(address.split("%")[0])
        except ValueError:
            return False
        return any(ip.version == n.version and ip in n for n in self._networks)

    async def start(self) -> None:
        loop = self._loop = asyncio.get_running_loop()
        self._server = await loop.create_server(lambda: _Connection(self), self.cfg.host, self.cfg.port)
        self.port = self._server.sockets[0].getsockname()[1]
        self._last_cycle_s = loop.time()
        self._next_s = loop.time() + self.period_s
        self._timer = loop.call_at(self._next_s, self._on_timer)
        _log.info("rtde serving", host=self.cfg.host, port=self.port, rate_hz=self.cfg.base_rate_hz)

    # -- pacing -----------------------------------------------------------------------------
    def notify_scan(self, image: OutputImage) -> None:
        """Called by the scan thread after each publish; starts a cycle when one is due."""
        cycle = int(image.t_s * self.cfg.base_rate_hz + 1e-9)
        if cycle != self._last_notified and self._loop is not None:
            self._last_notified = cycle
            self._loop.call_soon_threadsafe(self._run_cycle, cycle, False)

    def _on_timer(self) -> None:
        assert self._loop is not None
        now = self._loop.time()
        if self.paced_by_scan and now - self._last_cycle_s <= self.stall_s:
            self._next_s = now + self.stall_s / 2  # the scan drives the cycle; only watch for a stall
        else:
            if self.paced_by_scan:
                self.stalled_cycles += 1
            self._run_cycle(self.cycle + 1, stalled=self.paced_by_scan)
            self._next_s += self.period_s
            if self._next_s <= now:  # missed cycles are skipped, never sent in a burst
                missed = int((now - self._next_s) / self.period_s) + 1
                self.skipped_cycles += missed
                self.cycle += missed
                self._next_s += missed * self.period_s
        self._timer = self._loop.call_at(self._next_s, self._on_timer)

    def view(self, stalled: bool = False) -> CycleView:
        image = self.images()
        if stalled:
            image = forced_safe(image, image.scan, image.t_s, "scan_stalled")
        return CycleView(
            image,
            UPTIME_ORIGIN_S + self.cycle * self.period_s,
            self.robot_mirror(self.controller.scan_inputs),
        )

    def _run_cycle(self, cycle: int, stalled: bool) -> None:
        if cycle <= self.cycle:
            return
        if cycle > self.cycle + 1:
            self.skipped_cycles += cycle - self.cycle - 1
        self.cycle = cycle
        if not stalled:
            assert self._loop is not None
            self._last_cycle_s = self._loop.time()
        if not self.connections:
            return
        view = self.view(stalled)
        for connection in list(self.connections):
            try:
                connection.send_data(view, cycle)
            except Exception as exc:
                _log.error("client dropped after an internal error", peer=connection.peer, error=repr(exc))
                connection.abort()

    async def close(self) -> None:
        """Stop streaming and close every connection in order (clients see FIN, not RST)."""
        if self._timer is not None:
            self._timer.cancel()
        if self._server is not None:
            self._server.close()
        for connection in list(self.connections):
            connection.close()
        if self._server is not None:
            await self._server.wait_closed()
        await asyncio.sleep(0)


class LoopThread:
    """Runs an asyncio loop in a background thread, with coroutines submitted from outside."""

    def __init__(self, name: str = "rtde"):
        self.loop = asyncio.new_event_loop()
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)

    def _run(self) -> None:
        asyncio.set_event_loop(self.loop)
        self.loop.run_forever()
        self.loop.run_until_complete(self.loop.shutdown_asyncgens())
        self.loop.close()

    def start(self) -> None:
        self._thread.start()

    def run(self, coroutine: Any, timeout_s: float | None = 10.0) -> Any:
        """Run ``coroutine`` on the loop and wait for its result."""
        return asyncio.run_coroutine_threadsafe(coroutine, self.loop).result(timeout_s)

    def stop(self) -> None:
        self.loop.call_soon_threadsafe(self.loop.stop)
        self._thread.join(5.0)
