"""The bridge's link to a UR controller: the project's RTDE client, the arm's state in, the slider out.

``RobotLink.open()`` connects to ``host:port``, negotiates protocol 2, reads the controller
version and picks the rate (125 Hz for a CB3, below major version 5; 500 Hz for an e-Series),
subscribes the arm's state and sets up the slider inputs. A slider another client holds
(``IN_USE``, e.g. while ur_robot_driver runs) is ``SliderInUse``: the bridge never steals it.

``run()`` then, per data package: writes the arm's joints into the bridge's own controller state
in the registers the robot client uses (docs/registers.md), so the scan's geometry is the pin
model's forward kinematics of ``actual_q`` (``RobotMirror``, the daemon's own code); and writes
the slider when ``SliderWriter`` says so. A lost link is reconnected with backoff; meanwhile the
geometry is unknown, which the program reads as the robot in both quadrants (the safe direction).
"""

from __future__ import annotations

import asyncio
import contextlib
import math
import time
from collections.abc import Callable
from typing import Any

from plc_runtime.bridge.slider import SliderPolicy, SliderWriter
from plc_runtime.config.cell import QUADRANTS, CellConfig, quadrant_of_y
from plc_runtime.image import RobotGeometry, SafetyMode
from plc_runtime.robot.mirror import RobotMirror
from plc_runtime.rtde import codec
from plc_runtime.rtde.client import RtdeClient, RtdeError
from plc_runtime.rtde.controller import ControllerState, RtdeInputs

OUTPUTS = (
    "timestamp",
    "actual_q",
    "actual_qd",
    "actual_TCP_pose",
    "safety_mode",
    "safety_status_bits",
    "runtime_state",
    "robot_mode",
    "speed_scaling",
    "target_speed_fraction",
)
SLIDER_INPUTS = ("speed_slider_mask", "speed_slider_fraction")
STOPPED_MODES = {
    SafetyMode.PROTECTIVE_STOP,
    SafetyMode.SAFEGUARD_STOP,
    SafetyMode.SYSTEM_EMERGENCY_STOP,
    SafetyMode.ROBOT_EMERGENCY_STOP,
    SafetyMode.VIOLATION,
    SafetyMode.FAULT,
}
_STATUS_STANDSTILL = 1 << 1
_Q = tuple(f"input_double_register_{24 + i}" for i in range(6))
_QD = tuple(f"input_double_register_{30 + i}" for i in range(6))
_HEARTBEAT, _TARGET, _STATUS = "input_int_register_24", "input_int_register_25", "input_int_register_26"


class SliderInUse(Exception):
    """Another RTDE client holds the speed slider inputs."""


def rate_for(version: tuple[int, int, int, int]) -> float:
    """The controller's own rate: 500 Hz from major version 5 (e-Series), 125 Hz before (CB3)."""
    return 500.0 if version[0] >= 5 else 125.0


def held_inputs(error: str) -> list[str]:
    """The input names an RtdeError's message reports IN_USE."""
    return [part.split("=")[0].strip() for part in error.split(":")[-1].split(",") if codec.IN_USE in part]


