"""The cell's devices and the people they see, sampled at one instant: what a scan reads.

``DeviceSet.sample(t)`` is a pure function of time (the scripted people are too), so a run
under the virtual clock is reproducible and the daemon shows the same thing live.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

from plc_runtime.config import CellConfig
from plc_runtime.image import EStopFrame, OutputImage, ScannerFrame, SkeletonFrame
from plc_runtime.io.person import PersonConfig, ScriptedPerson
from plc_runtime.io.scanner import FieldScanner


@dataclass(frozen=True, slots=True)
class DeviceFrames:
    scanners: tuple[ScannerFrame, ...]
    skeleton: SkeletonFrame | None = None
    estop: EStopFrame = field(default_factory=EStopFrame)


class DeviceSet:
    """Every device of a cell, looking at a set of scripted people."""

    def __init__(self, cfg: CellConfig, persons: Sequence[PersonConfig] = ()):
        self.persons = [ScriptedPerson(p) for p in persons]
        self.scanners = [FieldScanner(s, cfg.area) for s in cfg.scanners]

    def positions(self, t_s: float) -> list[tuple[float, float]]:
        return [p for p in (person.position(t_s) for person in self.persons) if p is not None]

    def sample(self, t_s: float, outputs: OutputImage | None = None) -> DeviceFrames:
        """What every device reports at ``t_s``; ``outputs`` is the last published image (the
        PLC's outputs the devices are wired to, e.g. field-set switch inputs)."""
        return DeviceFrames(tuple(scanner.frame(t_s, self.positions) for scanner in self.scanners))
