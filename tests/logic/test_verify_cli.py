"""``plc-runtime verify``: exit codes, the JSON document, the pool, and the counterexample files."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from plc_runtime.app.cli import main
from plc_runtime.config.scenario import load_scenario
from tests.conftest import CONFIGS
from tests.logic.test_verify import LatchClearsWithoutReset

CELL = str(CONFIGS / "cell.yaml")
SMALL = ["--set", "camera.enabled=false", "--depth", "1", "--max-states", "60", "--no-progress"]


@pytest.mark.parametrize("workers", ["1", "2"])
def test_pass_prints_exactly_the_json_document(
    workers: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = main(["verify", CELL, *SMALL, "--workers", workers, "--json", "--out", str(tmp_path)])
    document = json.loads(capsys.readouterr().out)
    assert code == 0
    assert list(document) == ["verdict", "invariants", "states", "transitions", "depth", "fixpoint"]
    assert document["verdict"] == "PASS" and document["depth"] == 1
    assert all(i["verdict"] == "PASS" for i in document["invariants"])
    assert document["fixpoint"] is False  # the budget stopped the parts
    assert document["states"] >= 60 and document["transitions"] > document["states"]
    assert not list(tmp_path.iterdir())


def test_the_human_output_names_each_part(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["verify", CELL, *SMALL, "--workers", "1"]) == 0
    out = capsys.readouterr().out
    assert "scanner:scanner_left" in out and "state budget reached" in out
    assert out.strip().splitlines()[-1].startswith("PASS: ")


def test_bad_input_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["verify", str(tmp_path / "missing.yaml")]) == 2
    measured = ["--set", "camera.enabled=true", "--set", "camera.measured_human_speed=true"]
    assert main(["verify", CELL, *measured, "--no-progress"]) == 2
    assert "measured_human_speed" in capsys.readouterr().err
    assert main(["verify", CELL, "--depth", "-1"]) == 2


def test_fail_writes_the_shortest_counterexample_as_a_scenario_and_a_trace(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setattr("plc_runtime.logic.verify.search.CellProgram", LatchClearsWithoutReset)
    code = main(["verify", CELL, *SMALL, "--workers", "1", "--out", str(tmp_path)])
    out = capsys.readouterr().out
    assert code == 1
    assert "FAIL" in out and "fault_latches" in out
    scenario_path = tmp_path / "fault_latches.yaml"
    trace = (tmp_path / "fault_latches.trace.txt").read_text()
    assert trace.startswith("violation: fault_latches") and "VIOLATES fault_latches" in trace
    scenario = load_scenario(scenario_path)  # a valid scenario: simulate accepts it
    assert scenario.faults and scenario.cell_path == Path(CELL).resolve()
    assert scenario.length_s > max(f.start_s for f in scenario.faults)


def _journal(path: Path) -> list[dict[str, object]]:
    return [json.loads(line) for line in path.read_text().splitlines()]


def test_simulate_replays_the_counterexample_to_the_same_violation(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """The defective program run by simulate on the written scenario clears the latched fault
    without any Reset press; the shipped program keeps it latched."""
    from plc_runtime.config.scenario import load_with_cell
    from plc_runtime.sim.runner import ROBOTS, simulate

    with monkeypatch.context() as patch:
        patch.setattr("plc_runtime.logic.verify.search.CellProgram", LatchClearsWithoutReset)
        assert main(["verify", CELL, *SMALL, "--workers", "1", "--out", str(tmp_path)]) == 1
    capsys.readouterr()
    scenario, cfg = load_with_cell(tmp_path / "fault_latches.yaml", (), None, ["camera.enabled=false"])

    def cleared(name: str) -> list[dict[str, object]]:
        journal = _journal(
            simulate(scenario, cfg, tmp_path / name, robot=ROBOTS["standin"], write_trace=False).journal_path
        )
        assert not [e for e in journal if e.get("event") == "fault" and e.get("kind") == "reset_edge"]
        latched = [e for e in journal if e.get("what") == "fault:scanner_stale" and e.get("new") == "active"]
        assert latched, "the scenario makes the scanner stale"
        return [e for e in journal if e.get("what") == "fault:scanner_stale" and e.get("new") == "clear"]

    with monkeypatch.context() as patch:
        patch.setattr("plc_runtime.wiring.CellProgram", LatchClearsWithoutReset)
        assert cleared("defective")  # cleared without a Reset: the same violation
    assert not cleared("shipped")
