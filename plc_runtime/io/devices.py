"""The cell's devices and the people they see, sampled at one instant: what a scan reads.

``DeviceSet.sample(t, outputs)`` gives the frames of every device at scan time ``t``: the two
(or more) laser scanners, the depth camera, the e-stop and the Reset button. Each device is a
pure function of time, the world (the scenario's persons) and its part of the fault plan, so a
run under the virtual clock is reproducible and the daemon shows the same thing live. The only
input from the PLC is ``outputs.field_sets`` (the scanners' switch inputs).

Devices compute a new frame only at their own frame instants (a scanner revolution, a test
pulse, a camera delivery, a fault boundary) and hand out the cached frame between them, which
is what keeps a 500 Hz scan cheap.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

from plc_runtime.config.cell import CellConfig
from plc_runtime.config.faults import CAMERA_KINDS, FaultConfig, FaultPlan
from plc_runtime.config.person import PersonConfig
from plc_runtime.config.scenario import ScenarioConfig
from plc_runtime.image import EStopFrame, OutputImage, ScannerFrame, SkeletonFrame
from plc_runtime.io.buttons import Buttons
from plc_runtime.io.camera import DepthCamera
from plc_runtime.io.psenscan.device import PsenscanLoopback, PsenscanReceiver, PsenscanScanner
from plc_runtime.io.scanner import LaserScanner
from plc_runtime.io.world import World

ScannerDevice = LaserScanner | PsenscanScanner | PsenscanLoopback


@dataclass(frozen=True, slots=True)
class DeviceFrames:
    scanners: tuple[ScannerFrame, ...]
    skeleton: SkeletonFrame | None = None
    estop: EStopFrame = field(default_factory=EStopFrame)


class DeviceSet:
    """Every device of a cell, looking at a set of scripted people, with a fault plan."""

    def __init__(
        self,
        cfg: CellConfig,
        persons: Sequence[PersonConfig] = (),
        faults: Sequence[FaultConfig] | FaultPlan = (),
        seed: int = 0,
        horizon_s: float = math.inf,
        scanner_transport: str = "direct",
    ):
        self.cfg = cfg
        self.plan = faults if isinstance(faults, FaultPlan) else FaultPlan(faults)
        robot_xy = (cfg.robot.base.x_m, cfg.robot.base.y_m)
        self.world = World(persons, robot_xy, seed, horizon_s)
        self.scanners = [
            LaserScanner(s, cfg.area, i, self.world, self.plan.for_target(s.name), seed)
            for i, s in enumerate(cfg.scanners)
        ]
        # what the scan reads: the models, or (type: psenscan) the network, or (--scanner-transport
        # psenscan) the models through the protocol; the models stay the scanners of the world
        self.sources: list[ScannerDevice] = [
            PsenscanScanner(s, cfg.area, i)
            if s.type == "psenscan"
            else (PsenscanLoopback(model, cfg.area) if scanner_transport == "psenscan" else model)
            for i, (s, model) in enumerate(zip(cfg.scanners, self.scanners, strict=True))
        ]
        self.camera = DepthCamera(
            cfg.camera, self.world, robot_xy, self.plan.for_target("camera", CAMERA_KINDS), seed
        )
        self.buttons = Buttons(self.plan.for_target("estop"), self.plan.for_target("reset_button"))
        self._last: DeviceFrames | None = None

    @classmethod
    def for_scenario(
        cls, cfg: CellConfig, scenario: ScenarioConfig, scanner_transport: str = "direct"
    ) -> DeviceSet:
        """The devices of ``cfg`` looking at the scenario's persons, with its fault plan and seed."""
        return cls(
            cfg,
            scenario.persons,
            scenario.faults,
            scenario.seed,
            horizon_s=scenario.length_s,
            scanner_transport=scanner_transport,
        )

    def network_scanners(self) -> list[PsenscanScanner]:
        """The ``type: psenscan`` scanners: the ones a transport must feed."""
        return [s for s in self.sources if isinstance(s, PsenscanScanner)]

    def receivers(self) -> list[PsenscanReceiver]:
        """Every protocol receiver of the set (network scanners and loopbacks), for problem reports."""
        return [s.receiver for s in self.sources if isinstance(s, PsenscanScanner | PsenscanLoopback)]

    def positions(self, t_s: float) -> list[tuple[float, float]]:
        """Floor positions of the persons in the scene at ``t_s``."""
        return [p for p in (person.position(t_s) for person in self.world.persons) if p is not None]

    def sample(self, t_s: float, outputs: OutputImage | None = None) -> DeviceFrames:
        """What every device reports at ``t_s``; ``outputs`` is the last published image (the
        PLC's outputs the devices are wired to: ``field_sets`` per scanner, default set 0)."""
        scanners = tuple(scanner.frame(t_s, _field_set(outputs, i)) for i, scanner in enumerate(self.sources))
        skeleton = self.camera.frame(t_s)
        estop = self.buttons.frame(t_s)
        last = self._last
        if (
            last is not None
            and last.skeleton is skeleton
            and last.estop is estop
            and all(a is b for a, b in zip(last.scanners, scanners, strict=True))
        ):
            return last
        self._last = DeviceFrames(scanners, skeleton, estop)
        return self._last

    def prepare(self, t_s: float, outputs: OutputImage | None = None) -> None:
        """Make ahead the frames the scan at ``t_s`` will read from the simulated scanners and the
        camera, with the switch inputs of ``outputs`` (as that scan will pass them, the last published
        image's), so that the scan finds them made: they are pure functions of time and those inputs,
        so computed earlier they are the same frames. A network scanner is not asked: its frame is
        whatever has arrived by the scan. Not for a run whose persons are replanned at a scan's own
        time (the KPI study's workflow, ``Person.replan``): a frame made ahead would show the old
        plan, and the replan would be refused; the scan process, the one caller, runs none."""
        for i, scanner in enumerate(self.sources):
            if isinstance(scanner, LaserScanner):
                scanner.frame(t_s, _field_set(outputs, i))
        self.camera.frame(t_s)


def _field_set(outputs: OutputImage | None, i: int) -> int:
    """Scanner i's switch inputs as the PLC's ``outputs`` set them (field set 0 before any image)."""
    sets = outputs.field_sets if outputs is not None else ()
    return sets[i] if i < len(sets) else 0
