"""Lockstep closed loop: the daemon's scan and the robot client in one process, on the same RTDE bytes.

``InMemoryLink`` (``rtde/memory.py``) joins a ``codec.ClientSession`` (the robot client's side) to
a ``codec.ServerSession`` (the controller's side) with no socket: every request, reply, data
package and input package is encoded and decoded exactly as on TCP. ``LockstepRobot`` observes a
``CellCycle``: after each scan whose time enters a new RTDE cycle it builds the robot
connection's data package from the image just published (``ControllerState`` getters, the
mirror's robot sample: the server's own path), hands the bytes to the client session, runs
``RobotStep.step`` and feeds the client's input package back through the server session into
``ControllerState.apply``, so the next scan sees the arm's new joints. The executor
(``ScanExecutor`` on a ``VirtualClock``) drives the ``ObservedCycle`` like any ``ScanCycle``::

    cycle, robot = lockstep(cfg, CellCycle(program, devices, controller, journal))
    ScanExecutor(VirtualClock(), cycle, ...).run(until_t_s=...)
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from plc_runtime.config.cell import CellConfig
from plc_runtime.robot.mirror import RobotMirror
from plc_runtime.robot.step import INPUT_NAMES, OUTPUT_NAMES, RobotStep
from plc_runtime.rtde.controller import UPTIME_ORIGIN_S, CycleView
from plc_runtime.rtde.memory import InMemoryLink
from plc_runtime.scan.cycle import CellCycle, ObservedCycle, ScanObserver


@dataclass(frozen=True, slots=True)
class TraceRow:
    """One RTDE cycle of a lockstep run, as the robot client saw and did it."""

    t_s: float
    speed_scaling: float
    safety_mode: int
    stop_category: int
    zones: tuple[int, int]
    applied_fraction: float
    tcp_cell_m: tuple[float, float, float]
    tcp_speed_mps: float
    max_joint_speed_rad_s: float
    standstill: bool
    target_quadrant: int
    parts_sorted: int
    units_done: int
    lyapunov_v: float
    lyapunov_v_seed: float
    violation: bool
    job: str = ""  # the task's job at this cycle ("sort gear", "hand over", "wait", ...)


class LockstepRobot(ScanObserver):
    """The robot client stepped after each scan that enters a new RTDE cycle, over in-memory bytes."""

    def __init__(
        self,
        cfg: CellConfig,
        cycle: CellCycle,
        robot: RobotStep | None = None,
        mirror: RobotMirror | None = None,
        record: bool = False,
        link_lost: Callable[[float], bool] | None = None,
    ):
        self.cfg = cfg
        self.cycle = cycle
        self.robot = robot if robot is not None else RobotStep(cfg)
        self.mirror = mirror if mirror is not None else RobotMirror(cfg)
        if cycle.geometry is None:
            cycle.geometry = self.mirror.geometry
        self.rate_hz = cfg.rtde.base_rate_hz
        self.link = InMemoryLink(cfg, cycle.controller)
        self.recipe_id = self.link.setup(OUTPUT_NAMES, self.rate_hz, INPUT_NAMES)
        # The arm's state is there before streaming starts, as over a socket.
        self.link.request(self.link.client.send_inputs(self.recipe_id, self.robot.inputs()))
        self.link.start()
        self.rtde_cycle = -1
        self.trace: list[TraceRow] | None = [] if record else None
        self.link_lost = link_lost

    def after_scan(self, scan: int, t_ns: int) -> None:
        rtde_cycle = int(t_ns * self.rate_hz // 1_000_000_000)
        if rtde_cycle != self.rtde_cycle:
            self.rtde_cycle = rtde_cycle
            # A lost link (fault plan robot_link_loss): no packages either way; the client, with
            # no data, stops its arm (category 1) and holds it, as over a socket.
            if self.link_lost is not None and self.link_lost(t_ns / 1e9):
                self.robot.hold_without_link(1.0 / self.rate_hz)
            else:
                self._robot_cycle(rtde_cycle)

    def _robot_cycle(self, rtde_cycle: int) -> None:
        image = self.cycle.latest
        assert image is not None
        controller = self.cycle.controller
        view = CycleView(
            image, UPTIME_ORIGIN_S + rtde_cycle / self.rate_hz, self.mirror.sample(controller.scan_inputs)
        )
        values = self.link.data_package(view)
        inputs = self.robot.step(values)
        self.link.request(self.link.client.send_inputs(self.recipe_id, inputs))
        if self.trace is not None:
            self.trace.append(self._row(image.t_s, values))

    def _row(self, t_s: float, values: dict[str, Any]) -> TraceRow:
        robot = self.robot
        report = robot.report
        assert report is not None
        x, y, z = (float(v) for v in robot.tcp_cell_m)
        progress = robot.task.progress
        return TraceRow(
            t_s=t_s,
            speed_scaling=float(values["speed_scaling"]),
            safety_mode=int(values["safety_mode"]),
            stop_category=robot.category,
            zones=(int(values[OUTPUT_NAMES[6]]), int(values[OUTPUT_NAMES[7]])),
            applied_fraction=report.applied_fraction,
            tcp_cell_m=(x, y, z),
            tcp_speed_mps=robot.tcp_speed_mps,
            max_joint_speed_rad_s=float(np.max(np.abs(robot.arm.qd))),
            standstill=report.standstill,
            target_quadrant=robot.task.target_quadrant,
            parts_sorted=progress.parts_sorted,
            units_done=progress.units_done,
            lyapunov_v=report.lyapunov_v,
            lyapunov_v_seed=report.lyapunov_v_seed,
            violation=report.violation,
            job=progress.job,
        )


def lockstep(
    cfg: CellConfig, cell: CellCycle, record: bool = False, link_lost: Callable[[float], bool] | None = None
) -> tuple[ObservedCycle, LockstepRobot]:
    """The cell's scan with the robot client in lockstep: the cycle to drive and the robot side."""
    robot = LockstepRobot(cfg, cell, record=record, link_lost=link_lost)
    return ObservedCycle(cell, [robot]), robot
