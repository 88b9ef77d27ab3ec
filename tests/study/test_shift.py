"""A planned shift (``workflow.shift_s``): OEE's planned time is the shift, the run makes units until
it ends; the key's bounds, how --units and --warmup-units meet it, and one short real study."""

from __future__ import annotations

import dataclasses
import io
import json
import subprocess
import sys
from pathlib import Path

import pytest

from plc_runtime.app.commands.kpi import study_units
from plc_runtime.config.scenario import load_scenario
from plc_runtime.config.schema import ConfigError
from plc_runtime.study.kpi import aggregate, run_kpi
from plc_runtime.study.publish import publish
from plc_runtime.study.recording import RunRecord, read_run, write_run
from plc_runtime.study.sensitivity import Sensitivity, SensitivityRow
from plc_runtime.study.study import Study, plan, run_study
from plc_runtime.study.workflow import WorkflowEvent
from tests.study.test_kpi_arithmetic import hand_checked

DATA = Path(__file__).resolve().parents[1] / "data"


def shift_run() -> RunRecord:
    """The hand-checked run (tests/study/test_kpi_arithmetic.py) as a 12 s shift: units done at 4 s
    (good) and 9 s (a reject), unit 3 begun at 10 s and still in progress when the shift ends at 12 s;
    REDUCED from 9 s to the end; the one breakdown is PROTECTIVE_STOP 5-6 s."""
    record = hand_checked()
    info = dataclasses.replace(record.info, units=0, end_s=12.0, shift_s=12.0)
    events = [*record.events, WorkflowEvent(5000, 10.0, "assembly_start", "left", 3)]
    return dataclasses.replace(record, info=info, events=events)


def test_with_a_shift_the_planned_time_is_the_shift_and_the_unit_in_progress_is_no_unit() -> None:
    kpi = run_kpi(shift_run())
    assert kpi.planned_time_s == 12.0 and kpi.units_done == 2 and kpi.good == 1  # unit 3 not counted
    assert kpi.oee.availability == pytest.approx(11.0 / 12.0)  # 1 s of breakdown
    assert kpi.oee.performance == pytest.approx(3.0 * 2 / 11.0)  # ideal CT 3 s
    assert kpi.oee.quality == pytest.approx(0.5)
    assert kpi.oee.oee == pytest.approx(0.25)
    assert kpi.complete and kpi.shift_s == 12.0
    # the same units in a run of 2 units ends at its last one (9 s): planned 9 s, OEE 8/9 x 6/8 x 1/2;
    # the shift's 3 s after the last unit are lost performance
    units_run = dataclasses.replace(hand_checked(), info=dataclasses.replace(hand_checked().info, end_s=9.0))
    assert run_kpi(units_run).planned_time_s == 9.0
    assert run_kpi(units_run).oee.oee == pytest.approx(1.0 / 3.0)


def test_the_warm_up_is_left_out_of_the_shift_too() -> None:
    kpi = run_kpi(shift_run(), warmup_units=1)
    assert kpi.start_s == 4.0 and kpi.planned_time_s == 8.0  # from unit 1's completion to the shift's end
    assert kpi.units_done == 1 and kpi.good == 0
    assert kpi.oee.availability == pytest.approx(7.0 / 8.0)
    assert kpi.oee.performance == pytest.approx(3.0 / 7.0)
    pooled = aggregate([kpi, kpi])
    assert pooled.planned_s == 8.0 and pooled.shift_s == 12.0 and pooled.units == 0


def test_a_halted_shift_is_incomplete_and_the_files_keep_the_shift(tmp_path: Path) -> None:
    record = shift_run()
    halted = dataclasses.replace(record, info=dataclasses.replace(record.info, halted="latched fault x"))
    assert not run_kpi(halted).complete
    (tmp_path / "journal.jsonl").write_text("".join(json.dumps(line) + "\n" for line in record.journal))
    write_run(tmp_path, record)
    assert json.loads((tmp_path / "run.json").read_text())["shift_s"] == 12.0
    assert run_kpi(read_run(tmp_path)) == run_kpi(record)


@pytest.mark.parametrize(
    ("items", "problem"),
    [
        (["workflow.shift_s=0"], "kpi_short.yaml: workflow.shift_s: must be > 0, got 0"),
        (["workflow.shift_s=90000"], "kpi_short.yaml: workflow.shift_s: must be <= 86400, got 90000"),
        (["workflow.shift_s=long"], "kpi_short.yaml: workflow.shift_s: must be a number, got 'long'"),
        (["workflow.shift_s=100", "duration_s=50"], "kpi_short.yaml: duration_s: a workflow with shift_s"),
    ],
)
def test_bad_shifts_name_the_key_and_the_rule(items: list[str], problem: str) -> None:
    with pytest.raises(ConfigError) as caught:
        load_scenario(DATA / "kpi_short.yaml", items)
    assert any(problem in line for line in caught.value.problems), caught.value.problems


