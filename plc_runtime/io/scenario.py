"""Scenario files: the people in the cell, the cell they use, how long it runs and its seed.

Validated like the cell config (same error format: file, key path, rule). ``cell`` is a path
relative to the scenario file.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from plc_runtime.io.person import PersonConfig
from plc_runtime.schema import ConfigError, apply_overrides, build, read_yaml, rule


@dataclass(frozen=True, slots=True)
class ScenarioConfig:
    name: str = field(metadata=rule(doc="Name of the scenario (output folder out/NAME/)"))
    duration_s: float = field(metadata=rule(gt=0, doc="How long the scenario runs"))
    cell: str = field(default="../cell.yaml", metadata=rule(doc="Cell config, relative to this file"))
    seed: int = field(default=0, metadata=rule(ge=0, doc="Seed of every random choice of the run"))
    persons: tuple[PersonConfig, ...] = field(default=(), metadata=rule(doc="The people in the cell"))
    source: str = ""

    @property
    def cell_path(self) -> Path:
        return (Path(self.source).parent / self.cell).resolve()


def load_scenario(path: str | Path, overrides: Sequence[str] = ()) -> ScenarioConfig:
    path = Path(path)
    source = str(path)
    raw = read_yaml(path)
    if raw is None:
        raise ConfigError([f"{source}: the file is empty"])
    raw = apply_overrides(raw, overrides, source)
    if isinstance(raw, dict):
        raw = dict(raw, source=source)
    scenario = build(ScenarioConfig, raw, source)
    problems = []
    for i, person in enumerate(scenario.persons):
        if not person.waypoints:
            problems.append(f"{source}: persons[{i}].waypoints: must list at least one waypoint")
    if problems:
        raise ConfigError(problems)
    return scenario
