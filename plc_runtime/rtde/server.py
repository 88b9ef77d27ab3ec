"""The RTDE server: asyncio transport around ``codec.ServerSession`` and ``ControllerState``.

Streams output data packages on the controller's own cycle (125 Hz CB3, 500 Hz e-Series),
skipping missed cycles and always sending the latest state; each connection gets every N-th
cycle by the divider rule, and connections with the same recipe share one encoded package
per cycle. One slow or hostile client never stalls the others: writes never wait; a client
whose unread output exceeds about ``send_buffer_s`` of its data is closed; a client that sets
up no recipe within ``idle_timeout_s`` is closed and costs nothing meanwhile (it is not in
the streaming set, only a timer waits for it); connections beyond ``max_connections`` or from
outside ``allowed_clients`` are refused; a client's bad packages are ignored (or close that
one connection) and logged at a bounded rate. The scan never waits on anything here: the
server only reads the latest published image.
"""

from __future__ import annotations

import asyncio
import ipaddress
import socket
import threading
from collections import Counter, deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import structlog

from plc_runtime.config.cell import RtdeConfig
from plc_runtime.image import OutputImage, forced_safe
from plc_runtime.rtde import codec, roles
from plc_runtime.rtde.controller import (
    UPTIME_ORIGIN_S,
    ControllerState,
    CycleView,
    Getter,
    RobotSample,
    RtdeInputs,
)

_log = structlog.get_logger("rtde.server")  # configured by the application (app/log.py)

ImageSource = Callable[[], OutputImage]
RefusalSink = Callable[[str, str, tuple[str, ...]], None]  # peer, the role it lacked, the names
RobotMirror = Callable[[RtdeInputs], RobotSample]

NOTICES_LOGGED_PER_S = 10  # per connection; the rest are counted and summarised once a second
REPLY_BUFFER_LIMIT = 256 * 1024  # unread setup replies: a client that floods requests and never reads
KERNEL_SEND_BUFFER = 64 * 1024  # SO_SNDBUF per connection, so that "queued" stays near what we count
READ_SLICE = 4096  # bytes handled between two checks of a connection's package budget
BUDGET_WINDOWS_BEFORE_CLOSE = 5  # seconds in a row over its budget: then the client is closed
PROBATION_S = 2.0  # a newcomer let into a reserved slot must show a role within this time
DISCARD_LIMIT = 64 * 1024  # bytes read from a told, closing client before it is reset at once


def _home_robot(_: RtdeInputs) -> RobotSample:
    return RobotSample()


class _NoticeLog:
    """Logs one connection's notices, at most ``per_s`` a second; counts and summarises the rest."""

    def __init__(self, peer: str, per_s: int = NOTICES_LOGGED_PER_S):
        self.peer = peer
        self.per_s = per_s
        self._window_s = -1.0
        self._logged = 0
        self.suppressed: Counter[str] = Counter()

    def log(self, now_s: float, notice: codec.Notice) -> None:
        if now_s - self._window_s >= 1.0:
            self.flush()
            self._window_s, self._logged = now_s, 0
        if self._logged < self.per_s:
            self._logged += 1
            _log.log(
                20 if notice.level == "info" else 30,
                "package",
                peer=self.peer,
                kind=notice.kind,
                detail=notice.message,
            )
        else:
            self.suppressed[notice.kind] += 1

    def flush(self) -> None:
        if self.suppressed:
            _log.warning("notices suppressed", peer=self.peer, counts=dict(self.suppressed))
            self.suppressed.clear()


CLOSED_STREAMS_KEPT = 32


@dataclass(frozen=True, slots=True)
class StreamGap:
    """One client's data stream as the server sent it: packages, and the largest time between two
    consecutive packages (loop time at the write) against the period its recipe asked for."""

    peer: str
    packages: int
    largest_gap_s: float
    period_s: float
    open: bool  # still connected


