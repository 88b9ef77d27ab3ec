"""The measured controller reaction time of `kpi --reaction`: benchmarks/robot_reaction.py's file."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from plc_runtime.config.schema import ConfigError
from plc_runtime.study.summary import load_measured


def write(tmp_path: Path, data: object) -> str:
    path = tmp_path / "bench_reaction.json"
    path.write_text(json.dumps(data))
    return str(path)


def test_the_entry_of_the_studys_cell_is_used(tmp_path: Path) -> None:
    path = write(tmp_path, {"machine": "m", "configs": {"cell.yaml": {"total_ms": [4.0, 6.0, 5.0]},
                                                       "cell_ur5e.yaml": {"total_ms": [1.0]}}})
    measured = load_measured(path, "cell.yaml")
    assert measured.total_ms == (4.0, 6.0, 5.0)
    assert measured.mean_ms == pytest.approx(5.0)
    assert measured.p99_ms == pytest.approx(5.98)  # linear between the two largest
    assert "[cell.yaml]" in measured.source and "m" in measured.source


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"configs": {}}, "configs: must be a mapping"),
        ({"configs": {"a.yaml": {"total_ms": [1]}, "b.yaml": {"total_ms": [2]}}}, "no entry for cell.yaml"),
        ({"configs": {"cell.yaml": {"total_ms": [1.0, -2.0]}}}, "total_ms: must be a non-empty list"),
        ({"configs": {"cell.yaml": {"total_ms": "fast"}}}, "configs.cell.yaml.total_ms"),
        ({"configs": {"cell.yaml": {"total_ms": []}}}, "configs.cell.yaml.total_ms: must be a non-empty"),
    ],
)
def test_a_bad_file_names_the_key_and_the_rule(tmp_path: Path, data: object, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        load_measured(write(tmp_path, data), "cell.yaml")


def test_a_missing_or_broken_file_names_the_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="cannot read file"):
        load_measured(str(tmp_path / "none.json"), "cell.yaml")
    (tmp_path / "bad.json").write_text("{")
    with pytest.raises(ConfigError, match="not JSON"):
        load_measured(str(tmp_path / "bad.json"), "cell.yaml")
