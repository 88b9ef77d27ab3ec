"""A test bench for the cell program: healthy devices by default, each input settable, time in scans.

It plays the devices the way io/ does (OSSD pulse counters that advance every 40 ms, scanner
frames every 30 ms stamped with their capture time) so that tests can break one thing at a time.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from plc_runtime.config.cell import CellConfig
from plc_runtime.config.load import load_cell
from plc_runtime.image import (
    EStopFrame,
    InputImage,
    OperatorCommands,
    OssdPair,
    OutputImage,
    RobotGeometry,
    RobotInputs,
    ScannerFrame,
    SkeletonFrame,
)
from plc_runtime.logic.program import CellProgram
from tests.conftest import CONFIGS

FRAME_PERIOD_S = 0.030
TEST_PULSE_PERIOD_S = 0.040  # each OSSD tests itself this often, channel b half a period after a


def cell(*overrides: str, name: str = "cell.yaml") -> CellConfig:
    """A shipped cell; its camera is off unless an override turns it on (the bench plays the
    camera only when a test gives it skeleton frames)."""
    return load_cell(CONFIGS / name, ("camera.enabled=false", *overrides))


def connected_robot(
    tcp: tuple[float, float, float] = (0.6, 0.2, 1.0), target: int = 0, **fields: object
) -> RobotInputs:
    """A robot client that has sent its heartbeat, its TCP at ``tcp``, moving to quadrant ``target``."""
    return RobotInputs(
        connected=True, heartbeat=1, target_quadrant=target, geometry=geometry_at(tcp), **fields
    )  # type: ignore[arg-type]


@dataclass
class ScannerState:
    protective_free: bool = True
    warning_free: bool = True
    channel_a: bool | None = None  # None = follows the field
    channel_b: bool | None = None
    pulses_a_frozen: int | None = None  # a value = the counter stays there
    pulses_b_frozen: int | None = None
    frozen: ScannerFrame | None = None  # the frame the scanner keeps delivering
    field_set: int = 0


def skeleton_at(
    frame: int,
    capture_t_s: float,
    points: list[tuple[float, float, float]] | None,
    valid_count: int | None = None,
) -> SkeletonFrame:
    """A 32-joint skeleton: the given points repeated over the joints (None = nobody in view)."""
    joints = np.zeros((32, 3))
    valid = np.zeros(32, dtype=bool)
    if points:
        for index in range(32):
            joints[index] = points[index % len(points)]
        valid[: valid_count if valid_count is not None else 32] = True
    return SkeletonFrame(frame=frame, capture_t_s=capture_t_s, joints_m=joints, valid=valid)


def geometry_at(
    tcp: tuple[float, float, float],
    wrist: tuple[float, float, float] | None = None,
    elbow: tuple[float, float, float] | None = None,
) -> RobotGeometry:
    points = np.array([tcp, wrist or tcp, elbow or tcp], dtype=float)
    return RobotGeometry(points_m=points)


@dataclass
class Bench:
    cfg: CellConfig = field(default_factory=cell)
    scan: int = 0
    t_s: float = 0.0
    estop_a: bool = True
    estop_b: bool = True
    reset: bool = False
    reset_button: bool = False
    stop_request: bool = False
    watchdog: bool = False
    robot: RobotInputs = field(default_factory=RobotInputs)
    skeleton: SkeletonFrame | None = None
    dt_s: float | None = None
    heartbeat_alive: bool = True  # with robot.connected: False = the heartbeat stopped, its age grows
    scanners: dict[str, ScannerState] = field(default_factory=dict)
    program: CellProgram = field(init=False)
    last: OutputImage | None = None
    last_image: InputImage | None = None

    def __post_init__(self) -> None:
        self.program = CellProgram(self.cfg)
        for s in self.cfg.scanners:
            self.scanners.setdefault(s.name, ScannerState())
        self.period_s = self.cfg.scan.period_s

    def __getitem__(self, name: str) -> ScannerState:
        return self.scanners[name]

    def frame(self, name: str) -> ScannerFrame:
        state = self.scanners[name]
        if state.frozen is not None:
            return state.frozen
        t = self.t_s
        a = state.protective_free if state.channel_a is None else state.channel_a
        b = state.protective_free if state.channel_b is None else state.channel_b
        pulses_a = int(t / TEST_PULSE_PERIOD_S) if state.pulses_a_frozen is None else state.pulses_a_frozen
        pulses_b = (
            int(t / TEST_PULSE_PERIOD_S + 0.5) if state.pulses_b_frozen is None else state.pulses_b_frozen
        )
        number = int(t / FRAME_PERIOD_S)
        return ScannerFrame(
            name=name,
            frame=number,
            capture_t_s=number * FRAME_PERIOD_S,
            ossd=(OssdPair(a, b, pulses_a, pulses_b),),
            warning_free=(state.warning_free and state.protective_free,),
            field_set=state.field_set,
        )

    def image(self) -> InputImage:
        return InputImage(
            scan=self.scan,
            t_s=self.t_s,
            dt_s=self.period_s if self.dt_s is None else self.dt_s,
            scanners=tuple(self.frame(s.name) for s in self.cfg.scanners),
            skeleton=self.skeleton,
            estop=EStopFrame(self.estop_a, self.estop_b, self.reset_button),
            robot=self.robot,
            commands=OperatorCommands(reset=self.reset, stop_request=self.stop_request),
            watchdog_tripped=self.watchdog,
        )

    def step(self, scans: int = 1) -> OutputImage:
        for _ in range(scans):
            self.last_image = self.image()
            self.last = self.program.scan(self.last_image)
            self.scan += 1
            self.t_s = round(self.scan * self.period_s, 9)
            if self.robot.connected:
                age_s = 0.0 if self.heartbeat_alive else self.robot.heartbeat_age_s + self.period_s
                self.robot = replace(self.robot, heartbeat_age_s=age_s)
        assert self.last is not None
        return self.last

    def run_for(self, seconds: float) -> list[OutputImage]:
        return [self.step() for _ in range(round(seconds / self.period_s))]

    def press_reset(self) -> OutputImage:
        """A Reset pulse of three scans (a rising edge, then FALSE again)."""
        self.reset = True
        out = self.step(3)
        self.reset = False
        self.step()
        return out

    def freeze(self, name: str) -> ScannerFrame:
        frame = self.frame(name)
        self.scanners[name].frozen = frame
        return frame
