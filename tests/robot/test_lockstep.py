"""Closed loop in lockstep: the scan, the RTDE bytes and the robot client under the virtual clock.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from plc_runtime.config.cell import CellConfig
from plc_runtime.config.load import load_cell
from plc_runtime.config.person import PersonConfig, Waypoint
from plc_runtime.io.devices import DeviceSet
from plc_runtime.journal import JournalWriter
from plc_runtime.logic.program import CellProgram
from plc_runtime.rtde import registers as reg
from plc_runtime.rtde.controller import ControllerState, CycleView, RobotSample
from plc_runtime.scan.clock import VirtualClock
from plc_runtime.scan.cycle import CellCycle, ObservedCycle
from plc_runtime.scan.executor import ScanExecutor
from plc_runtime.sim.lockstep import LockstepRobot, TraceRow, lockstep
from tests.conftest import CONFIGS

CELL = load_cell(CONFIGS / "cell.yaml")
TCP_SPEED_TOLERANCE_MPS = 0.03  # path-error feedback and joint tracking above the commanded speed


def person(*waypoints: tuple[float, float, float, float]) -> PersonConfig:
    """Waypoints as (x_m, y_m, speed_mps, dwell_s)."""
    return PersonConfig("operator", tuple(Waypoint(x, y, speed, dwell) for x, y, speed, dwell in waypoints))


def run(
    cfg: CellConfig, persons: Sequence[PersonConfig], duration_s: float, journal: JournalWriter | None = None
) -> LockstepRobot:
    cycle, robot = lockstep(
        cfg, CellCycle(CellProgram(cfg), DeviceSet(cfg, persons), ControllerState(), journal), record=True
    )
    ScanExecutor(
        VirtualClock(), cycle, cfg.scan.period_s, cfg.scan.watchdog_s, cfg.scan.watchdog_sensitivity
    ).run(until_t_s=duration_s)
    return robot


def trace(cycle: LockstepRobot) -> list[TraceRow]:
    assert cycle.trace is not None
    return cycle.trace


def test_in_the_warning_field_of_its_quadrant_the_tcp_never_exceeds_the_collaborative_speed() -> None:
    # The person stops 3.5 m out in the left quadrant: in the warning field (4.0), not the protective (3.0).
    rows = trace(run(CELL, [person((4.6, 0.22, 1.0, 0.0), (3.5, 0.22, 1.0, 30.0))], 8.0))
    full = CELL.speeds.full_tcp_mps
    allowance_s = (1.0 - CELL.speeds.warning_fraction) * full / CELL.robot.category_2_deceleration_mps2 + 0.1
    window = int(allowance_s * CELL.rtde.base_rate_hz) + 1
    warned = [r for r in rows if r.zones[0] == 1 and r.tcp_cell_m[1] >= 0.0]
    assert warned and max(r.tcp_speed_mps for r in warned) > 0.2  # the task went on, slowed down
    for i, row in enumerate(rows):
        allowed = max(r.speed_scaling for r in rows[max(0, i - window) : i + 1]) * full
        assert row.tcp_speed_mps <= allowed + TCP_SPEED_TOLERANCE_MPS, (row.t_s, row.tcp_speed_mps, allowed)
    assert any(r.speed_scaling == CELL.speeds.warning_fraction for r in rows)


def test_in_the_protective_field_the_arm_stands_still_within_the_stopping_time_and_stays() -> None:
    # Into the left protective field at about t = 2.1 s, out again after 3 s.
    rows = trace(
        run(CELL, [person((4.6, 0.22, 1.0, 0.0), (2.5, 0.22, 1.0, 3.0), (5.0, 0.22, 1.6, 0.0))], 9.0)
    )
    first_stop = next(i for i, r in enumerate(rows) if r.stop_category in (1, 2))
    assert rows[first_stop].tcp_speed_mps > 0.05  # the arm was moving when the stop came
    stopped = [r for r in rows[first_stop:] if r.stop_category in (1, 2)]
    standstill_at = next(r.t_s for r in stopped if r.standstill)
    assert standstill_at - rows[first_stop].t_s <= CELL.robot.stopping_time_s
    after = [r for r in stopped if r.t_s >= standstill_at]
    assert all(r.standstill and r.max_joint_speed_rad_s <= CELL.robot.standstill_speed_rad_s for r in after)
    assert rows[-1].stop_category == -1 and not rows[-1].standstill  # it restarts once the field is clear


def test_with_the_person_in_the_other_quadrant_the_task_continues_on_its_side() -> None:
    # The person walks into the right protective field at once and stays there.
    rows = trace(run(CELL, [person((3.0, -0.22, 1.0, 0.0), (2.0, -0.22, 1.0, 60.0))], 14.0))
    occupied = [r for r in rows if r.zones[1] == 2]
    assert len(occupied) > 0.8 * len(rows)
    assert occupied[-1].parts_sorted - occupied[0].parts_sorted >= 3
    assert all(r.tcp_cell_m[1] >= CELL.area.centre_y_m for r in rows)
    assert sum(r.tcp_speed_mps > 0.05 for r in occupied) > 0.3 * len(occupied)


def test_the_quadrant_interlock_keeps_the_tcp_out_of_an_occupied_quadrant() -> None:
    # The task would go right after one short unit; the person holds the right danger zone.
    task = dataclasses.replace(CELL.task, avoid_occupied_quadrants=False, parts=(CELL.task.parts[0],))
    cfg = dataclasses.replace(
        CELL, task=dataclasses.replace(task, parts=(dataclasses.replace(task.parts[0], count=1),))
    )
    rows = trace(run(cfg, [person((2.0, -0.22, 1.0, 60.0))], 14.0))
    assert any(r.target_quadrant == 1 for r in rows)  # the task did want to cross
    assert all(r.tcp_cell_m[1] >= cfg.area.centre_y_m for r in rows)


def test_lockstep_runs_are_identical_on_the_same_inputs() -> None:
    persons = [person((4.6, 0.22, 1.0, 0.0), (2.5, 0.22, 1.0, 0.5), (5.0, 0.22, 1.6, 0.0))]
    assert trace(run(CELL, persons, 4.0)) == trace(run(CELL, persons, 4.0))


def test_ur5e_cell_runs_the_client_at_500_hz() -> None:
    cfg = load_cell(CONFIGS / "cell_ur5e.yaml")
    cycle = run(cfg, [], 3.0)
    rows = trace(cycle)
    assert len(rows) == 1500
    assert max(r.tcp_speed_mps for r in rows) > 0.2
    assert cycle.robot.model.arm.name == "ur5e"


def test_the_daemon_side_mirrors_the_client_joints_scan_by_scan() -> None:
    cycle = run(CELL, [], 2.0)
    inputs = cycle.cycle.controller.scan_inputs
    assert inputs.q_rad == tuple(float(v) for v in cycle.robot.arm.q)
    assert inputs.heartbeat == cycle.robot.heartbeat == 250
    geometry = cycle.cycle.latest_input.robot.geometry  # type: ignore[union-attr]
    assert geometry is not None
    # the scan's geometry is from the joints of the input package before the last one at most
    assert np.linalg.norm(geometry.points_m[0] - cycle.robot.tcp_cell_m) < 0.02


def shaky_cell() -> CellConfig:
    """Joints that can barely accelerate: the PD saturates at a dwell and V rises (a real violation)."""
    return load_cell(CONFIGS / "cell.yaml", ["robot.joint_acceleration_limits_rad_s2=[2, 2, 2, 2, 2, 2]"])


def test_a_lyapunov_violation_reaches_the_daemon_in_the_status_register() -> None:
    cycle = run(shaky_cell(), [], 3.0)
    assert cycle.robot.arm.monitor.violations >= 1
    rows = trace(cycle)
    assert any(r.violation for r in rows)


def test_the_daemon_journals_a_lyapunov_violation_and_mirrors_v(tmp_path: Path) -> None:
    cfg = shaky_cell()
    journal = JournalWriter(tmp_path / "journal.jsonl", threaded=False)
    cell = CellCycle(CellProgram(cfg), DeviceSet(cfg, ()), ControllerState(), journal)
    cycle = ObservedCycle(cell, [LockstepRobot(cfg, cell)])
    executor = ScanExecutor(VirtualClock(), cycle, cfg.scan.period_s, cfg.scan.watchdog_s, 3)
    register = cell.controller.getters([reg.OUT_LYAPUNOV_V])[0]
    mirrored: list[tuple[float, float]] = []
    while executor.stats.scans < 1500:  # 3 s
        executor.run(max_scans=executor.stats.scans + 1)
        latest, scanned = cell.latest, cell.latest_input
        assert latest is not None and scanned is not None
        mirrored.append((register(CycleView(latest, 0.0, RobotSample())), scanned.robot.lyapunov_v))
        if "lyapunov_violation" in latest.active_faults:
            break
    journal.close()
    assert '"what": "fault:lyapunov_violation", "old": "clear", "new": "active"' in (
        tmp_path / "journal.jsonl"
    ).read_text()
    assert latest.stop  # the violation latches a stop
    # output double register 40 carries the V the client had written when the scan started
    assert all(out == v for out, v in mirrored) and max(v for _, v in mirrored) > 0.0


class DeadClient(LockstepRobot):
    """The robot client stops answering at ``dies_at_s`` (its process is gone): no more input packages."""

    dies_at_s = 1.0

    def _robot_cycle(self, rtde_cycle: int) -> None:
        if rtde_cycle / self.rate_hz < self.dies_at_s:
            super()._robot_cycle(rtde_cycle)


def test_the_daemon_flags_robot_link_lost_when_the_heartbeat_stops() -> None:
    cell = CellCycle(CellProgram(CELL), DeviceSet(CELL, ()), ControllerState(), None)
    cycle = ObservedCycle(cell, [DeadClient(CELL, cell, record=True)])
    ScanExecutor(VirtualClock(), cycle, CELL.scan.period_s, CELL.scan.watchdog_s, 3).run(until_t_s=2.0)
    latest = cell.latest
    assert latest is not None and latest.stop
    assert any("link" in fault for fault in latest.active_faults)
