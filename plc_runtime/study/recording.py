"""What a workflow run records, the files it leaves in its folder, and reading them back.

``WorkflowRecorder`` observes the lockstep scan (the scan + the real robot client on in-memory
RTDE bytes): before each scan it lets the workflow decide (``study/workflow.py``), after it it
notes the robot's row of that RTDE cycle (``LockstepRobot`` records them), where the operator is,
and every scanner output edge with the scan that published the new speed (``EdgeRecorder``).
``write_run`` puts it in the run's folder next to the journal that ``simulate`` writes:

- ``workflow.jsonl``: the workflow's events (kit ready, walks, assembly start, unit done);
- ``robot.csv.gz``: one row per RTDE cycle, as the robot client saw and did it, plus the tracked
  person's floor position (gzip without a time stamp, so the same run gives the same bytes);
- ``edges.csv``: each OSSD or warning-output edge the program reacted to (a new speed, or a new
  zone of the scanner's quadrant), with the scan that published the reaction;
- ``run.json``: the run's mode, seed, units (0 with a shift), end, shift and the config figures the
  KPIs need.

``read_run`` gives back the same ``RunRecord``; the KPIs (``study/kpi.py``) are computed from it.
"""

from __future__ import annotations

import csv
import gzip
import io
import json
import math
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

from plc_runtime.config.cell import QUADRANTS, CellConfig, quadrant_of_y
from plc_runtime.config.scenario import ScenarioConfig
from plc_runtime.image import InputImage, OutputImage, ScannerFrame
from plc_runtime.io.person import Person
from plc_runtime.robot.step import RobotStep
from plc_runtime.scan.cycle import CellCycle, ScanObserver
from plc_runtime.sim.lockstep import LockstepRobot, TraceRow
from plc_runtime.sim.runner import RobotSide
from plc_runtime.study.workflow import Workflow, WorkflowEvent, ideal_ct_s
from plc_runtime.wiring import ScanParts

EDGE_WINDOW_SCANS = 5  # a speed change this many scans after an edge still counts as its reaction

ROBOT_COLUMNS = (
    "t_s", "speed_scaling", "safety_mode", "stop_category", "zone_left", "zone_right", "applied_fraction",
    "tcp_x_m", "tcp_y_m", "tcp_z_m", "tcp_speed_mps", "max_joint_speed_rad_s", "standstill",
    "target_quadrant", "parts_sorted", "units_done", "lyapunov_v", "lyapunov_v_seed", "violation", "job",
    "person_x_m", "person_y_m",
)  # fmt: skip


@dataclass(frozen=True, slots=True)
class ReactionEdge:
    """A scanner output edge and the scan that published the program's reaction to it.

    ``t_edge_s`` is when the scanner put the new level on its wires (the frame's capture time plus
    its output delay: the sensor part ends here); ``t_publish_s`` the scan whose image carried the
    reaction: a new safe fraction or, where the speed stays (the other quadrant in ``proposed``, a
    field while already stopped), a new zone of the scanner's quadrant.
    """

    t_edge_s: float
    t_publish_s: float
    scanner: str
    quadrant: int
    output: str  # protective | warning
    entering: bool
    fraction_before: float
    fraction_after: float
    zone_after: int

    @property
    def speed_changed(self) -> bool:
        return self.fraction_after != self.fraction_before


@dataclass
class RunInfo:
    """run.json: what the run was and the figures of its config the KPIs use."""

    mode: str
    seed: int
    units: int
    end_s: float  # the run's end: the last unit's completion, or the time limit
    ideal_ct_s: float
    rt_sensor_s: float  # the scanners' response time (the sensor part of the reaction time)
    rtde_period_s: float
    scan_period_s: float
    robot_assembles: bool
    operator: str = ""
    halted: str = ""  # why the run ended before its units ("" = it did not)
    shift_s: float = 0.0  # workflow.shift_s: the run made units until it ended (0: no shift)


@dataclass
class RunRecord:
    info: RunInfo
    events: list[WorkflowEvent] = field(default_factory=list)
    journal: list[dict[str, Any]] = field(default_factory=list)
    rows: list[TraceRow] = field(default_factory=list)
    person_xy: list[tuple[float, float]] = field(default_factory=list)  # per row; nan: nobody
    edges: list[ReactionEdge] = field(default_factory=list)


@dataclass(frozen=True, slots=True)
class ScannerWiring:
    """What the edge recorder needs of a scanner: its quadrant and its output delay after capture."""

    quadrant: int
    output_delay_s: float


