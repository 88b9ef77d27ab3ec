"""``plc-runtime simulate``: a scenario under the virtual clock, scans back to back, files out.

``simulate`` gets its scan from ``wiring.build_scan`` (the daemon's composition) on a
``VirtualClock``, with a long scan stalled by advancing that clock, and drives it with the real
``ScanExecutor`` (every scan runs; none is skipped or merged). What it adds are observers around
each scan: the robot side from a ``RobotFactory`` (``client_robot``: the real UR5 client in
lockstep over in-memory RTDE bytes; ``standin_robot``: the kinematic stand-in; the KPI study's
``study.recording.workflow_robot``: the client with a workflow's stations and operator, which
ends the run when its last unit is done or a latched fault holds the robot with no Reset
planned) and the trace writer.

Outputs in the folder: ``journal.jsonl`` and ``trace.csv`` (and whatever a run recorder writes
beside them); none holds a path or a wall-clock value, so the same scenario and seed give the
same bytes wherever they are written.
"""

from __future__ import annotations

import json
import math
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

from plc_runtime.config.cell import CellConfig
from plc_runtime.config.scenario import ScenarioConfig
from plc_runtime.faults.injection import FaultInjector
from plc_runtime.image import InputImage, OutputImage
from plc_runtime.io.devices import DeviceSet
from plc_runtime.journal import JournalWriter
from plc_runtime.logic.capsules import Capsules, capsules_of
from plc_runtime.robot.step import RobotStep
from plc_runtime.scan.clock import VirtualClock
from plc_runtime.scan.cycle import CellCycle, ScanObserver
from plc_runtime.scan.stats import ScanStats
from plc_runtime.sim.lockstep import LockstepRobot
from plc_runtime.sim.progress import Progress
from plc_runtime.sim.standin import KinematicRobot
from plc_runtime.sim.trace import TraceWriter, true_distance_m
from plc_runtime.wiring import ObserverFactory, ScanParts, build_scan


class RunRecorder(Protocol):
    """A robot side that records its run (the KPI study's workflow): it says when the run is over
    and writes its files beside the journal at the end."""

    @property
    def finished(self) -> bool: ...  # the run is over: simulate stops before its time limit

    def write(self, out: Path, simulated_s: float, journal: list[dict[str, Any]]) -> None: ...


@dataclass
class RobotSide:
    """What a robot factory adds to a simulated scan: its observers, and the parts ``simulate``
    reports on (the robot client, when one runs; a run recorder, when the side records one)."""

    observers: list[ScanObserver]
    robot: RobotStep | None = None
    recorder: RunRecorder | None = None


RobotFactory = Callable[[ScanParts], RobotSide]


class StandIn(ScanObserver):
    """The kinematic robot stand-in, stepped at the start of each scan on the last published image."""

    def __init__(self, cell: CellCycle, robot: KinematicRobot):
        self.cell = cell
        self.robot = robot

    def before_scan(self, scan: int, t_ns: int) -> None:
        self.robot.step(t_ns / 1e9, self.cell.latest)


def standin_robot(parts: ScanParts) -> RobotSide:
    """The stand-in: a TCP that follows the scenario's ``task`` waypoints."""
    assert parts.scenario is not None
    robot = KinematicRobot(parts.cfg, parts.scenario.task, parts.controller, parts.injector.link_lost)
    parts.cell.geometry = robot.geometry
    return RobotSide([StandIn(parts.cell, robot)])


def client_robot(parts: ScanParts) -> RobotSide:
    """The default: the real robot client (pin model, the velocity laws, the sorting task of the
    cell's ``task``) in lockstep over in-memory RTDE bytes."""
    lockstep = LockstepRobot(parts.cfg, parts.cell, link_lost=parts.injector.link_lost)
    return RobotSide([lockstep], robot=lockstep.robot)


ROBOTS: dict[str, RobotFactory] = {"client": client_robot, "standin": standin_robot}


