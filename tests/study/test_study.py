"""The study end to end in the lockstep simulation: the direction of the comparison, the command's files."""

from __future__ import annotations

import io
import json
import subprocess
import sys
from pathlib import Path

import pytest

from plc_runtime.study.publish import publish
from plc_runtime.study.recording import read_run
from plc_runtime.study.study import Study, StudyResult, run_study

DATA = Path(__file__).resolve().parents[1] / "data"


def study(tmp_path: Path, scenario: str, *overrides: str, modes: tuple[str, ...]) -> StudyResult:
    spec = Study(scenario=str(DATA / scenario), overrides=overrides, modes=modes, out=str(tmp_path))
    return run_study(spec, io.StringIO(), show_progress=False)


def test_with_nobody_in_the_cell_traditional_and_proposed_sort_alike(tmp_path: Path) -> None:
    # Nobody takes the kits: the robot fills both stations and waits; no field ever sees anyone.
    result = study(
        tmp_path, "kpi_short.yaml", "workflow.operator_present=false", "workflow.units=2", "duration_s=30",
        modes=("proposed", "traditional"),
    )
    (point,) = result.points
    ready = {}
    for mode, folders in point.run_folders.items():
        (folder,) = folders
        record = read_run(folder)
        ready[mode] = [(e.station, e.unit, e.t_s) for e in record.events if e.event == "kit_ready"]
        assert not any(e.event == "unit_done" for e in record.events)
    assert len(ready["proposed"]) == 2  # one kit per station
    assert ready["proposed"] == ready["traditional"]
    modes = {m.mode: m for m in point.modes}
    assert modes["proposed"].stops == modes["traditional"].stops == 0


def test_when_the_operator_stays_clear_of_the_robot_overlapping_work_wins(tmp_path: Path) -> None:
    # kpi_far: the stations lie in the protective fields but beyond the camera's warning
    # distance, so in proposed the robot sorts the other quadrant at full speed meanwhile.
    result = study(tmp_path, "kpi_far.yaml", modes=("proposed", "traditional"))
    (point,) = result.points
    modes = {m.mode: m for m in point.modes}
    assert modes["proposed"].units_done_mean == modes["traditional"].units_done_mean == 2
    assert modes["proposed"].ct_mean_s < modes["traditional"].ct_mean_s


def test_the_command_writes_the_table_the_figures_and_one_self_contained_page(tmp_path: Path) -> None:
    out = tmp_path / "kpi"
    done = subprocess.run(
        [sys.executable, "-m", "plc_runtime.app.cli", "kpi", str(DATA / "kpi_short.yaml"), "--out", str(out),
         "--no-progress", "--jobs", "1", "--units", "1", "--warmup-units", "0",
         "--modes", "proposed,traditional,autonomous"],
        capture_output=True, text=True, timeout=600,
    )
    assert done.returncode == 0, done.stderr
    names = {p.name for p in out.iterdir()}
    assert {"kpi.csv", "paired.csv", "bottleneck.csv", "kpi.md", "report.html", "kpi_bars.png",
            "cell_layout.png", "velocity_profile.png", "reaction_times.png"} <= names
    header, *rows = (out / "kpi.csv").read_text().splitlines()
    assert header.startswith("mode,units,ct_mean_s,ct_std_s,oee,availability,performance,quality,fr,"
                             "rt_sensor_ms,rt_controller_ms,stops")
    assert [row.split(",")[0] for row in rows] == ["proposed", "traditional", "autonomous"]
    for row in rows:
        values = dict(zip(header.split(","), row.split(","), strict=True))
        product = float(values["availability"]) * float(values["performance"]) * float(values["quality"])
        assert float(values["oee"]) == pytest.approx(product, abs=2e-4)
    page = (out / "report.html").read_text()
    assert "data:image/png;base64," in page and "<img src=\"http" not in page
    assert "Quality is 1" in (out / "kpi.md").read_text()
    info = json.loads(next((out / "runs" / "proposed").glob("*/run.json")).read_text())
    assert info["mode"] == "proposed"


def test_bad_arguments_name_the_flag_and_exit_2(tmp_path: Path) -> None:
    done = subprocess.run(
        [sys.executable, "-m", "plc_runtime.app.cli", "kpi", str(DATA / "kpi_short.yaml"), "--runs", "0",
         "--modes", "proposed,hybrid", "--set", "workflow.units=zero", "--out", str(tmp_path)],
        capture_output=True, text=True, timeout=600,
    )
    assert done.returncode == 2
    assert "--runs: must be >= 1" in done.stderr and "'hybrid' is not one of" in done.stderr


def test_a_latched_fault_nobody_resets_ends_the_run_and_the_report_says_why(tmp_path: Path) -> None:
    result = study(
        # an OSSD stuck high for 1 s: the program latches the fault until a Reset edge
        tmp_path, "kpi_short.yaml",
        "faults=[{kind: ossd_stuck_high, start_s: 4, duration_s: 1, device: scanner_left, channel: a}]",
        modes=("proposed",),
    )
    (point,) = result.points
    (run,) = point.runs["proposed"]
    assert not run.complete and run.units_done == 0
    assert run.halted.startswith("latched fault ") and result.simulated_s < 6.0  # not to the 600 s limit
    # ...but its planned time is the limit, stopped from the halt on: the fault shows in availability
    assert run.end_s == 600.0 and run.oee.availability < 0.01 and run.oee.oee == 0.0
    publish(result, "plc-runtime kpi tests/data/kpi_short.yaml", None)
    assert "proposed seed 3 (latched fault " in (tmp_path / "kpi.md").read_text()


WITHOUT_MATPLOTLIB = """
import sys
sys.modules["matplotlib"] = None  # as if the report extra were not installed: importing it fails
from plc_runtime.app.cli import main
sys.exit(main(sys.argv[1:]))
"""


def test_kpi_without_the_report_extra_exits_2_and_names_the_extra(tmp_path: Path) -> None:
    done = subprocess.run(
        [sys.executable, "-c", WITHOUT_MATPLOTLIB, "kpi", str(DATA / "kpi_short.yaml"),
         "--out", str(tmp_path)],
        capture_output=True, text=True, timeout=600,
    )
    assert done.returncode == 2, done.stderr
    assert "plc_runtime[report]" in done.stderr and "matplotlib" in done.stderr
    assert not list(tmp_path.iterdir())  # nothing ran
