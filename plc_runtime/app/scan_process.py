"""The scan as a process of its own (the real-time island): the fork, the scan process's loop, and the
daemon's side of the shared image, RTDE inputs, statistics and journal pipe.

The scan process owns the devices, the program, the journal's diff and the executor; it shares no
interpreter lock with the RTDE server, the journal writer, the status line or the plant interfaces,
which stay in the daemon (docs/architecture.md, "The scan process"). What crosses:

- daemon -> scan: every new ``RtdeInputs`` (packed flat into a shared ``Channel``, read once at the
  start of each scan; Reset edges are counts in it, so a short pulse is not lost); a "go" byte.
- scan -> daemon: each published ``OutputImage`` (a ``Channel``; a byte on the notify pipe when a
  new RTDE cycle is due, which paces the RTDE server as the in-process scan does), the image pair
  (output and input) the plant interfaces and the status line read (every ``PAIR_EVERY_S``), the
  statistics (counted in shared memory), and the journal lines (pickled batches on a pipe the
  daemon's journal writer drains: the file, its fsyncs and the HMI's tail stay in one process).

The scan process does its publishing in the slack of the period, after the scan and before it
sleeps (``_IslandClock``): serialising an image is no part of the scan's execution time, and a
write to a pipe never blocks it (a full pipe keeps the bytes for the next period).
"""

from __future__ import annotations

import asyncio
import contextlib
import ctypes
import gc
import multiprocessing
import multiprocessing.connection
import os
import pickle
import resource
import signal
import struct
import sys
import threading
import time
import traceback
from collections import Counter, deque
from collections.abc import Callable
from typing import Any

from plc_runtime.app import log
from plc_runtime.config.cell import CellConfig
from plc_runtime.config.scenario import ScenarioConfig
from plc_runtime.faults.link_loss import LinkLossController
from plc_runtime.image import InputImage, OutputImage, RobotGeometry
from plc_runtime.journal import Event, JournalWriter
from plc_runtime.logic import kernels
from plc_runtime.robot.mirror import RobotMirror
from plc_runtime.rtde.controller import ControllerState, RtdeInputs
from plc_runtime.rtde.server import RtdeServer
from plc_runtime.scan.clock import MonotonicClock
from plc_runtime.scan.cycle import CellCycle
from plc_runtime.scan.shared import (
    GEOMETRY_BYTES,
    INPUTS_BYTES,
    Channel,
    SharedRegion,
    SharedStats,
    pack_geometry,
    pack_inputs,
    region_size,
    unpack_geometry,
    unpack_inputs,
)
from plc_runtime.scan.stats import ScanStats
from plc_runtime.wiring import build_scan

_log = log.get("scan_process")

PAIR_EVERY_S = 0.02  # the image pair for the plant interfaces and the status line: 50 Hz
GC_EVERY_S = 5.0  # a young-generation collection in the slack this often (automatic GC is off)
GC_SLACK_NS = 1_000_000  # ... and only when this much of the period is left
PAIR_SLACK_NS = 500_000  # the image pair is serialised only when this much of the period is left
PREPARE_SLACK_NS = 700_000  # the next scan's device frames are made ahead only when this much is left
STOP_GRACE_S = 10.0  # asked to stop, the scan process gets this long before it is killed
PARENT_CHECK_SCANS = 250  # how often the scan process looks whether the daemon is still there
IMAGE_CAPACITY = 64 * 1024
PAIR_CAPACITY = 1024 * 1024
_IMAGE_HEAD = struct.Struct("<Qq")  # published_ns, scan
_FRAME = struct.Struct("<I")  # the journal pipe: length, then a pickled (kind, payload)
_CYCLE = struct.Struct("<q")  # the notify pipe: the RTDE cycle the scan entered
_ENDED = -1  # on the notify pipe: the scan loop ended on purpose (asked to, or its duration)
_GO = b"g"


class ScanProcessError(Exception):
    """The scan process could not start (it died, or published no first image in time)."""


# -- the scan process's side --------------------------------------------------------------------


