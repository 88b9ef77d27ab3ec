"""``plc-runtime simulate``: output files, determinism across folders and working directories,
one trace row per scan, the progress bar, clear errors for bad scenarios."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest

from plc_runtime.app.cli import main
from plc_runtime.config.scenario import load_with_cell
from plc_runtime.sim.runner import simulate, standin_robot
from plc_runtime.sim.trace import COLUMNS
from tests.conftest import CONFIGS, ROOT

INTRUSION = CONFIGS / "scenarios" / "intrusion_reach.yaml"
WALK = CONFIGS / "scenarios" / "walk_through.yaml"
SHORT = ("--set", "duration_s=8")  # the person enters the warning field at about 4.7 s


def run_cli(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "plc_runtime.app.cli", "simulate", *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=600,
        env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"},
    )


def test_same_scenario_and_seed_give_the_same_bytes_wherever_they_are_written(tmp_path: Path) -> None:
    (tmp_path / "a").mkdir()
    (tmp_path / "b" / "deep").mkdir(parents=True)
    first = run_cli(str(WALK), "--out", "out1", *SHORT, cwd=tmp_path / "a")  # relative, from one folder
    assert first.returncode == 0, first.stderr
    second = run_cli(
        str(WALK), "--out", str(tmp_path / "elsewhere" / "x"), *SHORT, cwd=tmp_path / "b" / "deep"
    )
    assert second.returncode == 0, second.stderr
    for name in ("journal.jsonl", "trace.csv"):
        one = (tmp_path / "a" / "out1" / name).read_bytes()
        assert one == (tmp_path / "elsewhere" / "x" / name).read_bytes()
        assert str(tmp_path).encode() not in one and b"/" not in one
    assert b'"new": "warning"' in (tmp_path / "a" / "out1" / "journal.jsonl").read_bytes()
    other_seed = run_cli(str(WALK), "--out", str(tmp_path / "seed9"), *SHORT, "--set", "seed=9", cwd=tmp_path)
    assert other_seed.returncode == 0
    # the seed sets the scanners' frame phases: the same walk is seen a few milliseconds apart
    assert (tmp_path / "seed9" / "journal.jsonl").read_bytes() != (
        tmp_path / "a" / "out1" / "journal.jsonl"
    ).read_bytes()


def test_default_output_folder_is_out_slash_the_scenario_name(tmp_path: Path) -> None:
    result = run_cli(str(INTRUSION), "--set", "duration_s=0.5", "--no-progress", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "out" / "intrusion_reach" / "journal.jsonl").exists()
    assert (tmp_path / "out" / "intrusion_reach" / "trace.csv").exists()
    assert "250 scans" in result.stdout and result.stderr == ""


def test_progress_bar_goes_to_stderr_only(tmp_path: Path) -> None:
    result = run_cli(str(INTRUSION), "--out", "o", "--set", "duration_s=1", cwd=tmp_path)
    assert result.returncode == 0
    assert "100% |" in result.stderr and "real time" in result.stderr
    assert "%" not in result.stdout


def test_the_trace_has_one_row_per_scan_with_the_documented_columns(tmp_path: Path) -> None:
    scenario, cfg = load_with_cell(INTRUSION)
    # the stand-in follows the scenario's own task path, which the reach is drawn against
    result = simulate(scenario, cfg, tmp_path, robot=standin_robot)
    with (tmp_path / "trace.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert tuple(rows[0]) == COLUMNS
    assert len(rows) == result.scans == round(scenario.length_s / cfg.scan.period_s)
    assert [int(r["scan"]) for r in rows[:3]] == [0, 1, 2]
    assert [r["t_s"] for r in rows[:2]] == ["0.000000", "0.002000"]
    present = [r for r in rows if r["persons"] == "1"]
    assert present and all(r["zone_left"] == "normal" and r["zone_right"] == "normal" for r in rows)
    reach = min(float(r["true_distance_m"]) for r in present)
    assert reach < 0.3  # the hand comes within 30 cm of the robot; the scanners see nothing
    assert all(r["tcp_x_m"] for r in rows)


def test_a_journal_line_is_json_with_the_keys_in_the_fixed_order(tmp_path: Path) -> None:
    scenario, cfg = load_with_cell(CONFIGS / "scenarios" / "fault_catalogue.yaml", ["duration_s=3"])
    simulate(scenario, cfg, tmp_path, write_trace=False)
    lines = [json.loads(line) for line in (tmp_path / "journal.jsonl").read_text().splitlines()]
    faults = [e for e in lines if e["event"] == "fault"]
    assert [(e["kind"], e["phase"]) for e in faults] == [("ossd_stuck_low", "start")]
    assert list(faults[0]) == ["scan", "t_s", "event", "kind", "phase", "device", "pair", "channel"]
    assert not (tmp_path / "trace.csv").exists()


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            "name: s\nduration_s: 2\nfaults:\n  - {kind: ossd_stuck_lo, start_s: 1, duration_s: 1}\n",
            "faults[0].kind: must be one of 'ossd_stuck_low'",
        ),
        (
            "name: s\nduration_s: 2\nfaults:\n  - {kind: estop, start_s: 1}\n",
            "faults[0]: give exactly one of duration_s and until_reset: true",
        ),
        (
            "name: s\nduration_s: 2\nfaults:\n  - {kind: estop, start_s: 1, until_reset: true}\n",
            "faults[0].until_reset: needs a reset_edge entry after start_s (1)",
        ),
        (
            "name: s\nduration_s: 2\nfaults:\n"
            "  - {kind: discrepancy, start_s: 1, duration_s: 1, device: nose}\n",
            "faults[0].device: must name a scanner of the cell (scanner_left, scanner_right), got 'nose'",
        ),
        (
            "name: s\nduration_s: 2\nfaults:\n"
            "  - {kind: discrepancy, start_s: 1, duration_s: 1, device: scanner_left,"
            " pair: 2}\n",
            "faults[0].pair: scanner_left has 1 OSSD pair(s), got 2",
        ),
        (
            "name: s\nduration_s: 2\nfaults:\n"
            "  - {kind: camera_nan, start_s: 1, duration_s: 1, device: scanner_left}\n",
            "faults[0].device: only scanner faults name a device, got 'scanner_left'",
        ),
        (
            "name: s\nduration_s: 9\nfaults:\n  - {kind: estop, start_s: 1, duration_s: 3}\n"
            "  - {kind: estop, start_s: 2, duration_s: 1}\n",
            "faults[1]: overlaps faults[0] (same kind and target)",
        ),
        (
            "name: s\nduration_s: 2\nfaults:\n  - {kind: scan_overrun, start_s: 1, duration_s: 1}\n",
            "faults[0]: scan_overrun lasts one scan; give overrun_s, not duration_s or until_reset",
        ),
        ("name: s\nfaults: []\n", "duration_s: missing key (or give a shift or a workflow)"),
        (
            "name: s\nduration_s: 2\ncell_overrides: ['scan.period_s=-1']\n",
            "scan.period_s: must be > 0, got -1",
        ),
    ],
)
def test_a_bad_scenario_gets_one_clear_message_and_exit_code_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str, message: str
) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(text.replace("name: s\n", f"name: s\ncell: {CONFIGS / 'cell.yaml'}\n"))
    code = main(["simulate", str(path), "--out", str(tmp_path / "o"), "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2
    assert message in err, err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_shift_units_make_a_longer_shift(tmp_path: Path) -> None:
    path = CONFIGS / "scenarios" / "assembly_shift.yaml"
    two, _ = load_with_cell(path)
    five, _ = load_with_cell(path, ["shift.units=5"])
    assert five.length_s > two.length_s + 3 * 40
    assert five.task is not None and [p.quadrant for p in five.task.schedule] == [
        "left",
        "right",
        "left",
        "right",
        "left",
    ]


def test_simulate_runs_the_real_robot_client_and_ends_with_units_and_parts_done(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from plc_runtime.app.cli import main

    scenario = CONFIGS / "scenarios" / "assembly_shift.yaml"
    # the shift's first 30 s (its whole 98 s costs the suite half a minute more for the same claim)
    short = ["--set", "duration_s=30"]
    code = main(["simulate", str(scenario), "--out", str(tmp_path), "--no-progress", *short])
    out = capsys.readouterr().out
    assert code == 0
    done = next(line for line in out.splitlines() if line.startswith("robot: units done"))
    _, parts = (int(word.strip(",")) for word in done.split() if word.strip(",").isdigit())
    # the camera measures from the whole arm (docs/safety.md "Distances over the whole arm"), so the
    # reaches over the table slow the robot: in the first 30 s it sorts 3 of the first kit's 6 parts
    # (in the shift's 98 s, 5)
    assert parts >= 3
    assert "note: the UR5 client runs the cell's task:" in out  # the shift's stand-in schedule is unused


def test_set_cell_keys_reach_the_cell_and_name_their_path(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    scenario = CONFIGS / "scenarios" / "walk_through.yaml"
    bad = "cell.speeds.warning_fraction=2"
    code = main(["simulate", str(scenario), "--set", bad, "--out", str(tmp_path)])
    assert code == 2
    assert "speeds.warning_fraction: must be <= 1" in capsys.readouterr().err


def test_the_last_line_is_the_speed_timed_from_the_first_scan_and_start_up_is_said_apart(
    tmp_path: Path,
) -> None:
    import re

    result = run_cli(str(WALK), "--set", "duration_s=0.5", "--no-progress", "--out", "o", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    *_, startup, last = result.stdout.splitlines()
    found = re.fullmatch(r"0.5 s simulated in ([\d.]+) s wall \(([\d.]+)x real time\)", last)
    assert found is not None, last
    assert abs(0.5 / float(found.group(1)) - float(found.group(2))) <= 0.05 * float(found.group(2)) + 0.1
    assert re.fullmatch(r"start-up [\d.]+ s before the first scan \(.*\)", startup), startup