def test_a_shift_is_the_runs_length_and_takes_no_units() -> None:
    assert load_scenario(DATA / "kpi_short.yaml", ["workflow.shift_s=100"]).duration_s == 100.0
    spec = Study(scenario=str(DATA / "kpi_short.yaml"), overrides=("workflow.shift_s=100",), modes=("pfl",))
    with pytest.raises(ConfigError) as caught:
        plan(dataclasses.replace(spec, units=5))
    assert caught.value.problems == [
        "--units: the scenario sets workflow.shift_s (100 s): its runs make units until the shift ends; "
        "give no --units (got 5)"
    ]
    specs, _ = plan(dataclasses.replace(spec, warmup_units=3))  # not held against workflow.units (1)
    assert len(specs) == 1
    # pfl's ideal CT in kpi_short is the robot's 13.16 s: 10 s holds no unit after the warm-up
    with pytest.raises(ConfigError) as caught:
        plan(dataclasses.replace(spec, overrides=("workflow.shift_s=20",), warmup_units=1))
    (problem,) = caught.value.problems
    assert "workflow.shift_s: must be above (warm-up units + 1) x the ideal CT of pfl" in problem
    assert problem.endswith("got 20")


def test_the_command_gives_a_shift_no_units_and_refuses_them_with_exit_2(tmp_path: Path) -> None:
    shift = load_scenario(DATA / "kpi_short.yaml", ["workflow.shift_s=40"])
    assert study_units(None, shift) is None and study_units(3, shift) == 3
    assert study_units(None, load_scenario(DATA / "kpi_short.yaml")) == 10
    command = [sys.executable, "-m", "plc_runtime.app.cli", "kpi", str(DATA / "kpi_short.yaml")]
    done = subprocess.run(
        [*command, "--out", str(tmp_path), "--set", "workflow.shift_s=40", "--sensitivity-runs", "2"],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert done.returncode == 2
    assert "--sensitivity-runs: only with --sensitivity" in done.stderr
    done = subprocess.run(
        [*command, "--out", str(tmp_path), "--set", "workflow.shift_s=40", "--units", "3", "--modes", "pfl"],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert done.returncode == 2 and "--units: the scenario sets workflow.shift_s (40 s)" in done.stderr


def test_a_short_real_shift_makes_units_until_it_ends_and_the_report_says_so(tmp_path: Path) -> None:
    # on the unguarded layout given as --cell: the reports name the cell file the runs used
    cell = DATA.parents[1] / "configs" / "cell_quadrants_unguarded.yaml"
    spec = Study(
        scenario=str(DATA / "kpi_short.yaml"), overrides=("workflow.shift_s=40",), modes=("pfl",),
        warmup_units=1, jobs=1, out=str(tmp_path), cell=str(cell),
    )  # fmt: skip
    result = run_study(spec, io.StringIO(), show_progress=False)
    (folder,) = result.points[0].run_folders["pfl"]
    record = read_run(folder)
    assert record.info.units == 0 and record.info.shift_s == 40.0 and record.info.end_s == 40.0
    finished = [e.t_s for e in record.events if e.event == "unit_done"]
    assert len(finished) >= 2 and finished[-1] <= 40.0
    # the robot kept filling kits after the last unit done: the shift, not a unit count, ended the run
    assert max(e.unit for e in record.events if e.event == "kit_ready") > len(finished)
    (kpi,) = result.points[0].runs["pfl"]
    assert kpi.planned_time_s == pytest.approx(40.0 - finished[0]) and kpi.units_done == len(finished) - 1
    rows = (SensitivityRow("assembly time", "workflow.assembly_s", 6.0, 4.8, 7.2, -1.5, 2.0),)
    sensitivity = Sensitivity(0.5, rows, runs=3, units=10, warmup_units=1, seeds=(7, 8, 9))
    written = publish(result, "plc-runtime kpi tests/data/kpi_short.yaml --sensitivity", None, sensitivity)
    text = (tmp_path / "kpi.md").read_text()
    assert "units until the shift of 40 s ends (workflow.shift_s)" in text
    assert "OEE's planned time is the shift, workflow.shift_s = 40 s less the warm-up" in text
    assert "not implemented" not in text
    assert "on the cell `cell_quadrants_unguarded.yaml`" in text
    assert "cell: cell_quadrants_unguarded.yaml" in (tmp_path / "report.html").read_text()
    header, line = (tmp_path / "kpi.csv").read_text().splitlines()
    values = dict(zip(header.split(","), line.split(","), strict=True))
    assert values["units"] == "0" and values["shift_s"] == "40.000"
    assert float(values["planned_s"]) == pytest.approx(kpi.planned_time_s, abs=1e-3)
    # the sensitivity's size, in both reports and its table
    assert tmp_path / "tornado.png" in written
    ran = "The sensitivity ran 3 two-mode studies (proposed and pfl) at 3 run(s) per mode and setting, "
    assert ran + "10 units per run, 1 warm-up, seeds 7 to 9." in text
    assert ran in (tmp_path / "report.html").read_text()
    header, row = (tmp_path / "sensitivity.csv").read_text().splitlines()
    assert header.endswith(",runs,units") and row.endswith(",3,10")
