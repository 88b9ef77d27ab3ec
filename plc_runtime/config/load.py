"""Loading a cell file: read, apply ``--set`` overrides, build the dataclasses, cross-check.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from pathlib import Path

from plc_runtime.config.cell import CellConfig
from plc_runtime.config.checks import cross_checks
from plc_runtime.config.reading import read_yaml
from plc_runtime.config.schema import ConfigError, apply_overrides, build


def load_cell(path: str | Path, overrides: Sequence[str] = ()) -> CellConfig:
    """Read, override, validate. Raises ConfigError with every problem found."""
    path = Path(path)
    source = str(path)
    raw = read_yaml(path)
    if raw is None:
        raise ConfigError([f"{source}: the file is empty"])
    raw = apply_overrides(raw, overrides, source)
    cfg = dataclasses.replace(build(CellConfig, raw, source), source=source)
    problems = cross_checks(cfg, source)
    if problems:
        raise ConfigError(problems)
    return cfg