class RobotLink:
    """One UR controller, seen and regulated by the bridge."""

    def __init__(
        self,
        cfg: CellConfig,
        host: str,
        controller: ControllerState,
        fraction: Callable[[], float | None],
        policy: SliderPolicy,
        port: int = 30004,
        on_link: Callable[[bool, str], None] | None = None,
        clock: Callable[[], float] = time.monotonic,
    ):
        self.cfg = cfg
        self.client = RtdeClient(host, port, timeout_s=2.0)
        self.controller = controller
        self.fraction = fraction
        self.writer = SliderWriter(policy)
        self.on_link = on_link
        self.clock = clock
        self.mirror = RobotMirror(cfg)  # this thread's own model: the scan's mirror is another
        self.version: tuple[int, int, int, int] = (0, 0, 0, 0)
        self.rate_hz = 125.0
        self.up = False
        self.latest: dict[str, Any] | None = None
        self.packages = 0
        self.reconnects = 0
        self.slider_recipe = 0
        self._heartbeat = 0
        self._lookahead_s = max(cfg.robot.stopping_time_s, 0.1)

    async def open(self) -> None:
        client = self.client
        await client.connect()
        await client.negotiate(2, fallback=False)
        self.version = await client.controller_version()
        self.rate_hz = rate_for(self.version)
        await client.setup_outputs(OUTPUTS, self.rate_hz)
        try:
            self.slider_recipe = await client.setup_inputs(SLIDER_INPUTS)
        except RtdeError as exc:
            if codec.IN_USE in str(exc):
                await client.close()
                raise SliderInUse(", ".join(held_inputs(str(exc))) or ", ".join(SLIDER_INPUTS)) from None
            raise
        await client.start()
        self.up = True
        self.writer.forget()

    # -- the arm into the bridge's controller state -------------------------------------------
    def beat(self) -> None:
        """The bridge is the robot side of its own scan: its heartbeat says the bridge runs."""
        self._heartbeat = (self._heartbeat + 1) & 0x7FFFFFFF
        self.controller.apply((_HEARTBEAT,), (self._heartbeat,))

    def _apply(self, values: dict[str, Any]) -> None:
        q = tuple(float(v) for v in values["actual_q"])
        qd = tuple(float(v) for v in values["actual_qd"])
        if not all(math.isfinite(v) for v in q + qd):
            return
        ahead = tuple(a + b * self._lookahead_s for a, b in zip(q, qd, strict=True))
        later = self.mirror.geometry(RtdeInputs(heartbeat_changes=1, q_rad=ahead, qd_rad_s=qd), 0.0)
        status = _STATUS_STANDSTILL if self._standstill(values, q, qd) else 0
        self._heartbeat = (self._heartbeat + 1) & 0x7FFFFFFF
        self.controller.apply(
            (*_Q, *_QD, _HEARTBEAT, _TARGET, _STATUS),
            (*q, *qd, self._heartbeat, self._quadrant(later), status),
        )

    def _quadrant(self, geometry: RobotGeometry) -> int:
        """Where the TCP will be after the stopping time at its present joint speeds."""
        return QUADRANTS.index(quadrant_of_y(self.cfg, float(geometry.points_m[0][1])))

    def _standstill(self, values: dict[str, Any], q: tuple[float, ...], qd: tuple[float, ...]) -> bool:
        """What the bridge can know of a stop (docs/bridge.md): every joint slower than the cell's
        standstill speed; or the controller in a safety stop; or, under the floor policy, the
        controller applying the floor and the TCP no faster than the floor of full speed."""
        if max(abs(v) for v in qd) <= self.cfg.robot.standstill_speed_rad_s:
            return True
        if values["safety_mode"] in STOPPED_MODES:
            return True
        policy = self.writer.policy
        if policy.name != "floor" or float(values["target_speed_fraction"]) > policy.floor + 1e-9:
            return False
        now = self.mirror.geometry(RtdeInputs(heartbeat_changes=1, q_rad=q, qd_rad_s=qd), 0.0)
        return now.tcp_speed_mps <= 1.5 * policy.floor * self.cfg.speeds.full_tcp_mps

    # -- the loop -------------------------------------------------------------------------------
    async def _write_slider(self) -> None:
        fraction = self.fraction()
        if fraction is None:
            return
        now = self.clock()
        value = self.writer.due(fraction, now)
        if value is not None:
            await self.client.send(self.slider_recipe, (1, value))
            self.writer.written(value, now)

    async def run(self) -> None:
        """Until cancelled: packages in, slider out; a lost link reconnects with backoff."""
        while True:
            try:
                values = await self.client.receive(timeout_s=1.0)
                self.latest = values
                self.packages += 1
                self._apply(values)
                await self._write_slider()
            except RtdeError as exc:
                await self._lost(str(exc))

    async def _lost(self, reason: str) -> None:
        self.up = False
        if self.on_link is not None:
            self.on_link(False, reason)
        backoff_s = 0.1
        while True:
            await asyncio.sleep(backoff_s)
            try:
                await self.client.reconnect()
            except RtdeError as exc:
                if codec.IN_USE in str(exc):
                    raise SliderInUse(", ".join(held_inputs(str(exc))) or ", ".join(SLIDER_INPUTS)) from None
                backoff_s = min(2.0 * backoff_s, 2.0)
                continue
            break
        self.reconnects += 1
        self.writer.forget()
        self.up = True
        if self.on_link is not None:
            self.on_link(True, f"reconnected to {self.client.host}:{self.client.port}")

    async def keep_beating(self, period_s: float = 0.02) -> None:
        while True:
            await asyncio.sleep(period_s)
            self.beat()

    async def close(self) -> None:
        with contextlib.suppress(RtdeError, OSError):
            await self.client.close()