@dataclass(slots=True)
class _Pending:
    t_edge_s: float
    scanner: str
    quadrant: int
    output: str
    entering: bool
    fraction_before: float
    zone_before: int
    scans: int = 0


class EdgeRecorder:
    """Finds the scanners' output edges in the scans' inputs and the scan that published the
    program's reaction (a new speed, else a new zone of the scanner's quadrant).

    An edge with no reaction within ``EDGE_WINDOW_SCANS`` (one the zone already showed, from a
    second field) is dropped; a newer edge replaces a pending one.
    """

    def __init__(self, wiring: list[ScannerWiring]):
        self.wiring = wiring
        self.edges: list[ReactionEdge] = []
        self._frames: tuple[ScannerFrame, ...] | None = None
        self._levels: list[tuple[bool, tuple[bool, ...]]] | None = None
        self._last: OutputImage | None = None
        self._pending: _Pending | None = None

    def after_scan(self, inputs: InputImage | None, outputs: OutputImage | None) -> None:
        if inputs is None or outputs is None:
            return
        frames = inputs.scanners
        last = self._last
        if frames is not self._frames:  # the devices hand out the same frames while nothing changes
            levels = [(all(p.level_a and p.level_b for p in f.ossd), f.warning_free) for f in frames]
            if self._levels is not None and last is not None:
                for i, (old, new) in enumerate(zip(self._levels, levels, strict=False)):
                    if old == new or i >= len(self.wiring):
                        continue
                    protective = old[0] != new[0]
                    quadrant = self.wiring[i].quadrant
                    self._pending = _Pending(
                        frames[i].capture_t_s + self.wiring[i].output_delay_s,
                        frames[i].name,
                        quadrant,
                        "protective" if protective else "warning",
                        not new[0] if protective else sum(new[1]) < sum(old[1]),
                        last.safe_fraction,
                        int(last.zones[quadrant]),
                    )
            self._frames, self._levels = frames, levels
        pending = self._pending
        if pending is not None:
            fraction, zone = outputs.safe_fraction, int(outputs.zones[pending.quadrant])
            if fraction != pending.fraction_before or zone != pending.zone_before:
                self.edges.append(
                    ReactionEdge(
                        pending.t_edge_s,
                        outputs.t_s,
                        pending.scanner,
                        pending.quadrant,
                        pending.output,
                        pending.entering,
                        pending.fraction_before,
                        fraction,
                        zone,
                    )
                )
                self._pending = None
            else:
                pending.scans += 1
                if pending.scans > EDGE_WINDOW_SCANS:
                    self._pending = None
        self._last = outputs


def robot_quadrants(cycle: LockstepRobot) -> set[int]:
    """The quadrants the robot is in: its TCP's and its current motion's (0 left, 1 right)."""
    robot = cycle.robot
    tcp = QUADRANTS.index(quadrant_of_y(cycle.cfg, float(robot.tcp_cell_m[1])))
    return {tcp, robot.task.target_quadrant}