class _PipeJournal(JournalWriter):
    """The scan process's journal: batches pickled onto the daemon's pipe in the slack, never blocking."""

    def __init__(self, fd: int):  # no file of its own: the daemon's writer has it
        self._fd = fd
        self._pending: list[tuple[str, Any]] = []
        self._backlog = b""
        self.lines = 0
        self.taps = []
        self.recent = deque(maxlen=1)

    def record(self, events: list[Event]) -> None:
        if events:
            self._pending.append(("events", events))
            self.lines += len(events)

    def send(self, kind: str, payload: Any) -> None:
        self._pending.append((kind, payload))

    def flush(self) -> None:
        """Write what is pending as far as the pipe takes it now; the rest waits for the next call."""
        for item in self._pending:
            data = pickle.dumps(item, pickle.HIGHEST_PROTOCOL)
            self._backlog += _FRAME.pack(len(data)) + data
        self._pending.clear()
        if self._backlog:
            try:
                written = os.write(self._fd, self._backlog)
            except BlockingIOError:
                return
            self._backlog = self._backlog[written:]

    def close(self) -> None:
        self.flush()
        os.set_blocking(self._fd, True)
        while self._backlog:
            written = os.write(self._fd, self._backlog)
            self._backlog = self._backlog[written:]
        os.close(self._fd)


class _SharedInputs(LinkLossController):
    """The scan process's controller state: ``scan_inputs`` are the daemon's latest, from shared memory,
    with a lost link's heartbeat frozen as in the daemon (faults/link_loss.py); the robot's geometry
    the daemon's mirror computed for them goes to this process's mirror (``RobotMirror.adopt``), so
    the scan's geometry source finds it made, for the inputs and for a lost link's copy of them."""

    def __init__(self, channel: Channel, constants: dict[str, Any], mirror: RobotMirror):
        self._channel = channel
        self._number = 0
        self._mirror = mirror
        super().__init__(constants)

    @property
    def scan_inputs(self) -> RtdeInputs:
        got = self._channel.read(self._number, tries=2)  # a write in progress: the previous ones
        if got is not None:
            self._number = got[0]
            self._inputs = unpack_inputs(got[1][:INPUTS_BYTES])
            geometry = unpack_geometry(got[1][INPUTS_BYTES:])
            if geometry is not None:
                self._mirror.adopt(self._inputs, geometry)
        return super().scan_inputs

    @scan_inputs.setter
    def scan_inputs(self, value: RtdeInputs) -> None:
        self._inputs = value


class _IslandClock(MonotonicClock):
    """The monotonic clock, doing the period's deferred work (``slack``) before it sleeps."""

    def __init__(self, spin_ns: int):
        super().__init__(spin_ns)
        self.slack: Callable[[int], None] = lambda deadline_ns: None

    def sleep_until_ns(self, deadline_ns: int) -> None:
        self.slack(deadline_ns)
        super().sleep_until_ns(deadline_ns)


class _Publisher:
    """What the scan process does in each period's slack: publish, notify, journal, collect."""

    def __init__(
        self,
        cfg: CellConfig,
        cell: CellCycle,
        channels: tuple[Channel, Channel],
        notify_fd: int,
        journal: _PipeJournal,
        shared: SharedStats,
        controller: _SharedInputs,
        next_scan_ns: Callable[[], int],
    ):
        self.cell = cell
        self.next_scan_ns = next_scan_ns  # the time of the scan the period's slack precedes
        self.image, self.pair = channels
        self.notify_fd = notify_fd
        self.journal = journal
        self.shared = shared
        self.controller = controller
        self.base_rate_hz = cfg.rtde.base_rate_hz
        self.pair_every = max(1, round(PAIR_EVERY_S / cfg.scan.period_s))
        self.gc_every = max(1, round(GC_EVERY_S / cfg.scan.period_s))
        self.parent = os.getppid()
        self.pending = False
        self.pair_due = False
        self.publications = 0
        self.periods = 0
        self.collections = 0
        self.collected = 0
        self.parent_gone = False
        self.prepared = 0  # periods whose slack made the next scan's device frames
        self.unprepared = 0  # ... and those that had too little left (the scan makes them itself)
        self._cycle = -1

    def on_publish(self, output: OutputImage) -> None:
        self.pending = True

    def publish(self, final: bool = False) -> None:
        cell = self.cell
        output = cell.latest
        if output is None:
            return
        self.pending = False
        self.image.write(
            _IMAGE_HEAD.pack(cell.published_ns, output.scan) + pickle.dumps(output, pickle.HIGHEST_PROTOCOL)
        )
        if self.publications % self.pair_every == 0:
            self.pair_due = True
        if final:
            self.publish_pair()
        self.publications += 1
        self.shared.set_time_at_level(cell.time_at_level_s)
        self.shared.link_lost = self.controller.link_lost
        cycle = int(output.t_s * self.base_rate_hz + 1e-9)
        if cycle != self._cycle:
            self._cycle = cycle
            # a full pipe: the daemon has not read the last 8192 cycles (it counts them as skipped)
            with contextlib.suppress(BlockingIOError):
                os.write(self.notify_fd, _CYCLE.pack(cycle))

    def publish_pair(self) -> None:
        cell = self.cell
        self.pair.write(pickle.dumps((cell.latest, cell.latest_input), pickle.HIGHEST_PROTOCOL))
        self.pair_due = False

    def slack(self, deadline_ns: int) -> None:
        if self.pending:
            self.publish()
        # the pair (about 0.1 ms to serialise) waits a period when a long scan left too little
        if self.pair_due and deadline_ns - time.perf_counter_ns() > PAIR_SLACK_NS:
            self.publish_pair()
        self.journal.flush()
        self.periods += 1
        if self.periods % self.gc_every == 0 and deadline_ns - time.perf_counter_ns() > GC_SLACK_NS:
            self.collections += 1
            self.collected += gc.collect(1)
        if self.periods % PARENT_CHECK_SCANS == 0 and os.getppid() != self.parent:
            self.parent_gone = True  # the daemon died: nobody serves these outputs any more
        # last: what is left of the slack makes the simulated devices' next frames (a camera frame
        # about 0.3 ms, a scanner's 0.1 ms), which would otherwise count in that scan's execution
        if deadline_ns - time.perf_counter_ns() > PREPARE_SLACK_NS:
            self.prepared += 1
            self.cell.prepare(self.next_scan_ns())
        else:
            self.unprepared += 1


