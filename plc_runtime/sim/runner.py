"""``plc-runtime simulate``: a scenario under the virtual clock, scans back to back, files out.

The runner owns the composition of a simulated run: the devices of the scenario, the program,
the journal, the fault injector, the trace and the progress bar, all driven by the real
``ScanExecutor`` on a ``VirtualClock`` (every scan runs; none is skipped or merged). The scan
cycle itself comes from a factory (``CycleFactory``): ``kinematic_cycle`` wraps ``CellCycle`` with
the kinematic robot stand-in; the robot issue's ``LockstepCycle`` plugs in the same way. A
scenario with a ``workflow`` (the KPI study's, ``sim/workflow.py``) runs the robot client with
the workflow's stations and operator, and ends when its last unit is done (or when a latched
fault holds the robot and the fault plan presses no Reset after it: nobody in the model would).

Outputs in the folder: ``journal.jsonl`` and ``trace.csv`` (and with a workflow the files of
``sim/recording.py``); none holds a path or a wall-clock value, so the same scenario and seed
give the same bytes wherever they are written.
"""

from __future__ import annotations

import json
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from plc_runtime.clock import VirtualClock
from plc_runtime.config import QUADRANTS, CellConfig
from plc_runtime.cycle import CellCycle
from plc_runtime.image import InputImage, OutputImage
from plc_runtime.io.devices import DeviceSet
from plc_runtime.io.scenario import ScenarioConfig
from plc_runtime.journal import JournalWriter
from plc_runtime.logic.program import CellProgram
from plc_runtime.robot.step import RobotStep
from plc_runtime.rtde.controller import ControllerState
from plc_runtime.scan import ScanExecutor, ScanStats
from plc_runtime.sim.injection import CycleWrapper, FaultInjector, SimCycle
from plc_runtime.sim.lockstep import LockstepCycle, lockstep
from plc_runtime.sim.progress import Progress
from plc_runtime.sim.recording import RunInfo, RunRecord, ScannerWiring, WorkflowCycle, write_run
from plc_runtime.sim.standin import KinematicRobot
from plc_runtime.sim.trace import TraceWriter, true_distance_m
from plc_runtime.sim.workflow import Workflow, planned_unit_s


@dataclass
class SimulationParts:
    """What a cycle factory builds its cycle from. ``injector.link_lost(t)`` says when the robot
    side must stop its heartbeat (``robot_link_loss``)."""

    cfg: CellConfig
    scenario: ScenarioConfig
    clock: VirtualClock
    devices: DeviceSet
    controller: ControllerState
    program: CellProgram
    journal: JournalWriter
    injector: FaultInjector


CycleFactory = Callable[[SimulationParts], SimCycle]


class StandInCycle(CycleWrapper):
    """CellCycle with the kinematic robot stand-in stepped at the start of each scan."""

    def __init__(self, cell: CellCycle, robot: KinematicRobot):
        super().__init__(cell)
        self.cell = cell
        self.robot = robot

    def run_scan(self, scan: int, t_ns: int, dt_ns: int, watchdog_tripped: bool) -> None:
        self.robot.step(t_ns / 1e9, self.cell.latest)
        self.cell.run_scan(scan, t_ns, dt_ns, watchdog_tripped)


def kinematic_cycle(parts: SimulationParts) -> StandInCycle:
    """The stand-in factory: the cell's scan with a TCP that follows the scenario's ``task`` waypoints."""
    robot = KinematicRobot(parts.cfg, parts.scenario.task, parts.controller, parts.injector.link_lost)
    cell = CellCycle(parts.program, parts.devices, parts.controller, parts.journal, geometry=robot.geometry)
    return StandInCycle(cell, robot)


def robot_cycle(parts: SimulationParts) -> LockstepCycle | WorkflowCycle:
    """The default factory: the cell's scan and the real robot client (pin model, the velocity
    laws, the sorting task of the cell's ``task``) in lockstep over in-memory RTDE bytes; with the
    scenario's workflow when it has one."""
    if parts.scenario.workflow is not None:
        return workflow_cycle(parts)
    cell = CellCycle(parts.program, parts.devices, parts.controller, parts.journal)
    return lockstep(parts.cfg, link_lost=parts.injector.link_lost)(cell)


def workflow_cycle(parts: SimulationParts) -> WorkflowCycle:
    """The robot client filling the workflow's stations, its operator among the scenario's persons."""
    scenario, cfg, devices = parts.scenario, parts.cfg, parts.devices
    assert scenario.workflow is not None
    workflow = Workflow(cfg, scenario.workflow, scenario.seed)
    persons = devices.world.persons
    if workflow.operator is not None:
        persons.append(workflow.operator.person)  # the devices see everyone in this list
    tracked = workflow.operator.person if workflow.operator is not None else (persons[0] if persons else None)
    cell = CellCycle(parts.program, devices, parts.controller, parts.journal)
    robot = RobotStep(cfg, stations=workflow.board)
    cycle = LockstepCycle(cfg, cell, robot=robot, record=True, link_lost=parts.injector.link_lost)
    wiring = [
        ScannerWiring(QUADRANTS.index(s.quadrant), device.output_delay_s)
        for s, device in zip(cfg.scanners, devices.scanners, strict=True)
    ]
    resets = tuple(window.start_s for window in devices.plan.of_kind("reset_edge"))
    return WorkflowCycle(cycle, workflow, wiring, tracked, resets)


ROBOTS: dict[str, CycleFactory] = {"client": robot_cycle, "standin": kinematic_cycle}