class WorkflowRecorder(ScanObserver):
    """Observes the lockstep scan: the workflow decides before each scan, the run is recorded after it.

    It comes before the ``LockstepRobot`` among the observers, so its ``after_scan`` sees the
    robot's step of that scan. ``write`` leaves the run's files beside the journal; ``record``
    is then what they hold.
    """

    def __init__(
        self,
        cfg: CellConfig,
        scenario: ScenarioConfig,
        cell: CellCycle,
        lockstep: LockstepRobot,
        workflow: Workflow,
        wiring: list[ScannerWiring],
        tracked: Person | None,
        resets_s: tuple[float, ...] = (),
    ):
        self.cfg = cfg
        self.scenario = scenario
        self.cell = cell
        self.resets_s = resets_s  # the fault plan's Reset presses
        self.halted: str | None = None
        self.lockstep = lockstep
        self.workflow = workflow
        self.edges = EdgeRecorder(wiring)
        self.tracked = tracked
        self.person_xy: list[tuple[float, float]] = []
        self.record: RunRecord | None = None
        self._rows_seen = 0

    @property
    def rows(self) -> list[TraceRow]:
        assert self.lockstep.trace is not None, "the lockstep robot records its rows"
        return self.lockstep.trace

    @property
    def finished(self) -> bool:
        """Every unit done, or a latched fault holds the robot with no Reset planned after it."""
        return self.workflow.done or self.halted is not None

    def before_scan(self, scan: int, t_ns: int) -> None:
        self.workflow.before_scan(scan, t_ns / 1e9, robot_quadrants(self.lockstep))

    def after_scan(self, scan: int, t_ns: int) -> None:
        t_s = t_ns / 1e9
        rows = self.rows
        if len(rows) != self._rows_seen:  # the robot client stepped in this scan
            self._rows_seen = len(rows)
            self.workflow.after_robot_step(self.lockstep.robot.task.progress.kits)
            where = self.tracked.position(t_s) if self.tracked is not None else None
            self.person_xy.append(where if where is not None else (math.nan, math.nan))
        latest = self.cell.latest
        self.edges.after_scan(self.cell.latest_input, latest)
        faults = latest.active_faults if latest is not None else ()
        if faults and self.halted is None and not any(r > t_s for r in self.resets_s):
            # A latched fault holds the robot until a Reset edge, and the workflow's operator
            # presses none: the run can only wait for its time limit, so it ends here.
            self.halted = f"latched fault {'+'.join(faults)} at {t_s:.3f} s, and no Reset planned after it"

    def side(self) -> RobotSide:
        """The recorder wraps the robot: the workflow decides before the scan and sees its step after."""
        return RobotSide([self, self.lockstep], robot=self.lockstep.robot, recorder=self)

    def write(self, out: Path, simulated_s: float, journal: list[dict[str, Any]]) -> None:
        """The run's record (``record``) and its files in ``out``, beside the journal."""
        self.record = self._record(journal)
        write_run(out, self.record)

    def _record(self, journal: list[dict[str, Any]]) -> RunRecord:
        cfg, scenario, workflow = self.cfg, self.scenario, self.workflow
        config = workflow.config
        done = [e.t_s for e in workflow.events if e.event == "unit_done"]
        info = RunInfo(
            mode=cfg.cell.mode,
            seed=scenario.seed,
            units=config.units if config.shift_s is None else 0,  # 0: units until the shift ends
            # not done: the time limit (the run's planned time, a shift's end); a run halted by a
            # latched fault stays stopped from the halt to it (the journal's last mode is the stop),
            # which its availability then shows
            end_s=done[-1] if workflow.done else scenario.length_s,
            ideal_ct_s=ideal_ct_s(cfg, config),
            rt_sensor_s=max((s.response_time_s for s in cfg.scanners), default=0.0),
            rtde_period_s=1.0 / cfg.rtde.base_rate_hz,
            scan_period_s=cfg.scan.period_s,
            robot_assembles=workflow.operator is None and cfg.cell.mode == "autonomous",
            operator=workflow.operator.person.name if workflow.operator is not None else "",
            halted=self.halted or "",
            shift_s=config.shift_s or 0.0,
        )
        return RunRecord(
            info, list(workflow.events), journal, list(self.rows), list(self.person_xy), self.edges.edges
        )


def workflow_recorder(parts: ScanParts) -> WorkflowRecorder:
    """The robot client filling the workflow's stations, its operator among the scenario's persons."""
    scenario, cfg, devices = parts.scenario, parts.cfg, parts.devices
    assert scenario is not None and scenario.workflow is not None
    workflow = Workflow(cfg, scenario.workflow, scenario.seed)
    persons = devices.world.persons
    if workflow.operator is not None:
        persons.append(workflow.operator.person)  # the devices see everyone in this list
    tracked = workflow.operator.person if workflow.operator is not None else (persons[0] if persons else None)
    robot = RobotStep(cfg, stations=workflow.board)
    lockstep = LockstepRobot(cfg, parts.cell, robot=robot, record=True, link_lost=parts.injector.link_lost)
    wiring = [
        ScannerWiring(QUADRANTS.index(s.quadrant), device.output_delay_s)
        for s, device in zip(cfg.scanners, devices.scanners, strict=True)
    ]
    resets = tuple(window.start_s for window in devices.plan.of_kind("reset_edge"))
    return WorkflowRecorder(cfg, scenario, parts.cell, lockstep, workflow, wiring, tracked, resets)


def workflow_robot(parts: ScanParts) -> RobotSide:
    """The robot side of a workflow run, for ``simulate``."""
    return workflow_recorder(parts).side()


# -- files ----------------------------------------------------------------------------------------


def _number(value: float, digits: int) -> str:
    return f"{value:.{digits}f}" if math.isfinite(value) else repr(value)


