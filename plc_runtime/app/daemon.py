"""The real-time daemon's composition root: scan process (or thread), RTDE server thread, journal, signals.

The scan runs in a process of its own (``scan.process``, app/scan_process.py) or on the main
thread, against the monotonic clock; the RTDE server runs an asyncio loop on a second thread and
only reads the image the scan published last; the journal writes on a third. SIGINT / SIGTERM
end the scan loop, then RTDE clients get an orderly close, the journal is flushed and fsync'd,
and the summary is printed. A scan process that dies leaves the outputs safe: the RTDE side
streams the safe state at once, the journal gets a ``scan_process`` fault line, and the daemon
serves that until it is stopped, then exits with ``scan_lost`` set (docs/architecture.md).
"""

from __future__ import annotations

import asyncio
import gc
import os
import signal
import sys
import threading
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import NoReturn, Protocol, TextIO

from plc_runtime.app import log
from plc_runtime.app.collector import CollectorStats, collect_every
from plc_runtime.app.plant import PlantError, PlantInterfaces, PlantOptions
from plc_runtime.app.robot_process import RobotProcess
from plc_runtime.app.scan_process import ScanProcess, ScanProcessError, camera_kernels, fifo
from plc_runtime.app.status import status_line, stream_lines, summary_lines
from plc_runtime.config.cell import CellConfig
from plc_runtime.config.scenario import ScenarioConfig
from plc_runtime.faults.link_loss import LinkLossController
from plc_runtime.image import InputImage, OutputImage
from plc_runtime.io.psenscan.transport import HostLink, close_links, open_links
from plc_runtime.journal import JournalWriter, fault_at, refusal_at
from plc_runtime.ops.published import Published
from plc_runtime.robot.mirror import RobotMirror, controller_constants
from plc_runtime.rtde.controller import ControllerState
from plc_runtime.rtde.roles import TokenError, default_token_path, remove_tokens, write_tokens
from plc_runtime.rtde.server import LoopThread, RtdeServer
from plc_runtime.scan.clock import MonotonicClock
from plc_runtime.scan.cycle import CellCycle
from plc_runtime.scan.executor import ScanExecutor
from plc_runtime.scan.stats import ScanStats
from plc_runtime.wiring import ObserverFactory, build_scan

_log = log.get("daemon")


@dataclass
class DaemonResult:
    stats: ScanStats
    transitions: dict[str, int]
    journal_path: Path
    scan_lost: bool = False  # the scan process died: the outputs were held safe until the end


class ScanView(Protocol):
    """What the daemon reads of its scan, in its own process (``CellCycle``) or another (``ScanProcess``)."""

    @property
    def latest(self) -> OutputImage | None: ...
    @property
    def latest_input(self) -> InputImage | None: ...
    @property
    def published_ns(self) -> int: ...
    @property
    def transitions(self) -> Counter[str]: ...
    @property
    def time_at_level_s(self) -> dict[str, float]: ...