class TraceRecorder(ScanObserver):
    """Writes each scan's trace row when the next scan starts (or at the end), so that it shows
    what was finally published for that scan: the program's image, or the safe state the executor
    forced after it when the scan took too long."""

    def __init__(self, cell: CellCycle, injector: FaultInjector, devices: DeviceSet, trace: TraceWriter):
        self.cell = cell
        self.injector = injector
        self.devices = devices
        self.trace = trace
        self.joint_radius_m = cell.program.cfg.camera.joint_radius_m
        self._pending: tuple[InputImage, float, int, list[str]] | None = None
        self._distance_of: tuple[tuple[object, ...], float] = ((), math.inf)
        self._capsules_of: tuple[object, Capsules | None] = (None, None)

    def before_scan(self, scan: int, t_ns: int) -> None:
        self.finish()

    def after_scan(self, scan: int, t_ns: int) -> None:
        inputs = self.cell.latest_input
        if inputs is None:
            return
        t_s = t_ns / 1e9
        bodies = [joints for _, _, joints in self.devices.world.bodies(t_s)]
        geometry = inputs.robot.geometry
        # the world's joints and the robot's geometry are shared read-only objects, the same objects
        # while nothing moves: the same objects give the same distance
        key = (geometry, *bodies)
        last_key, last_distance = self._distance_of
        if len(key) == len(last_key) and all(a is b for a, b in zip(key, last_key, strict=True)):
            distance = last_distance
        else:
            if geometry is not self._capsules_of[0]:  # a walking person moves more often than the arm
                self._capsules_of = (geometry, capsules_of(geometry))
            distance = true_distance_m(bodies, self._capsules_of[1], self.joint_radius_m)
            self._distance_of = (key, distance)
        self._pending = (inputs, distance, len(bodies), self.injector.active(t_s))

    def finish(self) -> None:
        """Write the last scan's trace row with the image finally published for it."""
        outputs = self.cell.latest
        if self._pending is not None and outputs is not None:
            self.trace.row(self._pending[0], outputs, *self._pending[1:])
        self._pending = None


@dataclass
class SimulationResult:
    scans: int
    simulated_s: float
    wall_s: float
    journal_path: Path
    trace_path: Path | None
    stats: ScanStats
    transitions: Counter[str] = field(default_factory=Counter)
    injected: Counter[str] = field(default_factory=Counter)
    final: OutputImage | None = None
    parts_sorted: int | None = None  # None: no robot client in the run (the stand-in)
    units_done: int | None = None
    run_started: float = 0.0  # time.perf_counter() at the first scan (wall_s counts from there)

    @property
    def speed_x(self) -> float:
        return self.simulated_s / self.wall_s if self.wall_s > 0 else float("inf")


def simulate(
    scenario: ScenarioConfig,
    cfg: CellConfig,
    out_dir: str | Path,
    robot: RobotFactory = client_robot,
    progress: Progress | None = None,
    write_trace: bool = True,
    extra_observers: ObserverFactory | None = None,
    scanner_transport: str = "direct",
) -> SimulationResult:
    """Run ``scenario`` on ``cfg`` for its duration; write journal.jsonl (and trace.csv) to ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    clock = VirtualClock()
    journal = JournalWriter(out / "journal.jsonl", threaded=False, fsync=False)
    trace = TraceWriter(out / "trace.csv") if write_trace else None
    sides: list[RobotSide] = []

    def observers(parts: ScanParts) -> list[ScanObserver]:
        side = robot(parts)
        sides.append(side)
        recorder = [TraceRecorder(parts.cell, parts.injector, parts.devices, trace)] if trace else []
        # after the injector, before the robot side: a row sees the robot's step and the scan's faults
        extra = list(extra_observers(parts)) if extra_observers is not None else []  # a recorder
        return [*recorder, *side.observers, *extra]

    scan = build_scan(
        cfg,
        scenario,
        clock=clock,
        journal=journal,
        stall=clock.advance,
        observers=observers,
        scanner_transport=scanner_transport,
    )
    executor, side = scan.executor, sides[0]
    period_s = cfg.scan.period_s
    recorder = side.recorder

    def report() -> bool:
        if progress is not None:
            progress.update(executor.tick * period_s)
        return recorder is not None and recorder.finished

    started = time.perf_counter()
    try:
        stats = executor.run(until_t_s=scenario.length_s, should_stop=report)
        scan.cycle.finish()
    finally:
        journal.close()
        if trace is not None:
            trace.close()
    wall_s = time.perf_counter() - started
    simulated_s = executor.tick * period_s if recorder is not None else scenario.length_s
    if progress is not None:
        progress.close(simulated_s)
    result = SimulationResult(
        scans=stats.scans,
        simulated_s=simulated_s,
        wall_s=wall_s,
        journal_path=journal.path,
        trace_path=trace.path if trace is not None else None,
        stats=stats,
        final=scan.cell.latest,
        parts_sorted=side.robot.task.progress.parts_sorted if side.robot is not None else None,
        units_done=side.robot.task.progress.units_done if side.robot is not None else None,
        run_started=started,
    )
    lines = [json.loads(line) for line in journal.path.read_text(encoding="utf-8").splitlines()]
    for event in lines:
        if event["event"] == "transition":
            result.transitions[event["what"]] += 1
        elif event["event"] == "fault" and event["phase"] == "start":
            result.injected[event["kind"]] += 1
    if recorder is not None:
        recorder.write(out, simulated_s, lines)
    return result
