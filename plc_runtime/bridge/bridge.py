"""``plc-runtime bridge``: the cell's scan regulating a real UR controller's speed slider.

The composition mirrors the daemon's (app/daemon.py): the scan on the main thread against the
monotonic clock (``wiring.build_scan``, its geometry the pin model's forward kinematics of the
controller's ``actual_q``), the RTDE link, the PSENscan links and the status line on one asyncio
thread, the journal on its own. What the bridge never does: take a slider another client holds,
write anything but the slider, or stand in for the safety path (docs/bridge.md).
"""

from __future__ import annotations

import asyncio
import gc
import signal
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

from plc_runtime.bridge.link import RobotLink, SliderInUse
from plc_runtime.bridge.slider import SliderPolicy
from plc_runtime.config.cell import CellConfig
from plc_runtime.config.scenario import ScenarioConfig
from plc_runtime.image import InputImage, OutputImage, RobotGeometry
from plc_runtime.io.psenscan.transport import HostLink, close_links, open_links
from plc_runtime.journal import JournalWriter
from plc_runtime.journal import link as journal_link
from plc_runtime.robot.mirror import RobotMirror
from plc_runtime.rtde.client import RtdeError
from plc_runtime.rtde.controller import ControllerState, RtdeInputs
from plc_runtime.rtde.server import LoopThread
from plc_runtime.scan.clock import MonotonicClock
from plc_runtime.scan.cycle import CellCycle
from plc_runtime.scan.executor import ScanExecutor
from plc_runtime.wiring import ObserverFactory, build_scan

StatusLine = Callable[[OutputImage | None, int, InputImage | None, float], str]


def _plain_status(image: OutputImage | None, scans: int, inputs: InputImage | None, slider: float) -> str:
    if image is None:
        return f"scan {scans} starting"
    return f"scan {scans} fraction {image.safe_fraction:4.2f} mode {image.safety_mode.name}"


class BridgeError(Exception):
    """The bridge cannot run: the controller is unreachable or its slider is held (exit 1)."""


@dataclass
class BridgeResult:
    scans: int
    slider_writes: int
    reconnects: int
    journal_path: Path