class _Connection(asyncio.Protocol):
    """One client: bytes to the session, replies back, inputs to the controller."""

    def __init__(self, server: RtdeServer):
        self.server = server
        self.transport: asyncio.Transport | None = None
        self.session: codec.ServerSession | None = None
        self.peer = "?"
        self.start_cycle = 0
        self._idle_handle: asyncio.TimerHandle | None = None
        self._resume_handle: asyncio.TimerHandle | None = None
        self._notices = _NoticeLog(self.peer)
        self._budget_window_s = -1.0
        self._budget_start = 0
        self._budget_setups_start = 0
        self._window_bytes = 0
        self._window_over = False  # this budget window went over (throttled)
        self._over_windows = 0  # budget windows in a row that went over
        self._backlog = b""
        self._discarded = -1  # bytes read and discarded since told and closed (-1: not discarding)
        self.closed = False
        self.roles: frozenset[roles.Role] = frozenset()
        # in a reserved slot without a role (yet): closed at its first setup or after PROBATION_S
        # unless it presents a role's token first; evicted first when a newcomer needs the slot
        self.probation = False
        self.connected_s = 0.0
        self.last_active_s = 0.0  # the last complete package (partial ones do not count)
        self.packages_sent = 0  # data packages the server sent to this connection
        self.packages_refused = 0  # its packages and requests refused or dropped (warning notices)
        self.largest_gap_s = 0.0  # the longest time between two data packages (loop time at the write)
        self.stream_period_s = 0.0  # 1 / the rate of its output recipe
        self._last_sent_s = 0.0
        self._probation_handle: asyncio.TimerHandle | None = None

    def number(self) -> int:
        """The connection's number (1, 2, ... per server, never reused; 0 before it was let in)."""
        return self.session.connection_id if self.session is not None else 0

    def is_observer(self) -> bool:
        return not self.roles and not self.probation

    def idle_s(self, now_s: float) -> float:
        """How long this connection has been idle: no stream, no complete package (0 if streaming)."""
        if self in self.server.streaming:
            return 0.0
        return now_s - self.last_active_s

    def _may_write(self, name: str) -> bool:
        return roles.may_write(self.roles, name)

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        assert isinstance(transport, asyncio.Transport)
        self.transport = transport
        peer = transport.get_extra_info("peername")
        self.peer = f"{peer[0]}:{peer[1]}" if peer else "?"
        self._notices.peer = self.peer
        server = self.server
        refusal = None
        self.roles = server.grants.by_address(peer[0] if peer else "")
        if not server.allowed(peer[0] if peer else ""):
            refusal = "address not in rtde.allowed_clients"
        else:
            self.probation, refusal = server.admit(bool(self.roles))
        if refusal is not None:
            _log.warning("connection refused", peer=self.peer, reason=refusal)
            server.refused[refusal.split(" ", 1)[0]] += 1
            transport.abort()
            self.closed = True
            return
        sock = transport.get_extra_info("socket")
        if sock is not None:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, KERNEL_SEND_BUFFER)
        server.next_id += 1
        self.session = codec.ServerSession(
            server.next_id,
            server.cfg.controller_version,
            server.cfg.base_rate_hz,
            server.ownership,
            may_write=self._may_write,
            shared_inputs=roles.SHARED_INPUTS,
            on_text=self._claim,
        )
        server.connections.add(self)
        loop = asyncio.get_running_loop()
        self.connected_s = self.last_active_s = loop.time()
        self._idle_handle = loop.call_later(server.cfg.idle_timeout_s, self._idle_check)
        if self.probation:
            self._probation_handle = loop.call_later(PROBATION_S, self._probation_check)
        _log.info("client connected", peer=self.peer, connection=self.session.connection_id)

    def _idle_check(self) -> None:
        if self.session is not None and not self.session.setup_done and not self.closed:
            self.drop(f"no recipe set up within rtde.idle_timeout_s={self.server.cfg.idle_timeout_s:g} s")

    def _probation_check(self) -> None:
        self._probation_handle = None
        if self.probation and not self.roles and not self.closed:
            self.drop(self.server.slots_full_reason(), tell=True)

    def data_received(self, data: bytes) -> None:
        if self.closed and self._discarded >= 0 and self.transport is not None:
            # told and closing: what still comes is discarded, but a client that keeps sending
            # is reset at once (reading a flood for the whole grace second would be work without bound)
            self._discarded += len(data)
            if self._discarded > DISCARD_LIMIT:
                self._discarded = -1
                self.server.flooders_reset += 1
                self.transport.abort()
            return
        if self.session is None or self.transport is None or self.closed:
            return
        try:
            self._consume(data)
        except Exception as exc:  # never let one client's bytes take the server down
            _log.error("client dropped after an internal error", peer=self.peer, error=repr(exc))
            self.abort()

    def _consume(self, data: bytes) -> None:
        """Handle ``data`` slice by slice within this connection's budget.

        The budget is per second: ``max_packages_per_s`` packages, ``max_bytes_per_s`` bytes and
        ``max_setups_per_s`` O / I setups, checked before each slice is decoded (a slice is at
        most ``READ_SLICE`` bytes, and a name list too long to fit one is refused unread). A
        client over any of them has the rest of its bytes kept and its reading paused until
        the next second: the kernel buffers fill and TCP slows it down. So a flood costs the
        loop (and the scan, which shares the GIL with it) a bounded amount of work. A client
        over budget ``BUDGET_WINDOWS_BEFORE_CLOSE`` seconds in a row is closed with a text
        message, logged and journaled once (``refused``, ``lacked`` = ``budget``).
        """
        session, transport = self.session, self.transport
        assert session is not None and transport is not None
        cfg = self.server.cfg
        for offset in range(0, len(data), READ_SLICE):
            now = self.server.now()
            if now - self._budget_window_s >= 1.0:
                self._over_windows = self._over_windows + 1 if self._window_over else 0
                self._budget_window_s, self._budget_start = now, session.packages_received
                self._budget_setups_start, self._window_bytes = session.setups_received, 0
                self._window_over = False
            over = self._over_budget(session, cfg)
            if over is not None and self._over_windows >= BUDGET_WINDOWS_BEFORE_CLOSE - 1:
                reason = f"over its budget ({over}) for {BUDGET_WINDOWS_BEFORE_CLOSE} s in a row"
                self.server.refuse(self.peer, "budget", (over,))
                self.drop(reason, tell=True)
                return
            if over is not None:
                self._window_over = True
                self._backlog = data[offset:]
                transport.pause_reading()
                self._resume_handle = asyncio.get_running_loop().call_at(
                    self._budget_window_s + 1.0, self._resume
                )
                self.server.throttled += 1
                return
            before = session.packages_received
            self._window_bytes += min(READ_SLICE, len(data) - offset)
            reply, events = session.receive_data(data[offset : offset + READ_SLICE])
            if session.packages_received != before:
                self.last_active_s = now
            if self.probation:
                if self.roles:
                    self.probation = False  # a role: the reserved slot is its own now
                elif session.setup_done or session.output is not None:
                    self.drop(self.server.slots_full_reason(), tell=True)  # its setup is never answered
                    return
            if reply:
                transport.write(reply)
            for event in events:
                self._handle(event)
            if self.closed:
                return
            if transport.get_write_buffer_size() > REPLY_BUFFER_LIMIT:
                self.drop(f"not reading its replies: over {REPLY_BUFFER_LIMIT} bytes unsent")
                return

    def _over_budget(self, session: codec.ServerSession, cfg: RtdeConfig) -> str | None:
        """Which of this window's budgets is used up (checked before the next slice is decoded)."""
        if session.packages_received - self._budget_start >= cfg.max_packages_per_s:
            return "rtde.max_packages_per_s"
        if self._window_bytes >= cfg.max_bytes_per_s:
            return "rtde.max_bytes_per_s"
        if session.setups_received - self._budget_setups_start >= cfg.max_setups_per_s:
            return "rtde.max_setups_per_s"
        return None

    def _resume(self) -> None:
        self._resume_handle = None
        if self.closed or self.transport is None:
            return
        backlog, self._backlog = self._backlog, b""
        self.transport.resume_reading()
        self.data_received(backlog)

    def _handle(self, event: codec.ServerEvent) -> None:
        server = self.server
        if isinstance(event, codec.InputsWritten):
            operator = "operator" in self.roles
            for notice in server.controller.apply(event.names, event.values, operator=operator):
                server.notice_counts["input_refused"] += 1
                self._count_refused()
                self._notices.log(server.now(), codec.Notice("warning", notice, "input_refused"))
        elif isinstance(event, codec.StreamingChanged):
            session = self.session
            assert session is not None
            if event.started and session.output is not None:
                self.start_cycle = server.cycle + 1
                server.streaming[self] = None
                output = session.output
                _log.info(
                    "streaming started",
                    peer=self.peer,
                    variables=len(output.recipe.names),
                    rate_hz=round(output.rate_hz(server.cfg.base_rate_hz), 3),
                    protocol=session.protocol,
                )
            else:
                server.streaming.pop(self, None)
                _log.info("streaming paused", peer=self.peer)
        elif isinstance(event, codec.Notice):
            server.notice_counts[event.kind] += 1
            if event.level != "info":
                self._count_refused()
            self._notices.log(server.now(), event)
        elif isinstance(event, codec.CloseConnection):
            server.notice_counts["closed"] += 1
            self.drop(event.reason)
        elif isinstance(event, codec.AccessRefused):
            for lacked in ("robot", "operator"):
                names = tuple(n for n in event.names if roles.role_needed(n) == lacked)
                if names:
                    server.refuse(self.peer, lacked, names)

    def _count_refused(self) -> None:
        self.packages_refused += 1
        self.server.packages_refused += 1

    def _claim(self, message: str) -> None:
        """A role claim (``plc-runtime-role ROLE TOKEN``) grants the role if the token is right."""
        claim = roles.parse_claim(message)
        if claim is None:
            self._handle(codec.Notice("info", f"M from client: {message[:200]!r}", "text_message"))
            return
        role, token = claim
        granted = self.server.grants.by_token(role, token)
        if granted is None:
            self._count_refused()
            self.server.refuse(self.peer, role if role in roles.GRANTED_ROLES else "observer", ("token",))
            return
        self.roles = self.roles | {granted}
        _log.info("role granted", peer=self.peer, role=granted, by="token")

    def send_data(self, package: bytes, rate_hz: float) -> None:
        """Queue one data package, or close a client that has stopped reading (never wait)."""
        transport = self.transport
        if transport is None or self.closed:
            return
        cap = max(len(package) * rate_hz * self.server.cfg.send_buffer_s, 2.0 * len(package))
        if transport.get_write_buffer_size() > cap:
            self.drop(f"not reading: over {cap:.0f} bytes (rtde.send_buffer_s of its data) unsent")
            return
        transport.write(package)
        now_s = self.server.now()
        if self.packages_sent:
            self.largest_gap_s = max(self.largest_gap_s, now_s - self._last_sent_s)
        self._last_sent_s = now_s
        self.packages_sent += 1
        self.server.packages_sent += 1
        self.stream_period_s = 1.0 / rate_hz if rate_hz > 0 else 0.0

    def drop(self, reason: str, tell: bool = False) -> None:
        """Close this connection at once (RST) for ``reason``; the others are not touched.

        With ``tell`` the client is first sent ``reason`` as a text message (``M``), then FIN;
        what it still sends is read and discarded (closing the socket while data arrives would
        reset it, and a reset loses the unread message), and a second later it is reset; one
        that sends over ``DISCARD_LIMIT`` meanwhile is reset at once (reading a flood for that
        second would cost the loop work without bound), losing the message.
        """
        if self.closed:
            return
        _log.warning("client closed", peer=self.peer, reason=reason)
        self.server.dropped[reason.split(":", 1)[0]] += 1
        transport = self.transport
        if tell and transport is not None and self.session is not None:
            transport.write(codec.encode_text(self.session.protocol, f"closed: {reason}"))
            transport.write_eof()
            self._discarded = 0
            transport.resume_reading()  # data_received discards what comes (up to DISCARD_LIMIT)
            asyncio.get_running_loop().call_later(1.0, transport.abort)
            self._forget()
            return
        self.abort()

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
        for handle in (self._idle_handle, self._resume_handle, self._probation_handle):
            if handle is not None:
                handle.cancel()
        if self.session is not None:
            self.session.close()
        self._notices.flush()
        self.server.streaming.pop(self, None)
        self.server.connections.discard(self)
        if self.packages_sent:
            self.server.closed_streams.append(self.stream_gap())
            self.server.closed_stream_count += 1

    def stream_gap(self) -> StreamGap:
        return StreamGap(
            self.peer, self.packages_sent, self.largest_gap_s, self.stream_period_s, not self.closed
        )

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
        self.ownership = codec.InputOwnership()
        self.grants = roles.RoleGrants(cfg.roles.robot, cfg.roles.operator)
        self.on_refusal: RefusalSink | None = None  # the daemon journals every refusal
        self.refusals: Counter[str] = Counter()  # by the role lacked
        self.evicted = 0  # idle observers closed for a newcomer
        self.on_fault: Callable[[str, str], None] | None = None  # (kind, phase): the daemon journals it
        self.stall_events: Counter[str] = Counter()  # the stall fallback's starts and ends
        self._stall_logged_s = -1e9
        self.scan_ended = False  # the daemon's scan loop ended on purpose: no stall from here on
        self.scan_gone = False  # the scan will never publish again (its process died): safe from now on
        self.connections: set[_Connection] = set()
        self.streaming: dict[_Connection, None] = {}  # started connections, in start order
        self.next_id = 0
        self.cycle = 0
        self.period_s = 1.0 / cfg.base_rate_hz
        self.stall_s = max(3 * self.period_s, 0.05)
        self.skipped_cycles = 0
        self.stalled_cycles = 0
        self.packages_sent = 0
        self.packages_refused = 0  # of every connection, open or closed (each one's: _Connection)
        self.cycle_errors = 0
        self.throttled = 0  # times a connection's reading was paused for its package budget
        self.flooders_reset = 0  # told, closing clients reset for sending over DISCARD_LIMIT meanwhile
        self.mirror_errors = 0
        self._last_robot = RobotSample()
        self.notice_counts: Counter[str] = Counter()  # by Notice kind, for every connection
        self.dropped: Counter[str] = Counter()  # connections closed by the server, by reason
        self.refused: Counter[str] = Counter()  # connections refused at accept, by rule
        # clients that streamed and are gone, the last CLOSED_STREAMS_KEPT (a reconnecting client
        # must not grow the daemon's memory); closed_stream_count counts them all
        self.closed_streams: deque[StreamGap] = deque(maxlen=CLOSED_STREAMS_KEPT)
        self.closed_stream_count = 0
        self._getters: dict[codec.Recipe, list[Getter]] = {}
        self._networks = [ipaddress.ip_network(n, strict=False) for n in cfg.allowed_clients]
        self._server: asyncio.base_events.Server | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._timer: asyncio.TimerHandle | None = None
        self._next_s = 0.0
        self._last_cycle_s = 0.0
        self._last_notified = -1
        self._scan_offset = 0  # cycles the fallback timer ran ahead of the scan's clock
        self._in_fallback = False
        self.port = cfg.port

    def allowed(self, address: str) -> bool:
        try:
            ip = ipaddress.ip_address(address.split("%")[0])
        except ValueError:
            return False
        if isinstance(ip, ipaddress.IPv6Address) and ip.ipv4_mapped is not None:
            ip = ip.ipv4_mapped  # a dual-stack socket reports IPv4 clients as ::ffff:a.b.c.d
        return any(ip.version == n.version and ip in n for n in self._networks)

    # -- slots ------------------------------------------------------------------------------
    def observer_slots(self) -> int:
        return max(0, self.cfg.max_connections - self.cfg.reserved_slots)

    def slots_full_reason(self) -> str:
        return (
            f"observer slots full: {self.observer_slots()} (rtde.max_connections - rtde.reserved_slots), "
            f"none idle for rtde.idle_timeout_s={self.cfg.idle_timeout_s:g} s"
        )

    def admit(self, has_role: bool) -> tuple[bool, str | None]:
        """Whether a newcomer gets in: (on probation, refusal reason or None).

        Observers get ``observer_slots``; the rest are reserved for connections with a role. A
        newcomer without an address role that finds the observer slots full evicts the observer
        idle longest, if idle for ``idle_timeout_s``; else it gets a reserved slot on probation
        (it must present a token first); a newcomer finding every slot taken evicts the oldest
        connection on probation, then an idle observer, else it is refused.
        """
        full = len(self.connections) >= self.cfg.max_connections
        observers = [c for c in self.connections if c.is_observer()]
        if not has_role and len(observers) < self.observer_slots() and not full:
            return False, None
        if not has_role and self._evict_idle_observer(observers):
            return False, None
        if not full:
            return not has_role, None
        waiting = sorted((c for c in self.connections if c.probation), key=lambda c: c.connected_s)
        if waiting:
            waiting[0].drop("its reserved slot was needed by a newcomer", tell=True)
            return not has_role, None
        if self._evict_idle_observer(observers):
            return not has_role, None
        return False, f"rtde.max_connections={self.cfg.max_connections} reached"

    def _evict_idle_observer(self, observers: list[_Connection]) -> bool:
        now = self.now()
        idle = [(c.idle_s(now), c) for c in observers]
        idle = [(s, c) for s, c in idle if s >= self.cfg.idle_timeout_s]
        if not idle:
            return False
        idle_s, victim = max(idle, key=lambda item: item[0])
        self.evicted += 1
        victim.drop(f"evicted: idle {idle_s:.1f} s while the observer slots were full", tell=True)
        return True

    def refuse(self, peer: str, lacked: str, names: tuple[str, ...]) -> None:
        """A connection asked for what its role may not do: log and journal it."""
        self.refusals[lacked] += 1
        _log.warning("role refused", peer=peer, lacked=lacked, names=list(names[:8]), count=len(names))
        if self.on_refusal is not None:
            self.on_refusal(peer, lacked, names)

    def stream_gaps(self) -> list[StreamGap]:
        """Every client that has been sent data: those gone first (in order), then those connected.
        Read it on the server's loop, or after the loop has stopped."""
        live = [c.stream_gap() for c in self.streaming if c.packages_sent]
        return [*self.closed_streams, *live]

    def now(self) -> float:
        return self._loop.time() if self._loop is not None else 0.0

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
        self.notify_cycle(int(image.t_s * self.cfg.base_rate_hz + 1e-9))

    def notify_cycle(self, cycle: int) -> None:
        """The scan entered RTDE cycle ``cycle`` (a scan process tells it by number); thread-safe."""
        if cycle != self._last_notified and self._loop is not None:
            self._last_notified = cycle
            self._loop.call_soon_threadsafe(self._run_cycle, cycle, False)

    def _on_timer(self) -> None:
        assert self._loop is not None
        now = self._loop.time()
        if (
            self.paced_by_scan
            and not self.scan_gone
            and (self._last_notified < 0 or now - self._last_cycle_s <= self.stall_s)
        ):
            # The scan drives the cycle; only watch for a stall, from its first notification on
            # (the daemon serves before its scan loop starts, and that start is no stall).
            self._next_s = now + self.stall_s / 2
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

    def scan_lost(self) -> None:
        """The scan is gone for good (its process died, or the daemon is shutting down): stream the
        safe state from this cycle on, without waiting for the stall watch. Call it on the loop."""
        self.scan_gone = True
        if self._loop is None:
            return
        if self._timer is not None:
            self._timer.cancel()
        self._next_s = self._loop.time()
        self._on_timer()

    def _stall_changed(self, phase: str) -> None:
        """The stall fallback engages or lets go: journal it (every time), warn (at most once a second).

        Once the scan loop ended on purpose (``scan_ended``, the daemon shutting down) the safe state
        still streams until the clients are closed, but that is no stall to journal or warn of."""
        if self.scan_ended:
            return
        self.stall_events[phase] += 1
        if self.on_fault is not None:
            self.on_fault("scan_stalled", phase)
        now = self.now()
        if now - self._stall_logged_s >= 1.0:
            self._stall_logged_s = now
            _log.warning(
                "scan stalled: streaming the safe state" if phase == "start" else "scan resumed",
                phase=phase,
                stall_s=self.stall_s,
                starts=self.stall_events["start"],
                ends=self.stall_events["end"],
            )

    def view(self, stalled: bool = False) -> CycleView:
        """The snapshot of the current cycle: every field of its packages comes from it."""
        image = self.images()
        if stalled:
            image = forced_safe(image, image.scan, image.t_s, "scan_stalled")
        try:
            robot = self._last_robot = self.robot_mirror(self.controller.scan_inputs)
        except Exception as exc:  # the robot's pose is unknown: keep streaming, as a stop
            self.mirror_errors += 1
            if self.mirror_errors == 1 or self.mirror_errors % 1000 == 0:
                _log.error("robot mirror failed", error=repr(exc), times=self.mirror_errors)
            robot = self._last_robot
            image = forced_safe(image, image.scan, image.t_s, "robot_mirror_failed")
        return CycleView(image, UPTIME_ORIGIN_S + self.cycle * self.period_s, robot, self.cycle)

    def _recipe_getters(self, recipe: codec.Recipe) -> list[Getter]:
        getters = self._getters.get(recipe)
        if getters is None:
            if len(self._getters) >= 64:  # recipes of connections long gone
                self._getters.clear()
            getters = self._getters[recipe] = self.controller.getters(recipe.names)
        return getters

    def _run_cycle(self, cycle: int, stalled: bool) -> None:
        if not stalled and self.paced_by_scan:
            cycle += self._scan_offset
            if self._in_fallback and cycle <= self.cycle:
                # The fallback timer ran ahead of the scan's clock while it stalled: go on from
                # the timer's count, so that timestamps never step back.
                self._scan_offset += self.cycle + 1 - cycle
                cycle = self.cycle + 1
            if self._in_fallback:
                self._stall_changed("end")
            self._in_fallback = False
        elif stalled:
            if not self._in_fallback:
                self._stall_changed("start")
            self._in_fallback = True
        if cycle <= self.cycle:
            return
        if cycle > self.cycle + 1:
            self.skipped_cycles += cycle - self.cycle - 1
        self.cycle = cycle
        if not stalled:
            assert self._loop is not None
            self._last_cycle_s = self._loop.time()
        if not self.streaming:
            return
        view: CycleView | None = None
        packages: dict[tuple[codec.Recipe, int], bytes] = {}
        base_rate_hz = self.cfg.base_rate_hz
        for connection in list(self.streaming):
            session = connection.session
            output = session.output if session is not None else None
            if session is None or output is None or (cycle - connection.start_cycle) % output.divider:
                continue
            key = (output.recipe, session.protocol)
            try:
                if view is None:
                    view = self.view(stalled)
                package = packages.get(key)
                if package is None:
                    values = self.controller.values(self._recipe_getters(output.recipe), view)
                    package = packages[key] = codec.encode_data(output.recipe, session.protocol, values)
                connection.send_data(package, output.rate_hz(base_rate_hz))
            except Exception as exc:  # a bug must cost one client, never the stream of the others
                self.cycle_errors += 1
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
        _log.info(
            "rtde closed",
            cycles=self.cycle,
            packages_sent=self.packages_sent,
            skipped_cycles=self.skipped_cycles,
            stalled_cycles=self.stalled_cycles,
            scan_offset_cycles=self._scan_offset,
            notices=dict(self.notice_counts),
            throttled=self.throttled,
            flooders_reset=self.flooders_reset,
            mirror_errors=self.mirror_errors,
            dropped=dict(self.dropped),
            refused=dict(self.refused),
            role_refusals=dict(self.refusals),
            evicted=self.evicted,
        )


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
