"""The one composition of a scan: devices, controller state, program, journal, fault injection,
cycle and executor, for the daemon, ``plc-runtime simulate`` and the KPI study's workers alike.

What differs between them comes in as arguments: the clock (monotonic or virtual), the journal
(threaded and fsync'd live, plain in a simulation), how a long scan is stalled (``time.sleep``
or ``VirtualClock.advance``), the controller state (the daemon's may freeze a lost link's
heartbeat), where the robot is (the daemon's mirror of the robot client's joints, or what a
simulated robot side sets) and the observers that run around each scan (a robot side, a trace
writer, a workflow recorder). The fault injector is always the first observer, so a plan's fault
lines are journalled before the scan that detects them.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

from plc_runtime.config.cell import CellConfig
from plc_runtime.config.scenario import ScenarioConfig
from plc_runtime.faults.injection import FaultInjector
from plc_runtime.io.devices import DeviceSet
from plc_runtime.journal import JournalWriter
from plc_runtime.logic.program import CellProgram
from plc_runtime.robot.stopping import zone_stop_table
from plc_runtime.rtde.controller import ControllerState
from plc_runtime.scan.clock import Clock
from plc_runtime.scan.cycle import CellCycle, GeometrySource, ObservedCycle, ScanObserver
from plc_runtime.scan.device_problems import DeviceProblemJournal
from plc_runtime.scan.executor import ScanExecutor


@dataclass
class ScanParts:
    """What a scan is made of, before its observers exist: what an observer factory builds from."""

    cfg: CellConfig
    scenario: ScenarioConfig | None
    clock: Clock
    devices: DeviceSet
    controller: ControllerState
    program: CellProgram
    journal: JournalWriter | None
    injector: FaultInjector
    cell: CellCycle


ObserverFactory = Callable[[ScanParts], Sequence[ScanObserver]]


@dataclass
class Scan:
    """A composed scan: its parts, the observed cycle and the executor that drives it."""

    parts: ScanParts
    cycle: ObservedCycle
    executor: ScanExecutor

    @property
    def cell(self) -> CellCycle:
        return self.parts.cell


def cell_program(cfg: CellConfig, program_class: type[CellProgram] | None = None) -> CellProgram:
    """The cell's program as every scan runs it: with the zone stop's rows of the stopping table
    measured on the robot model (the larger of those and the specified stop governs, docs/safety.md).
    Whatever runs the program outside a scan (replay, verify) takes it from here too."""
    return (program_class or CellProgram)(cfg, zone_stop_table(cfg))  # looked up at the call


def build_scan(
    cfg: CellConfig,
    scenario: ScenarioConfig | None,
    *,
    clock: Clock,
    journal: JournalWriter | None,
    stall: Callable[[float], None],
    controller: ControllerState | None = None,
    on_link: Callable[[bool], None] | None = None,
    geometry: GeometrySource | None = None,
    observers: ObserverFactory | None = None,
    executor_class: type[ScanExecutor] = ScanExecutor,
    scanner_transport: str = "direct",
) -> Scan:
    """Compose the scan of ``cfg`` (with ``scenario``'s people and fault plan, if any).

    ``scanner_transport="psenscan"`` routes every simulated scanner frame through the PSENscan
    codec (docs/psenscan.md); ``type: psenscan`` scanners always read the network.
    """
    devices = (
        DeviceSet.for_scenario(cfg, scenario, scanner_transport)
        if scenario is not None
        else DeviceSet(cfg, scanner_transport=scanner_transport)
    )
    controller = controller if controller is not None else ControllerState()
    program = cell_program(cfg)
    injector = FaultInjector(devices.plan, journal, stall, on_link)
    cell = CellCycle(program, devices, controller, journal, geometry=geometry)
    parts = ScanParts(cfg, scenario, clock, devices, controller, program, journal, injector, cell)
    chain: list[ScanObserver] = [injector, *(observers(parts) if observers is not None else ())]
    receivers = devices.receivers()
    if receivers and journal is not None:
        chain.append(DeviceProblemJournal(receivers, journal))
    cycle = ObservedCycle(cell, chain)
    executor = executor_class(
        clock, cycle, cfg.scan.period_s, cfg.scan.watchdog_s, cfg.scan.watchdog_sensitivity
    )
    return Scan(parts, cycle, executor)