def _die_with_parent() -> None:
    """Linux: the kernel kills this process when the daemon dies (PR_SET_PDEATHSIG)."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, int(signal.SIGKILL), 0, 0, 0)  # PR_SET_PDEATHSIG = 1
    except (OSError, AttributeError):
        pass


def fifo(priority: int, key: str) -> str:
    """SCHED_FIFO at ``priority`` for the calling thread, if it may (``key`` names the setting)."""
    if priority <= 0:
        return f"normal scheduling ({key} 0)"
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (OSError, AttributeError) as exc:
        return f"normal scheduling (SCHED_FIFO {priority} refused: {exc})"
    return f"SCHED_FIFO {priority}"


def camera_kernels(cfg: CellConfig) -> str:
    """How this process computes the camera's whole-arm distance ("" without a camera), once the
    program is built (it loads the kernels: logic/kernels.py)."""
    if not cfg.camera.enabled:
        return ""
    compiled = kernels.loaded()
    if compiled is None:
        return "camera distance: numpy (the jit extra is not installed: about 2x slower scans)"
    return f"camera distance: compiled ({compiled.version})"


def realtime_setup(priority: int, cpu: int) -> list[str]:
    """Real-time scheduling, locked memory and CPU affinity for this process, as far as it may have
    them; returns what it got, one phrase each (the daemon prints them)."""
    got = [fifo(priority, "scan.process_priority")]
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        soft, _ = resource.getrlimit(resource.RLIMIT_MEMLOCK)
        # MCL_FUTURE only where nothing can then refuse an allocation (root, or no limit)
        flags = 1 | 2 if os.geteuid() == 0 or soft == resource.RLIM_INFINITY else 1
        if libc.mlockall(flags) == 0:
            got.append("memory locked" + (" (current and future)" if flags == 3 else " (current pages)"))
        else:
            got.append(f"memory not locked ({os.strerror(ctypes.get_errno())})")
    except (OSError, AttributeError) as exc:
        got.append(f"memory not locked ({exc})")
    if cpu >= 0:
        try:
            os.sched_setaffinity(0, {cpu})
            got.append(f"pinned to CPU {cpu}")
        except (OSError, AttributeError) as exc:
            got.append(f"not pinned to CPU {cpu} ({exc})")
    return got


def _scan_main(
    daemon: ScanProcess,
    fds: tuple[int, int, int],
    close_fds: tuple[int, ...],
) -> None:
    """The scan process: build the scan, publish the first image, wait for "go", run, exit."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C reaches the whole group: the daemon decides
    _die_with_parent()
    control_fd, notify_fd, journal_fd = fds
    for fd in close_fds:
        os.close(fd)
    os.set_blocking(notify_fd, False)
    os.set_blocking(journal_fd, False)
    journal = _PipeJournal(journal_fd)
    code = 0
    try:
        cfg = daemon.cfg
        controller = _SharedInputs(daemon.inputs_channel, daemon.controller.constants, daemon.mirror)
        clock = _IslandClock(spin_ns=round(cfg.scan.spin_s * 1e9))
        scan = build_scan(
            cfg,
            daemon.scenario,
            clock=clock,
            journal=journal,
            stall=time.sleep,
            controller=controller,
            on_link=controller.set_link_lost,
            geometry=daemon.mirror.geometry,
        )
        executor = scan.executor
        executor.stats = daemon.stats
        publisher = _Publisher(
            cfg,
            scan.cell,
            (daemon.image_channel, daemon.pair_channel),
            notify_fd,
            journal,
            daemon.shared,
            controller,
            next_scan_ns=lambda: executor.tick * executor.period_ns,
        )
        scan.cell.on_publish = publisher.on_publish
        signal.signal(signal.SIGTERM, lambda signum, frame: executor.stop())
        # locked memory and the priority before the first scan: its first allocations are the slow ones
        got = realtime_setup(cfg.scan.process_priority, cfg.scan.cpu)
        gc.collect()
        gc.freeze()  # what start-up built is never collected
        frozen = gc.get_freeze_count()
        gc.disable()  # the scan makes no cyclic garbage; a young collection runs in the slack instead
        executor.run(max_scans=1)  # the first image exists before anyone can connect
        publisher.publish(final=True)
        journal.flush()
        if os.read(control_fd, 1) != _GO:
            raise SystemExit(0)  # the daemon did not start (or died): nothing to run
        report = [*got, f"gc: {frozen} objects frozen, automatic collection off", camera_kernels(cfg)]
        journal.send("report", [line for line in report if line])
        clock.slack = publisher.slack
        executor.run(until_t_s=daemon.duration_s, should_stop=lambda: publisher.parent_gone)
        publisher.publish(final=True)
        with contextlib.suppress(BlockingIOError):  # the end, on purpose: the RTDE side takes over now
            os.write(notify_fd, _CYCLE.pack(_ENDED))
        collected = f"gc: {publisher.collections} collections in the slack, {publisher.collected} freed"
        prepared = (
            f"devices: the next scan's frames made in the slack of {publisher.prepared} periods "
            f"({publisher.unprepared} had too little left)"
        )
        journal.send("report", [f"{collected}; {prepared}"])  # the daemon prints the last report
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else 1
    except BaseException:  # the daemon sees the exit code; the traceback goes to its stderr
        traceback.print_exc(file=sys.stderr)
        code = 1
    try:
        journal.close()
    finally:
        os._exit(code)