class Daemon:
    """One cell, live: ``run()`` blocks until the duration ends or a signal arrives."""

    def __init__(
        self,
        cfg: CellConfig,
        scenario: ScenarioConfig | None = None,
        journal_path: str | None = None,
        duration_s: float | None = None,
        out: TextIO | None = None,
        status_interval_s: float = 0.25,
        executor_class: type[ScanExecutor] = ScanExecutor,
        robot: RobotProcess | None = None,
        observers: ObserverFactory | None = None,
        plant: PlantOptions | None = None,
        token_file: str | None = None,
    ):
        self.cfg = cfg
        self.scenario = scenario
        self.journal_path = Path(journal_path or cfg.journal.path)
        self.duration_s = duration_s if duration_s is not None else (scenario.length_s if scenario else None)
        self.out = out if out is not None else sys.stdout
        self.status_interval_s = status_interval_s
        self.executor_class = executor_class
        self.observers = observers  # around each scan, after the fault injector (a recorder)
        self.robot = robot  # started once the daemon serves, stopped before RTDE closes
        # with a scenario, robot_link_loss freezes the heartbeat the scan reads (faults/link_loss.py)
        constants = controller_constants(cfg)
        self.controller: ControllerState = (
            LinkLossController(constants) if scenario else ControllerState(constants)
        )
        self.mirror = RobotMirror(cfg)  # forward kinematics of the robot client's joints
        self.journal: JournalWriter | None = None
        self.cycle: CellCycle | None = None
        self.executor: ScanExecutor | None = None
        self.server: RtdeServer | None = None
        self.serving = threading.Event()
        self.psenscan_startup_s = 2.0  # how long the first scan waits for network scanners' first frames
        self.plant_options = plant or PlantOptions()  # HMI, metrics, OPC UA, Modbus, notify (app/plant.py)
        self.plant: PlantInterfaces | None = None
        self.token_file = token_file  # default: per host and port (rtde/roles.py)
        self.token_path: Path | None = None
        self.scan_process: ScanProcess | None = None  # the scan's own process (scan.process)
        self.scan_lost = False
        self.collector = CollectorStats()  # the full collections that keep CPython's free lists short

    def island_refusal(self) -> str | None:
        """Why this run keeps the scan on the daemon's main thread (None: it gets a process of its own)."""
        if not self.cfg.scan.process:
            return "scan.process is false"
        if self.observers is not None:
            return "an observer of each scan runs in the daemon (a recorder, --record)"
        if self.executor_class is not ScanExecutor:
            return f"a custom executor ({self.executor_class.__name__})"
        if any(scanner.type == "psenscan" for scanner in self.cfg.scanners):
            return "network PSENscan scanners feed the scan from the daemon's receiving loop"
        return None

    def _view(self) -> ScanView:
        view: ScanView | None = self.scan_process if self.scan_process is not None else self.cycle
        assert view is not None
        return view

    def _stats(self) -> ScanStats:
        if self.scan_process is not None:
            return self.scan_process.stats
        assert self.executor is not None
        return self.executor.stats

    def _latest(self) -> OutputImage:
        latest = self._view().latest
        assert latest is not None
        return latest

    def _shown(self) -> tuple[OutputImage | None, InputImage | None]:
        """The output and input image of one scan, for the status line and the plant interfaces."""
        if self.scan_process is not None:
            return self.scan_process.pair_output, self.scan_process.latest_input
        assert self.cycle is not None
        return self.cycle.latest, self.cycle.latest_input

    def published(self) -> Published:
        """What the plant interfaces read: the references the scan publishes, never its working state."""
        assert self.journal is not None
        view, journal = self._view(), self.journal
        return Published(
            cfg=self.cfg,
            output=lambda: self._shown()[0],
            input=lambda: self._shown()[1],
            published_ns=lambda: view.published_ns,
            stats=self._stats(),
            transitions=view.transitions,
            journal_tail=lambda: list(journal.recent),
            journal_lines=lambda: journal.lines,
            server=self.server,
            controller=self.controller,
        )

    def _write_tokens(self, port: int, loop_thread: LoopThread) -> None:
        assert self.server is not None and self.journal is not None
        try:
            self.token_path = Path(self.token_file or default_token_path(self.cfg.rtde.host, port))
            write_tokens(self.token_path, self.server.grants.tokens)
        except TokenError as exc:
            loop_thread.run(self.server.close())
            loop_thread.stop()
            if self.scan_process is not None:
                self.scan_process.close()
            self.journal.close()
            raise DaemonError(str(exc)) from None

    def _journal_fault(self, kind: str, phase: str, **details: str) -> None:
        latest = self._view().latest if self.cycle is not None or self.scan_process is not None else None
        if self.journal is not None and latest is not None:
            self.journal.record(
                [fault_at(latest.scan, latest.t_s, kind, phase, **(details or {"device": "rtde"}))]
            )

    def _journal_refusal(self, peer: str, lacked: str, names: tuple[str, ...]) -> None:
        latest = self._view().latest if self.cycle is not None or self.scan_process is not None else None
        if self.journal is not None and latest is not None:
            self.journal.record([refusal_at(latest.scan, latest.t_s, peer, lacked, names)])

    def stop(self) -> None:
        if self.scan_process is not None:
            self.scan_process.request_stop()
        if self.executor is not None:
            self.executor.stop()

    @staticmethod
    def _close_links(thread: LoopThread | None, links: list[HostLink]) -> None:
        """Stop the network scanners (a stop request each) and their loop, on a failed start."""
        if thread is not None:
            thread.run(close_links(links))
            thread.stop()

    @staticmethod
    def _raise_priority(priority: int) -> None:
        """SCHED_FIFO for the scan thread only: called after the helper threads exist, so they keep
        normal scheduling (a helper inheriting FIFO would compete with the scan)."""
        if priority <= 0:
            return
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
            _log.info("scan thread real-time", policy="SCHED_FIFO", priority=priority)
        except (OSError, AttributeError) as exc:
            _log.warning("scan thread keeps normal scheduling", reason=str(exc), wanted=priority)

    async def _status_loop(self) -> None:
        tty = self.out.isatty()
        last_plain = 0.0
        while True:
            await asyncio.sleep(self.status_interval_s)
            if not tty and time.monotonic() - last_plain < 1.0:
                continue  # a plain line once a second: no line built that nobody sees
            output, inputs = self._shown()
            stats = self._stats()
            line = status_line(
                output,
                stats.scans,
                inputs,
                self.controller.inputs.speed_slider,
                stats,
                self.server.stream_gaps() if self.server is not None else (),
            )
            if tty:
                self.out.write("\r\033[K" + line)
            else:
                last_plain = time.monotonic()
                self.out.write(line + "\n")
            self.out.flush()

    def run(
        self, install_signals: bool = True, on_serving: Callable[[int], None] | None = None
    ) -> DaemonResult:
        cfg = self.cfg
        sys.setswitchinterval(cfg.scan.switch_interval_s)
        in_process = self.island_refusal()
        if in_process is None:
            self.scan_process = ScanProcess(cfg, self.scenario, self.controller, self.mirror, self.duration_s)
            self.scan_process.start()  # the fork: before any thread of this process exists
        self.journal = JournalWriter(self.journal_path, threaded=True)
        psenscan_thread: LoopThread | None = None
        links: list[HostLink] = []
        if self.scan_process is None:
            psenscan_thread, links = self._build_in_process()
        loop_thread = LoopThread("rtde")
        loop_thread.start()
        # the plant interfaces' slow set-up needs no image: done before the scan's clock starts
        self.plant = PlantInterfaces(self.plant_options, self.published(), cfg.rtde.host, cfg.rtde.port)
        try:
            loop_thread.run(self.plant.prepare(), timeout_s=120.0)
        except PlantError as exc:
            self._fail(str(exc), loop_thread, psenscan_thread, links)
        if self.scan_process is not None:
            try:
                self.scan_process.wait_first_image(timeout_s=60.0)
            except ScanProcessError as exc:
                self._fail(str(exc), loop_thread, psenscan_thread, links)
        else:
            assert self.executor is not None
            self.executor.run(max_scans=1)  # the first image exists before anyone can connect

        # a full collection takes the interpreter lock for a long while: before anyone is served
        gc.collect()
        gc.freeze()
        self.server = RtdeServer(
            cfg.rtde, self.controller, self._latest, robot_mirror=self.mirror.sample, paced_by_scan=True
        )
        if self.scan_process is not None:
            loop_thread.run(self._attach_scan_process(self.server, self.journal))
        else:
            assert self.cycle is not None
            self.cycle.on_publish = self.server.notify_scan
        self.server.on_refusal = self._journal_refusal
        self.server.on_fault = self._journal_fault
        if cfg.rtde.port != 0:  # the tokens exist before anyone can connect (a client may be waiting)
            self._write_tokens(cfg.rtde.port, loop_thread)
        try:
            loop_thread.run(self.server.start())
        except OSError as exc:
            self._fail(
                f"cannot serve RTDE on {cfg.rtde.host}:{cfg.rtde.port}: {exc.strerror or exc}",
                loop_thread,
                psenscan_thread,
                links,
            )
        if cfg.rtde.port == 0:
            self._write_tokens(self.server.port, loop_thread)
        self.plant.published.server = self.server
        self.plant.rtde_port = self.server.port
        self.plant.daemon_token_path = self.token_path  # the HMI's Reset checks the operator's token
        try:
            loop_thread.run(self.plant.start(), timeout_s=60.0)
        except PlantError as exc:
            loop_thread.run(self.server.close())
            self._fail(str(exc), loop_thread, psenscan_thread, links)
        self.plant.announce(self.out)
        status_task = asyncio.run_coroutine_threadsafe(self._status_loop(), loop_thread.loop)
        collect_task = asyncio.run_coroutine_threadsafe(collect_every(self.collector), loop_thread.loop)
        self.serving.set()
        if on_serving is not None:
            on_serving(self.server.port)
        if self.robot is not None:
            self.robot.start(cfg.rtde.host, self.server.port)
        loop_thread.run(self.plant.ready())
        loop_scheduling = loop_thread.run(self._loop_priority()) if self.scan_process is not None else ""
        previous_handlers = {}
        if install_signals:
            for sig in (signal.SIGINT, signal.SIGTERM):
                previous_handlers[sig] = signal.signal(sig, lambda signum, frame: self.stop())
        if self.scan_process is None:
            self._raise_priority(cfg.scan.realtime_priority)
        gc.freeze()  # objects built so far never need collecting; keeps GC pauses short
        try:
            if self.scan_process is not None:
                self._run_scan_process(self.scan_process, loop_thread, loop_scheduling)
            else:
                compiled = camera_kernels(cfg)
                self._announce(
                    f"scan: on the daemon's main thread ({in_process})"
                    + (f"; {compiled}" if compiled else "")
                )
                assert self.executor is not None
                self.executor.run(until_t_s=self.duration_s)
        finally:
            self.server.scan_ended = True  # the shutdown's last images are no stall (docs/rtde.md)
            # the safe state streams from the next cycle on, not after the stall watch (no gap)
            loop_thread.loop.call_soon_threadsafe(self.server.scan_lost)
            for sig, handler in previous_handlers.items():
                signal.signal(sig, handler)
            status_task.cancel()
            collect_task.cancel()
            _log.info(
                "full collections",
                count=self.collector.collections,
                max_pause_us=round(self.collector.max_pause_ns / 1e3),
            )
            self.plant.stopping()
            if self.robot is not None:
                self.robot.stop()
            try:
                loop_thread.run(self.plant.close())
                loop_thread.run(self.server.close())
                if psenscan_thread is not None:
                    psenscan_thread.run(close_links(links))
            finally:
                loop_thread.stop()
                if psenscan_thread is not None:
                    psenscan_thread.stop()
                if self.scan_process is not None:
                    self.scan_process.close()  # its last journal lines are written before the journal closes
                self.journal.close()
                if self.token_path is not None:
                    remove_tokens(self.token_path)
                gc.unfreeze()
        if self.out.isatty():
            self.out.write("\n")
        view = self._view()
        lines = summary_lines(self._stats(), view.transitions, cfg.scan.period_s, view.time_at_level_s)
        if self.server is not None:
            server = self.server
            earlier = server.closed_stream_count - len(server.closed_streams)
            lines += stream_lines(server.stream_gaps(), earlier)
        if self.robot is not None:
            lines += [f"robot client: {line}" for line in self.robot.summary_lines()]
        if self.scan_process is not None:
            lines += [f"scan process: {line}" for line in self.scan_process.reports[-1:]]
        for line in lines:
            self.out.write(line + "\n")
        self.out.flush()
        return DaemonResult(self._stats(), dict(view.transitions), self.journal_path, self.scan_lost)

    def _build_in_process(self) -> tuple[LoopThread | None, list[HostLink]]:
        """The scan on this process's main thread, and the network scanners' links that feed it."""
        cfg = self.cfg
        assert self.journal is not None
        controller = self.controller
        # a scenario's faults are journalled, scan_overrun really takes long, robot_link_loss cuts the link
        scan = build_scan(
            cfg,
            self.scenario,
            clock=MonotonicClock(spin_ns=round(cfg.scan.spin_s * 1e9)),
            journal=self.journal,
            stall=time.sleep,
            controller=controller,
            on_link=controller.set_link_lost if isinstance(controller, LinkLossController) else None,
            geometry=self.mirror.geometry,
            executor_class=self.executor_class,
            observers=self.observers,
        )
        self.cycle = scan.cell
        self.executor = scan.executor
        network_scanners = scan.parts.devices.network_scanners()
        psenscan_thread = LoopThread("psenscan") if network_scanners else None
        links: list[HostLink] = []
        if psenscan_thread is not None:  # type: psenscan scanners: start requests out, frames in
            psenscan_thread.start()
            try:
                links = psenscan_thread.run(open_links(network_scanners))
            except OSError as exc:
                psenscan_thread.stop()
                self.journal.close()
                raise DaemonError(f"cannot open the PSENscan links: {exc.strerror or exc}") from None
            for link in links:
                _log.info(
                    "psenscan link",
                    scanner=link.scanner.name,
                    scanner_address=f"{link.scanner_ip}:{link.control[1]}",
                    host_data=f"{link.host_ip}:{link.host_data_port}",
                )
            # the first scan should see their first frames, not a stale start that latches a fault
            deadline = time.monotonic() + self.psenscan_startup_s
            while time.monotonic() < deadline and any(link.receiver.frames == 0 for link in links):
                time.sleep(0.01)
            for link in links:
                if link.receiver.frames == 0:
                    _log.warning(
                        "psenscan scanner silent",
                        scanner=link.scanner.name,
                        waited_s=self.psenscan_startup_s,
                        consequence="stale: scanner_stale latches until a Reset",
                    )
        return psenscan_thread, links

    def _fail(
        self, message: str, loop_thread: LoopThread, psenscan_thread: LoopThread | None, links: list[HostLink]
    ) -> NoReturn:
        """A failed start: stop what runs (the loop, the links, the scan process), close the journal."""
        loop_thread.stop()
        self._close_links(psenscan_thread, links)
        if self.scan_process is not None:
            self.scan_process.close()
        assert self.journal is not None
        self.journal.close()
        raise DaemonError(message) from None

    async def _attach_scan_process(self, server: RtdeServer, journal: JournalWriter) -> None:
        assert self.scan_process is not None
        self.scan_process.attach(server, journal, asyncio.get_running_loop())

    def _announce(self, line: str) -> None:
        _log.info("scan", what=line)
        self.out.write(line + "\n")
        self.out.flush()

    async def _loop_priority(self) -> str:
        """The RTDE loop's scheduling beside a scan process (set on the loop's thread, after the
        plant interfaces' start-up, which is slow and needs no priority)."""
        return fifo(self.cfg.rtde.loop_priority, "rtde.loop_priority")

    def _run_scan_process(
        self, scan_process: ScanProcess, loop_thread: LoopThread, loop_scheduling: str
    ) -> None:
        """Let the scan process run, say what it got, and wait for its end (or its death)."""
        scan_process.go()
        started_s = time.monotonic()
        deadline = time.monotonic() + 2.0
        while not scan_process.reports and time.monotonic() < deadline and scan_process.process_alive():
            time.sleep(0.01)
        got = "; ".join(scan_process.reports) or "no report"
        self._announce(
            f"scan: a process of its own (pid {scan_process.pid}): {got}; RTDE loop: {loop_scheduling}"
        )

        def died() -> None:
            assert self.server is not None
            server = self.server
            loop_thread.loop.call_soon_threadsafe(server.scan_lost)  # the safe state first
            cause = scan_process.exit_text()
            self._journal_fault("scan_process", "start", cause=cause)
            _log.error("scan process died", cause=cause, consequence="the outputs are held safe")
            self._announce(f"scan process died ({cause}): the outputs are held safe until the daemon stops")

        until_s = None if self.duration_s is None else started_s + self.duration_s
        self.scan_lost = scan_process.wait(until_s, died)


class DaemonError(Exception):
    """The daemon cannot start (e.g. the RTDE port is taken)."""
