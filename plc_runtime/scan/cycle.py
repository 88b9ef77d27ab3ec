"""One scan, composed: freeze the InputImage, run the program, publish the OutputImage, journal.

This is the ``ScanCycle`` the executor drives, in the daemon and in ``plc-runtime simulate``
alike. Inputs come from the devices (sampled at the scan's time) and from the RTDE controller
state (the latest object the RTDE side published, read once); the published image is one
reference that readers pick up whole.
"""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable, Sequence

from plc_runtime.image import (
    InputImage,
    OperatorCommands,
    OutputImage,
    RobotGeometry,
    RobotInputs,
    forced_safe,
    speed_level,
)
from plc_runtime.io.devices import DeviceSet
from plc_runtime.journal import JournalWriter, diff
from plc_runtime.logic.program import CellProgram
from plc_runtime.rtde.controller import ControllerState, RtdeInputs

# Where the robot is at scan time t, from the latest RTDE inputs (FK) or a stand-in; None = unknown.
GeometrySource = Callable[[RtdeInputs, float], RobotGeometry | None]


class CellCycle:
    """The scan of one cell: devices + RTDE inputs -> program -> published image + journal."""

    def __init__(
        self,
        program: CellProgram,
        devices: DeviceSet,
        controller: ControllerState,
        journal: JournalWriter | None,
        on_publish: Callable[[OutputImage], None] | None = None,
        geometry: GeometrySource | None = None,
    ):
        self.program = program
        self.devices = devices
        self.controller = controller
        self.journal = journal
        self.on_publish = on_publish
        self.geometry = geometry
        self.latest: OutputImage | None = None
        self.latest_input: InputImage | None = None
        self.published_ns = 0
        self.transitions: Counter[str] = Counter()
        self.time_at_level_s: dict[str, float] = {}
        self._normal_fraction = program.cfg.speeds.normal_fraction
        self._reset_edges_seen = 0
        self._heartbeat_changes_seen = 0
        self._heartbeat_t_s = 0.0

    def _robot(self, rtde: RtdeInputs, t_s: float) -> RobotInputs:
        if rtde.heartbeat_changes != self._heartbeat_changes_seen:
            self._heartbeat_changes_seen = rtde.heartbeat_changes
            self._heartbeat_t_s = t_s
        connected = rtde.heartbeat_changes > 0
        return RobotInputs(
            connected=connected,
            heartbeat=rtde.heartbeat,
            heartbeat_age_s=t_s - self._heartbeat_t_s if connected else 0.0,
            target_quadrant=rtde.target_quadrant,
            status_bits=rtde.robot_status,
            lyapunov_v=rtde.lyapunov_v,
            lyapunov_v_seed=rtde.lyapunov_v_seed,
            q_rad=rtde.q_rad,
            qd_rad_s=rtde.qd_rad_s,
            geometry=self.geometry(rtde, t_s) if self.geometry is not None else None,
        )

    def _commands(self, rtde: RtdeInputs) -> OperatorCommands:
        # A Reset pulse shorter than a scan still counts: the RTDE side counts rising edges.
        pulse = rtde.reset_edges != self._reset_edges_seen
        self._reset_edges_seen = rtde.reset_edges
        return OperatorCommands(
            reset=rtde.reset or pulse, stop_request=rtde.stop_request, source=rtde.command_source
        )

    def run_scan(self, scan: int, t_ns: int, dt_ns: int, watchdog_tripped: bool) -> None:
        t_s = t_ns / 1e9
        frames = self.devices.sample(t_s, self.latest)
        rtde = self.controller.scan_inputs
        image = InputImage(
            scan=scan,
            t_s=t_s,
            dt_s=dt_ns / 1e9,
            scanners=frames.scanners,
            skeleton=frames.skeleton,
            estop=frames.estop,
            robot=self._robot(rtde, t_s),
            commands=self._commands(rtde),
            watchdog_tripped=watchdog_tripped,
        )
        output = self.program.scan(image)
        self._publish(image, output)
        level = speed_level(output.safe_fraction, self._normal_fraction)
        self.time_at_level_s[level] = self.time_at_level_s.get(level, 0.0) + image.dt_s

    def prepare(self, t_ns: int) -> None:
        """Work for the scan at ``t_ns`` that cannot change its result, done ahead in the slack of
        the period before it (the scan process's): the simulated devices' frames at that time."""
        self.devices.prepare(t_ns / 1e9, self.latest)

    def force_safe(self, scan: int, t_ns: int, cause: str) -> None:
        if self.latest is None or self.latest_input is None:
            return
        self._publish(self.latest_input, forced_safe(self.latest, scan, t_ns / 1e9, cause))

    def _publish(self, image: InputImage, output: OutputImage) -> None:
        events = diff(self.latest_input, image, self.latest, output)
        self.latest = output
        self.latest_input = image
        self.published_ns = time.perf_counter_ns()
        if self.on_publish is not None:
            self.on_publish(output)
        if events:
            for event in events:
                if event["event"] == "transition":
                    self.transitions[event["what"]] += 1
            if self.journal is not None:
                self.journal.record(events)


class ScanObserver:
    """Work done around each scan of a ``CellCycle`` (fault injection, a robot side, a recorder).

    The hooks default to doing nothing; an observer overrides the ones it needs. ``ObservedCycle``
    calls ``before_scan`` in the order of its observers and ``after_scan`` in reverse, so each
    observer wraps the ones after it, and ``finish`` once after the last scan.
    """

    def before_scan(self, scan: int, t_ns: int) -> None:
        """Before the scan freezes its inputs."""

    def after_scan(self, scan: int, t_ns: int) -> None:
        """After the scan published its image."""

    def finish(self) -> None:
        """After the last scan."""


class ObservedCycle:
    """The ``ScanCycle`` an executor drives: a ``CellCycle`` with its observers around each scan."""

    def __init__(self, cell: CellCycle, observers: Sequence[ScanObserver] = ()):
        self.cell = cell
        self.observers = tuple(observers)
        self._reversed = tuple(reversed(self.observers))

    @property
    def latest(self) -> OutputImage | None:
        return self.cell.latest

    @property
    def latest_input(self) -> InputImage | None:
        return self.cell.latest_input

    def run_scan(self, scan: int, t_ns: int, dt_ns: int, watchdog_tripped: bool) -> None:
        for observer in self.observers:
            observer.before_scan(scan, t_ns)
        self.cell.run_scan(scan, t_ns, dt_ns, watchdog_tripped)
        for observer in self._reversed:
            observer.after_scan(scan, t_ns)

    def force_safe(self, scan: int, t_ns: int, cause: str) -> None:
        self.cell.force_safe(scan, t_ns, cause)

    def finish(self) -> None:
        for observer in self.observers:
            observer.finish()
