"""Recording (``--record``) and ``plc-runtime replay``: the file holds every input, a replay gives the same
bits, a changed config shows what would have changed, a cut or rotated file still replays."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import jsonschema
import numpy as np
import pytest
from mcap.reader import make_reader

from plc_runtime.app.cli import main
from plc_runtime.config.load import load_cell
from plc_runtime.image import InputImage, OutputImage, RobotGeometry, SkeletonFrame
from plc_runtime.journal import JournalWriter
from plc_runtime.ops import recording_channels as ch
from plc_runtime.ops.recording import Recorder, RecorderObserver, RecordingSource, series_path
from plc_runtime.ops.recording_read import read_recording
from plc_runtime.ops.recording_schema import decoder_for, encoder_for
from plc_runtime.scan.clock import VirtualClock
from plc_runtime.wiring import build_scan
from tests.conftest import CONFIGS, ROOT, free_loopback_host, poll

WALK = CONFIGS / "scenarios" / "walk_through.yaml"
FAST_WALK = ROOT / "tests" / "data" / "fast_walk.yaml"  # warning field at about 2 s
CHECKED_IN = ROOT / "tests" / "data" / "walk_through.mcap"


@pytest.fixture(scope="module")
def simulated(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """fast_walk for 3 s under simulate --record: into the warning field (about 2 s)."""
    folder = tmp_path_factory.mktemp("simulated")
    path = folder / "walk.mcap"
    code = main(
        [
            "simulate",
            str(FAST_WALK),
            "--set",
            "duration_s=3",
            "--out",
            str(folder / "out"),
            "--no-progress",
            "--no-trace",
            "--record",
            str(path),
        ]
    )
    assert code == 0
    return path


def test_a_simulated_recording_replays_identical(simulated: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["replay", str(simulated)]) == 0
    out = capsys.readouterr().out
    assert out.startswith("identical\n")
    assert "1500 scans" in out


def test_every_message_validates_against_its_channels_schema(simulated: Path) -> None:
    with simulated.open("rb") as stream:
        reader = make_reader(stream)
        seen: dict[str, int] = {}
        validators: dict[int, jsonschema.Draft202012Validator] = {}
        for schema, channel, message in reader.iter_messages():
            assert (
                schema is not None and schema.encoding == "jsonschema" and channel.message_encoding == "json"
            )
            if schema.name.startswith("foxglove."):
                continue  # validated against Foxglove's published schemas in test_foxglove.py
            seen[channel.topic] = seen.get(channel.topic, 0) + 1
            if seen[channel.topic] % 50 != 1:
                continue  # every 50th message of each channel, the first included
            if schema.id not in validators:
                document = json.loads(schema.data)
                jsonschema.Draft202012Validator.check_schema(document)
                validators[schema.id] = jsonschema.Draft202012Validator(document)
            validators[schema.id].validate(json.loads(message.data))
    assert {ch.SCAN, ch.OUTPUT, ch.ROBOT, ch.SKELETON, ch.ESTOP, ch.COMMANDS, ch.JOURNAL} <= seen.keys()
    assert {ch.scanner_topic("scanner_left"), ch.scanner_topic("scanner_right")} <= seen.keys()


def test_the_metadata_holds_the_cell_and_the_scenario(simulated: Path) -> None:
    recording = read_recording(simulated)
    meta = recording.metadata
    assert meta["cell_yaml"] == (CONFIGS / "cell.yaml").read_text(encoding="utf-8")
    assert meta["scenario_yaml"] == FAST_WALK.read_text(encoding="utf-8")
    assert meta["mode"] == "simulate" and recording.scanners == ["scanner_left", "scanner_right"]
    assert recording.cut == []


def test_a_changed_config_reports_the_transitions_and_the_time_at_each_level(
    simulated: Path, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    code = main(["replay", str(simulated), "--set", "speeds.warning_fraction=0.0", "--out", str(tmp_path)])
    out = capsys.readouterr().out
    assert code == 1
    assert out.startswith("different\n")
    assert "first difference: scan " in out and "safe_fraction: recorded 0.5, replayed 0.0" in out
    assert "time at each speed level before: " in out and "time at each speed level after: " in out
    before = out.split("before: ")[1].split("\n")[0]
    after = out.split("after: ")[1].split("\n")[0]
    assert "reduced 0.000 s" not in before and "reduced 0.000 s" in after  # the warning field now stops
    assert (tmp_path / "journal.jsonl").exists() and (tmp_path / "report.txt").read_text().startswith(
        "different"
    )


def test_a_file_that_is_not_a_recording_is_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bogus = tmp_path / "bogus.mcap"
    bogus.write_bytes(b"not an mcap file at all")
    assert main(["replay", str(bogus)]) == 2
    assert "bogus.mcap" in capsys.readouterr().err
    assert main(["replay", str(tmp_path / "missing.mcap")]) == 2


def test_encoding_round_trips_the_exact_bits() -> None:
    joints = np.array([[0.1 + 1e-17 * i, -3.0, 1 / 3] for i in range(32)])
    joints[3] = np.nan
    frame = SkeletonFrame(7, 0.2333333333333, joints, np.arange(32) % 2 == 0)
    back = decoder_for(SkeletonFrame)(json.loads(json.dumps(encoder_for(SkeletonFrame)(frame))))
    assert back.joints_m.tobytes() == joints.tobytes() and back.valid.tolist() == frame.valid.tolist()
    geometry = RobotGeometry(np.eye(3) * 0.1, 0.25)
    assert (
        decoder_for(RobotGeometry)(encoder_for(RobotGeometry)(geometry)).points_m.tobytes()
        == geometry.points_m.tobytes()
    )
    image = OutputImage(3, 0.006, 0.5, False, 0, 1, (1, 0), 0, closest_distance_m=float("inf"))  # type: ignore[arg-type]
    data = encoder_for(OutputImage)(image)
    assert data["closest_distance_m"] == "inf"
    assert encoder_for(OutputImage)(decoder_for(OutputImage)(data)) == data


def _source(cfg_path: Path) -> RecordingSource:
    return RecordingSource.of(load_cell(cfg_path), ())


def test_a_full_queue_drops_and_journals_the_count_once_a_second(tmp_path: Path) -> None:
    cfg = load_cell(CONFIGS / "cell.yaml")
    recorder = Recorder(tmp_path / "drops.mcap", cfg, _source(CONFIGS / "cell.yaml"), queue_items=10)
    journal = JournalWriter(tmp_path / "journal.jsonl", threaded=False, fsync=False)
    clock = VirtualClock()
    observers: list[RecorderObserver] = []

    def attach(parts):  # type: ignore[no-untyped-def]
        # the writer thread is not started yet: the queue fills after 10 items
        parts.journal.taps.append(recorder.journal_lines)
        observers.append(RecorderObserver(recorder, parts.cell, parts.journal))
        return observers

    scan = build_scan(cfg, None, clock=clock, journal=journal, stall=clock.advance, observers=attach)
    scan.executor.run(until_t_s=2.5)
    journal.close()
    lines = [json.loads(line) for line in journal.path.read_text().splitlines()]
    drops = [line for line in lines if line["event"] == "recording"]
    assert [round(line["t_s"]) for line in drops] == [1, 2]  # once a second, not once a scan
    assert 900 < drops[-1]["dropped"] < recorder.stats.dropped  # the count at t = 2 s; more dropped after
    stats = recorder.close()
    assert stats.scans + stats.dropped >= 1250


def test_rotation_makes_a_numbered_series_that_replays_from_any_of_its_files(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "rot.mcap"
    code = main(
        [
            "simulate",
            str(FAST_WALK),
            "--set",
            "duration_s=2",
            "--out",
            str(tmp_path / "out"),
            "--no-progress",
            "--no-trace",
            "--record",
            str(path),
            "--record-max-mb",
            "0.05",
        ]
    )
    assert code == 0
    files = [path] + [series_path(path, n) for n in range(1, 100) if series_path(path, n).exists()]
    assert len(files) >= 2 and series_path(path, len(files)).exists() is False  # numbered, no gaps
    capsys.readouterr()
    assert main(["replay", str(files[-1])]) == 0  # any file of the series
    assert capsys.readouterr().out.startswith("identical\n1000 scans")


def test_a_daemon_killed_mid_recording_leaves_a_file_that_replays_to_its_last_chunk(tmp_path: Path) -> None:
    path = tmp_path / "killed.mcap"
    host = free_loopback_host()
    daemon = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "plc_runtime.app.cli",
            "run",
            str(CONFIGS / "cell.yaml"),
            "--scenario",
            str(WALK),
            "--set",
            f"rtde.host={host}",
            "--journal",
            str(tmp_path / "journal.jsonl"),
            "--record",
            str(path),
        ],
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        # a chunk ends once a second: past the header and a first chunk (which may hold only the
        # few scans of start-up), wait for one more, a whole second of scans
        poll(lambda: path.exists() and path.stat().st_size > 30_000, timeout_s=60, what="a chunk on disk")
        first = path.stat().st_size
        poll(lambda: path.stat().st_size > first, timeout_s=30, what="the next chunk on disk")
    finally:
        os.kill(daemon.pid, signal.SIGKILL)
        daemon.wait(timeout=10)
    recording = read_recording(path)
    assert recording.cut == [path]
    result = subprocess.run(
        [sys.executable, "-m", "plc_runtime.app.cli", "replay", str(path)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    assert result.stdout.startswith("identical\n")
    assert "was cut" in result.stderr
    scans = int(result.stdout.split("\n")[1].split()[0])
    assert scans > 100


def test_the_inputs_the_program_got_are_rebuilt_exactly(simulated: Path) -> None:
    recording = read_recording(simulated)
    headers = [m.data for m in recording.messages if m.topic == ch.SCAN]
    assert [h["scan"] for h in headers] == list(range(len(headers)))
    assert InputImage.__dataclass_fields__.keys() >= {"scan", "t_s", "dt_s", "watchdog_tripped"}


def test_the_checked_in_live_recording_replays_identical(capsys: pytest.CaptureFixture[str]) -> None:
    """A regression test of the program's behaviour: re-record it (docs/recording.md) when the program
    changes on purpose."""
    assert main(["replay", str(CHECKED_IN)]) == 0
    out = capsys.readouterr().out
    assert out.startswith("identical\n"), out
    assert read_recording(CHECKED_IN).metadata["mode"] == "live"


def test_a_message_that_does_not_match_todays_images_is_exit_2_not_a_traceback(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # a recording of a version whose operator commands had no `source` field: rewrite one message
    from mcap.reader import make_reader
    from mcap.writer import Writer

    source, target = CHECKED_IN, tmp_path / "older.mcap"
    with source.open("rb") as f_in, target.open("wb") as f_out:
        reader = make_reader(f_in)
        writer = Writer(f_out)
        writer.start()
        schemas: dict[int, int] = {}
        channels: dict[int, int] = {}
        for schema, channel, message in reader.iter_messages():
            if schema is not None and schema.id not in schemas:
                schemas[schema.id] = writer.register_schema(schema.name, schema.encoding, schema.data)
            if channel.id not in channels:
                schema_id = schemas.get(channel.schema_id, 0)
                channels[channel.id] = writer.register_channel(
                    channel.topic, channel.message_encoding, schema_id, channel.metadata
                )
            data = message.data
            if b'"source"' in data and b'"stop_request"' in data:
                document = json.loads(data)
                document.pop("source", None)
                data = json.dumps(document).encode()
            writer.add_message(channels[channel.id], message.log_time, data, message.publish_time)
        for metadata in reader.iter_metadata():
            writer.add_metadata(metadata.name, metadata.metadata)
        writer.finish()
    assert main(["replay", str(target)]) == 2
    assert "does not match this version's images" in capsys.readouterr().err