class Bridge:
    def __init__(
        self,
        cfg: CellConfig,
        host: str,
        scenario: ScenarioConfig | None = None,
        port: int = 30004,
        policy: SliderPolicy | None = None,
        journal_path: str | None = None,
        duration_s: float | None = None,
        out: TextIO | None = None,
        status_interval_s: float = 0.25,
        status_line: StatusLine | None = None,
        observers: ObserverFactory | None = None,
    ):
        self.cfg = cfg
        self.observers = observers  # around each scan, after the fault injector (a recorder)
        self.host = host
        self.port = port
        self.scenario = scenario
        self.policy = policy if policy is not None else SliderPolicy()
        self.journal_path = Path(journal_path or cfg.journal.path)
        self.duration_s = duration_s if duration_s is not None else (scenario.length_s if scenario else None)
        self.out = out if out is not None else sys.stdout
        self.status_interval_s = status_interval_s
        self.status_line: StatusLine = status_line if status_line is not None else _plain_status
        self.controller = ControllerState()
        self.mirror = RobotMirror(cfg)  # the scan thread's forward kinematics
        self.link: RobotLink | None = None
        self.cycle: CellCycle | None = None
        self.executor: ScanExecutor | None = None
        self.journal: JournalWriter | None = None
        self.failure: BaseException | None = None
        self.serving = threading.Event()

    def geometry(self, inputs: RtdeInputs, t_s: float) -> RobotGeometry | None:
        """The arm for the scan; unknown (None: both quadrants) while the link is down."""
        if self.link is None or not self.link.up:
            return None
        return self.mirror.geometry(inputs, t_s)

    def _fraction(self) -> float | None:
        latest = self.cycle.latest if self.cycle is not None else None
        return latest.safe_fraction if latest is not None else None

    def _on_link(self, up: bool, detail: str) -> None:
        latest = self.cycle.latest if self.cycle is not None else None
        if self.journal is not None and latest is not None:
            self.journal.record(
                [journal_link(latest.scan, latest.t_s, "robot", "up" if up else "lost", detail)]
            )

    def stop(self) -> None:
        if self.executor is not None:
            self.executor.stop()

    def status(self) -> str:
        assert self.cycle is not None and self.executor is not None and self.link is not None
        link = self.link
        if link.up:
            slider = link.writer.last_value
            state = (
                f"robot {self.host} {link.rate_hz:g} Hz slider {slider if slider is not None else 1.0:4.2f}"
            )
        else:
            state = f"robot {self.host} LINK DOWN, reconnecting (robot in both quadrants)"
        applied = link.writer.last_value if link.writer.last_value is not None else 1.0
        scan = self.status_line(
            self.cycle.latest, self.executor.stats.scans, self.cycle.latest_input, applied
        )
        return f"{state}  {scan}"

    async def _status_loop(self) -> None:
        tty = self.out.isatty()
        last_plain = 0.0
        while True:
            await asyncio.sleep(self.status_interval_s)
            line = self.status()
            if tty:
                self.out.write("\r\033[K" + line)
            elif time.monotonic() - last_plain >= 1.0:
                last_plain = time.monotonic()
                self.out.write(line + "\n")
            self.out.flush()

    async def _run_link(self, link: RobotLink) -> None:
        try:
            await link.run()
        except SliderInUse as exc:
            self.failure = exc
            self.stop()

    def run(self, install_signals: bool = True, on_ready: Callable[[], None] | None = None) -> BridgeResult:
        cfg = self.cfg
        sys.setswitchinterval(cfg.scan.switch_interval_s)
        self.journal = JournalWriter(self.journal_path, threaded=True)
        scan = build_scan(
            cfg,
            self.scenario,
            clock=MonotonicClock(spin_ns=round(cfg.scan.spin_s * 1e9)),
            journal=self.journal,
            stall=time.sleep,
            controller=self.controller,
            geometry=self.geometry,
            observers=self.observers,
        )
        self.cycle, self.executor = scan.cell, scan.executor
        link = RobotLink(
            cfg, self.host, self.controller, self._fraction, self.policy, self.port, self._on_link
        )
        self.link = link
        thread = LoopThread("bridge")
        thread.start()
        links: list[HostLink] = []
        try:
            try:
                thread.run(link.open())
            except SliderInUse as exc:
                raise BridgeError(
                    f"the controller at {self.host}:{self.port} answers IN_USE for {exc}: another RTDE "
                    "client (e.g. ur_robot_driver, or a second bridge) holds the speed slider. Stop that "
                    "client, or let it own the slider, and start the bridge again; the bridge never "
                    "takes it over."
                ) from None
            except RtdeError as exc:
                raise BridgeError(f"cannot reach the UR controller: {exc}") from None
            network = scan.parts.devices.network_scanners()
            if network:
                links = thread.run(open_links(network))
            link.beat()
            self.executor.run(max_scans=1)
            tasks = [
                asyncio.run_coroutine_threadsafe(self._run_link(link), thread.loop),
                asyncio.run_coroutine_threadsafe(link.keep_beating(), thread.loop),
                asyncio.run_coroutine_threadsafe(self._status_loop(), thread.loop),
            ]
            self.serving.set()
            if on_ready is not None:
                on_ready()
            previous = {}
            if install_signals:
                for sig in (signal.SIGINT, signal.SIGTERM):
                    previous[sig] = signal.signal(sig, lambda signum, frame: self.stop())
            gc.collect()
            gc.freeze()  # as the daemon: what exists now never needs collecting; short GC pauses
            try:
                self.executor.run(until_t_s=self.duration_s)
            finally:
                gc.unfreeze()
                for sig, handler in previous.items():
                    signal.signal(sig, handler)
                for task in tasks:
                    task.cancel()
            if self.failure is not None:
                raise BridgeError(
                    f"after a reconnect the controller at {self.host}:{self.port} answers IN_USE for "
                    f"{self.failure}: another client took the speed slider; the bridge stops and leaves it"
                )
        finally:
            try:
                thread.run(link.close())
                if links:
                    thread.run(close_links(links))
            finally:
                thread.stop()
                self.journal.close()
        if self.out.isatty():
            self.out.write("\n")
        self.out.write(
            f"bridge: {self.executor.stats.scans} scans, {link.packages} data packages, "
            f"{link.writer.writes} slider writes, {link.reconnects} reconnects\n"
        )
        self.out.flush()
        return BridgeResult(self.executor.stats.scans, link.writer.writes, link.reconnects, self.journal_path)