# -- the daemon's side --------------------------------------------------------------------------


class ScanProcess:
    """The daemon's handle on its scan process: the shared image, inputs and stats, and the pipes.

    Create it and call ``start`` before any thread exists (the fork copies only the calling thread).
    It reads like a ``CellCycle`` for the daemon: ``latest``, ``latest_input``, ``published_ns``,
    ``transitions``, ``time_at_level_s``, and ``stats``.
    """

    def __init__(
        self,
        cfg: CellConfig,
        scenario: ScenarioConfig | None,
        controller: ControllerState,
        mirror: RobotMirror,
        duration_s: float | None,
    ):
        self.cfg = cfg
        self.scenario = scenario
        self.controller = controller
        self.mirror = mirror
        self.duration_s = duration_s
        region = SharedRegion(region_size([IMAGE_CAPACITY, PAIR_CAPACITY, INPUTS_BYTES + GEOMETRY_BYTES]))
        self.image_channel = Channel(region, IMAGE_CAPACITY)
        self.pair_channel = Channel(region, PAIR_CAPACITY)
        self.inputs_channel = Channel(region, INPUTS_BYTES + GEOMETRY_BYTES)
        self.shared = SharedStats(region)
        self.stats: ScanStats = self.shared.stats
        self.transitions: Counter[str] = Counter()
        self.reports: list[str] = []
        self.process: multiprocessing.process.BaseProcess | None = None
        self._image: tuple[int, int, OutputImage | None] = (0, 0, None)  # number, published_ns, image
        self._pair: tuple[int, OutputImage | None, InputImage | None] = (0, None, None)
        self._inputs_lock = threading.Lock()  # the RTDE loop and the HMI both apply inputs
        self._packed_geometry: tuple[RobotGeometry | None, bytes] = (None, b"")
        self._journal: JournalWriter | None = None
        self._buffer = b""
        self._notified = b""
        self._fds: dict[str, int] = {}
        self._stop_requested = False
        self.ended = ""  # how the scan process ended, once ``close`` has reaped it (``exit_text``)

    # -- start -----------------------------------------------------------------------------------
    def start(self) -> None:
        control_r, control_w = os.pipe()
        notify_r, notify_w = os.pipe()
        journal_r, journal_w = os.pipe()
        self.write_inputs(self.controller.scan_inputs)
        self.controller.on_inputs = self.write_inputs
        context = multiprocessing.get_context("fork")
        self.process = context.Process(
            target=_scan_main,
            args=(self, (control_r, notify_w, journal_w), (control_w, notify_r, journal_r)),
            name="plc-runtime-scan",
        )
        self.process.start()
        for fd in (control_r, notify_w, journal_w):
            os.close(fd)
        os.set_blocking(notify_r, False)
        os.set_blocking(journal_r, False)
        self._fds = {"control": control_w, "notify": notify_r, "journal": journal_r}

    @property
    def pid(self) -> int:
        return (self.process.pid or 0) if self.process is not None else 0

    def process_alive(self) -> bool:
        return self.process is not None and self.process.is_alive()

    def wait_first_image(self, timeout_s: float) -> None:
        assert self.process is not None
        deadline = time.monotonic() + timeout_s
        while self.image_channel.published() == 0:
            if not self.process.is_alive():
                raise ScanProcessError(f"the scan process exited before its first scan ({self.exit_text()})")
            if time.monotonic() > deadline:
                raise ScanProcessError(f"the scan process published no first image within {timeout_s:g} s")
            time.sleep(0.005)

    def attach(self, server: RtdeServer, journal: JournalWriter, loop: asyncio.AbstractEventLoop) -> None:
        """Drain the notify and journal pipes on ``loop`` (call it on that loop)."""
        self._journal = journal
        loop.add_reader(self._fds["notify"], self._on_notify, server, loop)
        loop.add_reader(self._fds["journal"], self._on_journal, loop)
        self._on_journal(loop)  # the first scan's lines

    def go(self) -> None:
        os.write(self._fds["control"], _GO)

    # -- what the daemon reads -------------------------------------------------------------------
    @property
    def latest(self) -> OutputImage | None:
        number, _, image = self._image
        got = self.image_channel.read(number)
        if got is None:
            return image
        published_ns, _ = _IMAGE_HEAD.unpack_from(got[1])
        fresh: OutputImage = pickle.loads(got[1][_IMAGE_HEAD.size :])
        self._image = (got[0], published_ns, fresh)
        return fresh

    @property
    def published_ns(self) -> int:
        self.latest  # noqa: B018 (refreshes the cached image and its time)
        return self._image[1]

    def _refresh_pair(self) -> None:
        got = self.pair_channel.read(self._pair[0])
        if got is not None:
            output, inputs = pickle.loads(got[1])
            self._pair = (got[0], output, inputs)

    @property
    def pair_output(self) -> OutputImage | None:
        """The output of the last image pair (the same scan as ``latest_input``)."""
        self._refresh_pair()
        return self._pair[1]

    @property
    def latest_input(self) -> InputImage | None:
        self._refresh_pair()
        return self._pair[2]

    @property
    def time_at_level_s(self) -> dict[str, float]:
        return self.shared.time_at_level()

    def write_inputs(self, inputs: RtdeInputs) -> None:
        """The inputs for the scan, and the robot's geometry for their joints: the forward kinematics
        and the capsules of new joints are done here, once per input package that brings them, not in
        a scan (the mirror is the scan process's own, forked: the same geometry, bit for bit)."""
        with self._inputs_lock:  # the lock also keeps the mirror's pin data to one thread
            geometry = self.mirror.geometry(inputs, 0.0)  # kept while the joints stay the same
            if geometry is not self._packed_geometry[0]:
                self._packed_geometry = (geometry, pack_geometry(geometry))
            self.inputs_channel.write(pack_inputs(inputs) + self._packed_geometry[1])

    # -- the loop's readers ----------------------------------------------------------------------
    def _on_notify(self, server: RtdeServer, loop: asyncio.AbstractEventLoop) -> None:
        try:
            data = os.read(self._fds["notify"], 4096)
        except BlockingIOError:
            return
        if not data:
            loop.remove_reader(self._fds["notify"])
            return
        data, self._notified = self._notified + data, b""
        whole = len(data) - len(data) % _CYCLE.size
        self._notified = data[whole:]
        if isinstance(self.controller, LinkLossController):
            self.controller.link_lost = self.shared.link_lost  # the RTDE mirror sees the scan's heartbeat
        for (cycle,) in _CYCLE.iter_unpack(data[:whole]):
            if cycle == _ENDED:
                server.scan_ended = True  # no stall: the safe state streams from now until the close
                server.scan_lost()
            else:
                server.notify_cycle(cycle)  # each in turn, as the in-process scan asks: none is skipped

    def _on_journal(self, loop: asyncio.AbstractEventLoop) -> None:
        fd = self._fds["journal"]
        while True:
            try:
                data = os.read(fd, 1 << 16)
            except BlockingIOError:
                break
            if not data:
                loop.remove_reader(fd)
                break
            self._buffer += data
        self._take_frames()

    def _take_frames(self) -> None:
        buffer = self._buffer
        offset = 0
        while len(buffer) - offset >= _FRAME.size:
            (size,) = _FRAME.unpack_from(buffer, offset)
            if len(buffer) - offset - _FRAME.size < size:
                break
            start = offset + _FRAME.size
            kind, payload = pickle.loads(buffer[start : start + size])
            offset = start + size
            if kind == "events":
                for event in payload:
                    if event["event"] == "transition":
                        self.transitions[event["what"]] += 1
                if self._journal is not None:
                    self._journal.record(payload)
            elif kind == "report":
                self.reports.extend(payload)
        self._buffer = buffer[offset:]

    # -- the end ---------------------------------------------------------------------------------
    def request_stop(self) -> None:
        """Ask the scan process to end after its current scan (safe from a signal handler)."""
        self._stop_requested = True

    def wait(self, until_monotonic_s: float | None, on_death: Callable[[], None]) -> bool:
        """Block until the scan process has ended (asked to, or at its duration's end); True if it
        died instead. When it dies, ``on_death`` runs once, and the daemon then keeps serving the
        safe state until it is asked to stop or ``until_monotonic_s`` passes."""
        process = self.process
        assert process is not None
        asked_s: float | None = None
        while True:
            if self._stop_requested and asked_s is None:
                asked_s = time.monotonic()
                os.kill(process.pid or 0, signal.SIGTERM)
            elif asked_s is not None and time.monotonic() - asked_s > STOP_GRACE_S:
                process.kill()  # stopped (SIGSTOP) or stuck: it cannot end on its own
            multiprocessing.connection.wait([process.sentinel], timeout=0.05)
            if process.exitcode is None:
                continue
            if process.exitcode == 0:
                return False
            on_death()
            while not self._stop_requested and (
                until_monotonic_s is None or time.monotonic() < until_monotonic_s
            ):
                time.sleep(0.05)
            return True

    def exit_text(self) -> str:
        code = self.process.exitcode if self.process is not None else None
        if code is None:
            return "running"
        if code < 0:
            return f"killed by {signal.Signals(-code).name}"
        return f"exit code {code}"

    def close(self) -> None:
        """Stop the scan process if it still runs, drain its last journal lines, close the pipes."""
        process = self.process
        if "control" in self._fds:
            # a scan process still waiting for "go" (a start that failed) reads the end of the pipe
            # and exits at once; SIGTERM would not wake its blocking read
            os.close(self._fds.pop("control"))
        if process is not None and process.is_alive():
            os.kill(process.pid or 0, signal.SIGTERM)
            process.join(10.0)
            if process.is_alive():
                process.kill()
                process.join(5.0)
        if self._fds:
            self.controller.on_inputs = None
            fd = self._fds["journal"]
            while True:  # the lines written before the end (the daemon's loop may have stopped)
                try:
                    data = os.read(fd, 1 << 16)
                except BlockingIOError:
                    break
                if not data:
                    break
                self._buffer += data
            self._take_frames()
            for fd in self._fds.values():
                os.close(fd)
            self._fds = {}
        if process is not None:
            self.ended = self.exit_text()
            process.close()
