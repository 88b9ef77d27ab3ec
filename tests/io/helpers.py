"""Small builders for device tests: a standing person, the shipped cell with overrides, a device set."""

from __future__ import annotations

from collections.abc import Sequence

from plc_runtime.config.cell import CellConfig
from plc_runtime.config.faults import FaultConfig
from plc_runtime.config.load import load_cell
from plc_runtime.config.person import PersonConfig, StandStep, StartConfig, StepConfig, WalkStep
from plc_runtime.io.devices import DeviceSet
from tests.conftest import CONFIGS


def cell(*overrides: str) -> CellConfig:
    return load_cell(CONFIGS / "cell.yaml", list(overrides))


def standing(
    x_m: float,
    y_m: float,
    appear_s: float = 0.0,
    for_s: float | None = None,
    heading_rad: float = 3.14159,
    height_m: float = 1.75,
    name: str = "p",
) -> PersonConfig:
    """A person who appears at (x, y) at ``appear_s`` and stands there, feet side by side, for ever
    or for ``for_s`` (then they are gone)."""
    steps = [StepConfig(stand=StandStep(for_s if for_s is not None else 1e6))]
    if for_s is not None:
        steps.append(StepConfig(leave=WalkStep(x_m, y_m)))
    return PersonConfig(
        name=name,
        appear_s=appear_s,
        height_m=height_m,
        start=StartConfig(x_m, y_m, heading_rad),
        timeline=tuple(steps),
    )


def devices(
    cfg: CellConfig, persons: Sequence[PersonConfig] = (), faults: Sequence[FaultConfig] = (), seed: int = 0
) -> DeviceSet:
    return DeviceSet(cfg, persons, faults, seed)