def _robot_line(row: TraceRow, person: tuple[float, float]) -> str:
    x, y, z = row.tcp_cell_m
    job = row.job.replace(",", ";")
    return (
        f"{row.t_s:.6f},{row.speed_scaling:.6f},{row.safety_mode},{row.stop_category},{row.zones[0]},"
        f"{row.zones[1]},{row.applied_fraction:.6f},{x:.4f},{y:.4f},{z:.4f},{row.tcp_speed_mps:.4f},"
        f"{row.max_joint_speed_rad_s:.4f},{int(row.standstill)},{row.target_quadrant},{row.parts_sorted},"
        f"{row.units_done},{row.lyapunov_v:.6g},{row.lyapunov_v_seed:.6g},{int(row.violation)},{job},"
        f"{_number(person[0], 4)},{_number(person[1], 4)}\n"
    )


def write_run(folder: Path, record: RunRecord) -> None:
    """workflow.jsonl, robot.csv.gz, edges.csv and run.json (the journal is already there)."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "workflow.jsonl").write_text("".join(e.line() + "\n" for e in record.events), encoding="utf-8")
    text = io.StringIO()
    text.write(",".join(ROBOT_COLUMNS) + "\n")
    for row, person in zip(record.rows, record.person_xy, strict=True):
        text.write(_robot_line(row, person))
    with (
        (folder / "robot.csv.gz").open("wb") as raw,
        gzip.GzipFile(filename="", mode="wb", fileobj=raw, mtime=0, compresslevel=6) as packed,
    ):
        packed.write(text.getvalue().encode("utf-8"))
    with (folder / "edges.csv").open("w", encoding="utf-8", newline="") as f:
        writer = csv.writer(f, lineterminator="\n")
        writer.writerow([x.name for x in fields(ReactionEdge)])
        for edge in record.edges:
            writer.writerow(
                [
                    f"{edge.t_edge_s:.6f}",
                    f"{edge.t_publish_s:.6f}",
                    edge.scanner,
                    edge.quadrant,
                    edge.output,
                    int(edge.entering),
                    f"{edge.fraction_before:.6f}",
                    f"{edge.fraction_after:.6f}",
                    edge.zone_after,
                ]
            )
    (folder / "run.json").write_text(json.dumps(asdict(record.info), indent=1) + "\n", encoding="utf-8")


def _row(values: dict[str, str]) -> tuple[TraceRow, tuple[float, float]]:
    number = float
    row = TraceRow(
        t_s=number(values["t_s"]),
        speed_scaling=number(values["speed_scaling"]),
        safety_mode=int(values["safety_mode"]),
        stop_category=int(values["stop_category"]),
        zones=(int(values["zone_left"]), int(values["zone_right"])),
        applied_fraction=number(values["applied_fraction"]),
        tcp_cell_m=(number(values["tcp_x_m"]), number(values["tcp_y_m"]), number(values["tcp_z_m"])),
        tcp_speed_mps=number(values["tcp_speed_mps"]),
        max_joint_speed_rad_s=number(values["max_joint_speed_rad_s"]),
        standstill=values["standstill"] == "1",
        target_quadrant=int(values["target_quadrant"]),
        parts_sorted=int(values["parts_sorted"]),
        units_done=int(values["units_done"]),
        lyapunov_v=number(values["lyapunov_v"]),
        lyapunov_v_seed=number(values["lyapunov_v_seed"]),
        violation=values["violation"] == "1",
        job=values["job"],
    )
    return row, (number(values["person_x_m"]), number(values["person_y_m"]))


def read_run(folder: Path) -> RunRecord:
    """The record of a run folder that ``write_run`` (and ``simulate``'s journal) filled."""
    info = RunInfo(**json.loads((folder / "run.json").read_text(encoding="utf-8")))
    events = [
        WorkflowEvent.parse(line)
        for line in (folder / "workflow.jsonl").read_text(encoding="utf-8").splitlines()
        if line
    ]
    journal = [
        json.loads(line)
        for line in (folder / "journal.jsonl").read_text(encoding="utf-8").splitlines()
        if line
    ]
    rows, person = [], []
    with gzip.open(folder / "robot.csv.gz", "rt", encoding="utf-8", newline="") as f:
        for values in csv.DictReader(f):
            row, xy = _row(values)
            rows.append(row)
            person.append(xy)
    edges = []
    with (folder / "edges.csv").open(encoding="utf-8", newline="") as f:
        for values in csv.DictReader(f):
            edges.append(
                ReactionEdge(
                    float(values["t_edge_s"]),
                    float(values["t_publish_s"]),
                    values["scanner"],
                    int(values["quadrant"]),
                    values["output"],
                    values["entering"] == "1",
                    float(values["fraction_before"]),
                    float(values["fraction_after"]),
                    int(values["zone_after"]),
                )
            )
    return RunRecord(info, events, journal, rows, person, edges)