class SimulationCycle(CycleWrapper):
    """The top of a simulated scan: inject, scan, trace.

    A scan's trace row is written when the next scan starts (or at the end), so that it shows
    what was finally published for that scan: the program's image, or the safe state the
    executor forced after it when the scan took too long.
    """

    def __init__(
        self, inner: SimCycle, injector: FaultInjector, devices: DeviceSet, trace: TraceWriter | None
    ):
        super().__init__(inner)
        self.injector = injector
        self.devices = devices
        self.trace = trace
        self._pending: tuple[InputImage, float, int, list[str]] | None = None

    def run_scan(self, scan: int, t_ns: int, dt_ns: int, watchdog_tripped: bool) -> None:
        self.flush()
        t_s = t_ns / 1e9
        self.injector.before_scan(scan, t_s)
        self.inner.run_scan(scan, t_ns, dt_ns, watchdog_tripped)
        inputs = self.inner.latest_input
        if self.trace is not None and inputs is not None:
            bodies = [joints for _, _, joints in self.devices.world.bodies(t_s)]
            geometry = inputs.robot.geometry
            distance = true_distance_m(bodies, geometry.points_m if geometry is not None else None)
            self._pending = (inputs, distance, len(bodies), self.injector.active(t_s))
        self.injector.after_scan()

    def flush(self) -> None:
        """Write the last scan's trace row with the image finally published for it."""
        outputs = self.inner.latest
        if self._pending is not None and self.trace is not None and outputs is not None:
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
    record: RunRecord | None = None  # a workflow run: what sim/recording.py wrote

    @property
    def speed_x(self) -> float:
        return self.simulated_s / self.wall_s if self.wall_s > 0 else float("inf")


def simulate(
    scenario: ScenarioConfig,
    cfg: CellConfig,
    out_dir: str | Path,
    factory: CycleFactory = robot_cycle,
    progress: Progress | None = None,
    write_trace: bool = True,
) -> SimulationResult:
    """Run ``scenario`` on ``cfg`` for its duration; write journal.jsonl (and trace.csv) to ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    clock = VirtualClock()
    journal = JournalWriter(out / "journal.jsonl", threaded=False, fsync=False)
    devices = DeviceSet.for_scenario(cfg, scenario)
    injector = FaultInjector(devices.plan, journal, clock.advance)
    parts = SimulationParts(
        cfg, scenario, clock, devices, ControllerState(), CellProgram(cfg), journal, injector
    )
    trace = TraceWriter(out / "trace.csv") if write_trace else None
    cycle = SimulationCycle(factory(parts), injector, devices, trace)
    executor = ScanExecutor(
        clock, cycle, cfg.scan.period_s, cfg.scan.watchdog_s, cfg.scan.watchdog_sensitivity
    )
    period_s = cfg.scan.period_s
    flow = cycle.inner if isinstance(cycle.inner, WorkflowCycle) else None
    workflow = flow.workflow if flow is not None else None

    def report() -> bool:
        if progress is not None:
            progress.update(executor.tick * period_s)
        return flow is not None and (flow.workflow.done or flow.halted is not None)

    started = time.perf_counter()
    try:
        stats = executor.run(until_t_s=scenario.length_s, should_stop=report)
        cycle.flush()
    finally:
        journal.close()
        if trace is not None:
            trace.close()
    wall_s = time.perf_counter() - started
    simulated_s = executor.tick * period_s if workflow is not None else scenario.length_s
    if progress is not None:
        progress.close(simulated_s)
    inner = cycle.inner
    if isinstance(inner, WorkflowCycle):
        inner = inner.lockstep
    robot = inner.robot if isinstance(inner, LockstepCycle) else None
    result = SimulationResult(
        scans=stats.scans,
        simulated_s=simulated_s,
        wall_s=wall_s,
        journal_path=journal.path,
        trace_path=trace.path if trace is not None else None,
        stats=stats,
        final=cycle.latest,
        parts_sorted=robot.task.progress.parts_sorted if robot is not None else None,
        units_done=robot.task.progress.units_done if robot is not None else None,
    )
    lines = [json.loads(line) for line in journal.path.read_text(encoding="utf-8").splitlines()]
    for event in lines:
        if event["event"] == "transition":
            result.transitions[event["what"]] += 1
        elif event["event"] == "fault" and event["phase"] == "start":
            result.injected[event["kind"]] += 1
    if isinstance(cycle.inner, WorkflowCycle):
        result.record = _record(cycle.inner, scenario, cfg, simulated_s, lines)
        write_run(out, result.record)
    return result


def _record(
    cycle: WorkflowCycle,
    scenario: ScenarioConfig,
    cfg: CellConfig,
    simulated_s: float,
    journal: list[dict[str, Any]],
) -> RunRecord:
    workflow = cycle.workflow
    config = workflow.config
    done = [e.t_s for e in workflow.events if e.event == "unit_done"]
    info = RunInfo(
        mode=cfg.cell.mode,
        seed=scenario.seed,
        units=config.units,
        # not done: the time limit (the run's planned time); a run halted by a latched fault
        # stays stopped from the halt to it (the journal's last mode is the stop), which its
        # availability then shows
        end_s=done[-1] if workflow.done else scenario.length_s,
        ideal_ct_s=config.ideal_ct_s if config.ideal_ct_s is not None else planned_unit_s(cfg),
        rt_sensor_s=max((s.response_time_s for s in cfg.scanners), default=0.0),
        rtde_period_s=1.0 / cfg.rtde.base_rate_hz,
        scan_period_s=cfg.scan.period_s,
        robot_assembles=workflow.operator is None and cfg.cell.mode == "autonomous",
        operator=workflow.operator.person.name if workflow.operator is not None else "",
        halted=cycle.halted or "",
    )
    return RunRecord(
        info, list(workflow.events), journal, list(cycle.rows), list(cycle.person_xy), cycle.edges.edges
    )
