"""Lockstep closed loop: the daemon's scan and the robot client in one process, on the same RTDE bytes.

``InMemoryLink`` joins a ``protocol.ClientSession`` (the robot client's side) to a
``protocol.ServerSession`` (the controller's side) with no socket: every request, reply, data
package and input package is encoded and decoded exactly as on TCP. ``LockstepCycle`` wraps a
``CellCycle``: after each scan whose time enters a new RTDE cycle it builds the robot
connection's data package from the image just published (``ControllerState`` getters, the
mirror's robot sample: the server's own path), hands the bytes to the client session, runs
``RobotStep.step`` and feeds the client's input package back through the server session into
``ControllerState.apply``, so the next scan sees the arm's new joints. The executor
(``scan.ScanExecutor`` on a ``VirtualClock``) drives it like any ``ScanCycle``.

A runner that builds its ``CellCycle`` itself wraps it with ``lockstep(cfg)``::

    cycle = lockstep(cfg)(CellCycle(program, devices, controller, journal))
    ScanExecutor(VirtualClock(), cycle, ...).run(until_t_s=...)
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from plc_runtime.config import CellConfig
from plc_runtime.cycle import CellCycle
from plc_runtime.image import InputImage, OutputImage
from plc_runtime.robot.mirror import RobotMirror
from plc_runtime.robot.step import INPUT_NAMES, OUTPUT_NAMES, RobotStep
from plc_runtime.rtde import protocol
from plc_runtime.rtde.controller import UPTIME_ORIGIN_S, ControllerState, CycleView, Getter


class LinkError(Exception):
    """The in-memory session refused something the robot client asked for (a bug, not a condition)."""


class InMemoryLink:
    """One RTDE connection without a socket: client requests -> server session -> replies -> client."""

    def __init__(self, cfg: CellConfig, controller: ControllerState, connection_id: int = 1):
        self.controller = controller
        self.server = protocol.ServerSession(
            connection_id, cfg.rtde.controller_version, cfg.rtde.base_rate_hz, protocol.InputOwnership()
        )
        self.client = protocol.ClientSession()
        self.notices: list[str] = []
        self._getters: list[Getter] = []

    def request(self, data: bytes) -> list[protocol.ClientEvent]:
        """Send client bytes to the server; apply what it yields; return the client's events."""
        reply, events = self.server.receive_data(data)
        for event in events:
            if isinstance(event, protocol.InputsWritten):
                self.notices += self.controller.apply(event.names, event.values)
            elif isinstance(event, protocol.Notice):
                self.notices.append(event.message)
            elif isinstance(event, protocol.CloseConnection):
                raise LinkError(event.reason)
        return self.client.receive_data(reply) if reply else []

    def _expect(self, data: bytes, kind: type[Any]) -> Any:
        for event in self.request(data):
            if isinstance(event, kind):
                return event
        raise LinkError(f"no {kind.__name__} for the request")

    def setup(self, outputs: Sequence[str], frequency_hz: float, inputs: Sequence[str]) -> int:
        """Protocol 2, one output recipe, one input recipe, start; returns the input recipe id."""
        client = self.client
        if not self._expect(client.request_protocol_version(2), protocol.ProtocolVersionReply).accepted:
            raise LinkError("protocol version 2 refused")
        if not self._expect(client.setup_outputs(outputs, frequency_hz), protocol.SetupReply).valid:
            raise LinkError(f"output recipe refused: {self.notices[-1:]}")
        reply = self._expect(client.setup_inputs(inputs), protocol.SetupReply)
        if not reply.valid:
            raise LinkError(f"input recipe refused: {self.notices[-1:]}")
        assert self.server.output is not None
        self._getters = self.controller.getters(self.server.output.recipe.names)
        return int(reply.recipe_id)

    def start(self) -> None:
        if not self._expect(self.client.start(), protocol.StartReply).accepted:
            raise LinkError("start refused")

    def data_package(self, view: CycleView) -> dict[str, Any]:
        """The server encodes one data package from ``view``; the client decodes it."""
        package = self.server.data_package([get(view) for get in self._getters])
        for event in self.client.receive_data(package):
            if isinstance(event, protocol.DataReceived):
                return dict(zip(self.client.output_names, event.values, strict=True))
        raise LinkError("the data package did not decode")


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


class LockstepCycle:
    """A ``ScanCycle``: the wrapped ``CellCycle``, then on each RTDE cycle one robot client step."""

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

    @property
    def latest(self) -> OutputImage | None:
        return self.cycle.latest

    @property
    def latest_input(self) -> InputImage | None:
        return self.cycle.latest_input

    def run_scan(self, scan: int, t_ns: int, dt_ns: int, watchdog_tripped: bool) -> None:
        self.cycle.run_scan(scan, t_ns, dt_ns, watchdog_tripped)
        rtde_cycle = int(t_ns * self.rate_hz // 1_000_000_000)
        if rtde_cycle != self.rtde_cycle:
            self.rtde_cycle = rtde_cycle
            # A lost link (fault plan robot_link_loss): no packages either way; the client, with
            # no data, stops its arm (category 1) and holds it, as over a socket.
            if self.link_lost is not None and self.link_lost(t_ns / 1e9):
                self.robot.hold_without_link(1.0 / self.rate_hz)
            else:
                self._robot_cycle(rtde_cycle)

    def force_safe(self, scan: int, t_ns: int, cause: str) -> None:
        self.cycle.force_safe(scan, t_ns, cause)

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
    cfg: CellConfig, record: bool = False, link_lost: Callable[[float], bool] | None = None
) -> Callable[[CellCycle], LockstepCycle]:
    """A factory for a runner: wraps each ``CellCycle`` it builds in a ``LockstepCycle``."""

    def wrap(cycle: CellCycle) -> LockstepCycle:
        return LockstepCycle(cfg, cycle, record=record, link_lost=link_lost)

    return wrap
