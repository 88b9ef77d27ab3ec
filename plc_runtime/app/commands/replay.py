"""``plc-runtime replay FILE.mcap [--cell CELL] [--set K=V] [--out DIR]``: a recording through a fresh scan.

The recorded InputImages (rebuilt from the source channels and the scan header, exactly as the scan
froze them) are fed, at their recorded scan times, into a fresh ``CellProgram`` of the recorded cell
(or of ``--cell`` / ``--set``), as the executor would under the virtual clock; every OutputImage and
every journal line the program produces is compared with the recorded one. Journal lines the program
does not produce (injected faults, the recorder's own drop counts) are reported, not compared.
Exit 0 "identical"; 1 different (the first differing scan and field; with a changed config, the
transitions that differ and the time at each speed level before and after); 2 an unreadable file,
a file of another format, or one with dropped scans.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from plc_runtime.app.commands.common import EXIT_FAILED, EXIT_INVALID, EXIT_OK, add_set_argument

PROGRAM_EVENTS = ("transition", "command")  # what the program's scan writes (journal.diff)


def register(commands: Any) -> None:
    parser: argparse.ArgumentParser = commands.add_parser(
        "replay", help="replay a recording (FILE.mcap) through a fresh scan and compare its outputs"
    )
    parser.add_argument("recording", help="the recording, FILE.mcap (any file of a rotated series)")
    parser.add_argument("--cell", help="cell config to replay with instead of the one recorded in the file")
    add_set_argument(parser, "override a key of the recorded (or --cell) config; repeatable")
    parser.add_argument("--out", help="write the replay's journal.jsonl and report.txt to this folder")
    parser.set_defaults(handler=run)


@dataclass
class ReplayResult:
    scans: int = 0
    first_difference: str | None = None
    recorded_events: list[dict[str, Any]] = field(default_factory=list)
    replayed_events: list[dict[str, Any]] = field(default_factory=list)
    reported: Counter[str] = field(default_factory=Counter)
    recorded_levels_s: dict[str, float] = field(default_factory=dict)
    replayed_levels_s: dict[str, float] = field(default_factory=dict)
    problem: str | None = None  # the file cannot be replayed (exit 2)


def _first_field_difference(recorded: dict[str, Any], replayed: dict[str, Any]) -> str | None:
    for key in [*recorded, *(k for k in replayed if k not in recorded)]:
        old, new = json.dumps(recorded.get(key)), json.dumps(replayed.get(key))
        if old != new:
            return f"{key}: recorded {old}, replayed {new}"
    return None


def replay(recording: Any, cfg: Any, recorded_cfg: Any) -> ReplayResult:
    """Feed the recording's inputs to a fresh program of ``cfg``; compare with what was recorded."""
    from plc_runtime.image import InputImage, OutputImage, forced_safe, speed_level
    from plc_runtime.journal import diff
    from plc_runtime.ops import recording_channels as ch
    from plc_runtime.ops.recording_schema import decode_float
    from plc_runtime.wiring import cell_program

    program = cell_program(cfg)  # as the live scan ran it
    result = ReplayResult()
    order = recording.scanners
    scanners: dict[str, Any] = {}
    sources: dict[str, Any] = {}
    previous_in: InputImage | None = None
    previous: OutputImage | None = None
    pending: OutputImage | None = None
    last_scan = -1
    normal, recorded_normal = cfg.speeds.normal_fraction, recorded_cfg.speeds.normal_fraction

    def differ(scan: int, t_s: float, where: str, what: str) -> None:
        if result.first_difference is None:
            result.first_difference = f"scan {scan} (t {t_s:.3f} s): {where} {what}"

    kinds = {ch.SKELETON: "skeleton", ch.ESTOP: "estop", ch.ROBOT: "robot", ch.COMMANDS: "commands"}
    for message in recording.messages:
        topic, data = message.topic, message.data
        if topic.startswith(ch.SCANNER_PREFIX):
            scanners[topic[len(ch.SCANNER_PREFIX) :]] = ch.decode_source("scanner", data)
        elif topic == ch.SKELETON:
            sources["skeleton"] = ch.decode_skeleton(data)
        elif topic in kinds:
            sources[kinds[topic]] = ch.decode_source(kinds[topic], data)
        elif topic == ch.SCAN:
            header = ch.decode_header(data)
            if last_scan >= 0 and header.scan != last_scan + 1:
                result.problem = (
                    f"the recording dropped scans {last_scan + 1}..{header.scan - 1}: "
                    "its inputs are incomplete"
                )
                return result
            last_scan = header.scan
            missing = [name for name in order if name not in scanners]
            if missing or any(k not in sources for k in ("skeleton", "estop", "robot", "commands")):
                result.problem = (
                    f"scan {header.scan}: a source has no message before it ({missing or 'devices'})"
                )
                return result
            image = InputImage(
                scan=header.scan,
                t_s=header.t_s,
                dt_s=header.dt_s,
                scanners=tuple(scanners[name] for name in order),
                skeleton=sources["skeleton"],
                estop=sources["estop"],
                robot=sources["robot"],
                commands=sources["commands"],
                watchdog_tripped=header.watchdog_tripped,
            )
            output = program.scan(image)
            result.replayed_events += diff(previous_in, image, previous, output)
            previous_in, previous, pending = image, output, output
            level = speed_level(output.safe_fraction, normal)
            result.replayed_levels_s[level] = result.replayed_levels_s.get(level, 0.0) + image.dt_s
            result.scans += 1
        elif topic in (ch.OUTPUT, ch.FORCED):
            scan, t_s = int(data["scan"]), float(data["t_s"])
            if topic == ch.FORCED:
                if previous is None or previous_in is None:
                    result.problem = "a forced safe state before the first scan"
                    return result
                forced = forced_safe(previous, scan, t_s, str(data["mode_cause"]))
                result.replayed_events += diff(previous_in, previous_in, previous, forced)
                previous, pending = forced, forced
            elif pending is None or previous_in is None:
                result.problem = f"scan {scan}: an output with no scan header before it"
                return result
            else:
                level = speed_level(decode_float(data["safe_fraction"]), recorded_normal)
                result.recorded_levels_s[level] = result.recorded_levels_s.get(level, 0.0) + previous_in.dt_s
            replayed = ch.output_data(pending)
            if message.raw != ch.dumps(replayed):  # bit for bit: the bytes the recorder wrote
                field_difference = _first_field_difference(data, replayed) or "the encoding differs"
                differ(scan, t_s, topic, field_difference)
            pending = None
        elif topic == ch.JOURNAL:
            if data.get("event") in PROGRAM_EVENTS:
                result.recorded_events.append(data)
            else:
                result.reported[str(data.get("event"))] += 1
    _compare_events(result)
    return result


def _compare_events(result: ReplayResult) -> None:
    recorded = [json.dumps(e) for e in result.recorded_events]
    replayed = [json.dumps(e) for e in result.replayed_events]
    for index, (old, new) in enumerate(zip(recorded, replayed, strict=False)):
        if old != new:
            event = result.recorded_events[index]
            where = f"journal line {index + 1} of the program's"
            what = _first_field_difference(result.recorded_events[index], result.replayed_events[index])
            _earlier(result, int(event["scan"]), float(event["t_s"]), where, what or "")
            return
    if len(recorded) != len(replayed):
        index = min(len(recorded), len(replayed))
        longer = result.recorded_events if len(recorded) > len(replayed) else result.replayed_events
        event = longer[index]
        side = "recorded" if len(recorded) > len(replayed) else "replayed"
        _earlier(
            result,
            int(event["scan"]),
            float(event["t_s"]),
            "journal",
            f"only the {side} run has line {index + 1}: {json.dumps(event)}",
        )


def _earlier(result: ReplayResult, scan: int, t_s: float, where: str, what: str) -> None:
    text = f"scan {scan} (t {t_s:.3f} s): {where} {what}"
    if result.first_difference is None or scan < int(result.first_difference.split()[1]):
        result.first_difference = text


def _transitions(events: list[dict[str, Any]]) -> list[str]:
    return [
        f"t {e['t_s']:.3f} s  {e['what']}: {e['old']} -> {e['new']} ({e['cause']})"
        for e in events
        if e["event"] == "transition" and not str(e["what"]).startswith("fb:")
    ]


def report_lines(result: ReplayResult, changed: bool) -> list[str]:
    from plc_runtime.image import SPEED_LEVELS

    reported = ", ".join(f"{kind} {n}" for kind, n in sorted(result.reported.items())) or "none"
    head = (
        f"{result.scans} scans, {len(result.recorded_events)} program journal lines recorded, "
        f"{len(result.replayed_events)} replayed; reported, not compared: {reported}"
    )
    if result.first_difference is None:
        return ["identical", head]
    lines = ["different", head, f"first difference: {result.first_difference}"]
    if changed:
        old, new = _transitions(result.recorded_events), _transitions(result.replayed_events)
        only_old = [line for line in old if line not in new]
        only_new = [line for line in new if line not in old]
        lines.append(
            f"transitions that differ ({len(only_old)} recorded only, {len(only_new)} replayed only):"
        )
        lines += [f"  - {line}" for line in only_old] + [f"  + {line}" for line in only_new]
        for name, levels in (("before", result.recorded_levels_s), ("after", result.replayed_levels_s)):
            text = ", ".join(f"{level} {levels.get(level, 0.0):.3f} s" for level in SPEED_LEVELS)
            lines.append(f"time at each speed level {name}: {text}")
    return lines


def run(args: argparse.Namespace) -> int:
    from plc_runtime.config.load import load_cell
    from plc_runtime.journal import encode
    from plc_runtime.ops.recording_read import RecordingError, read_recording

    try:
        recording = read_recording(args.recording)
    except RecordingError as exc:
        print(f"plc-runtime replay: {exc}", file=sys.stderr)
        return EXIT_INVALID
    with tempfile.TemporaryDirectory() as folder:
        recorded_path = Path(folder) / (
            Path(recording.metadata.get("cell_path", "cell.yaml")).name or "cell.yaml"
        )
        recorded_path.write_text(recording.metadata.get("cell_yaml", ""), encoding="utf-8")
        recorded_cfg = load_cell(recorded_path, recording.cell_overrides)
        cfg = load_cell(args.cell or recorded_path, [*recording.cell_overrides, *args.overrides])
    for path in recording.cut:
        print(f"note: {path} was cut (no summary): replaying up to its last complete chunk", file=sys.stderr)
    try:
        result = replay(recording, cfg, recorded_cfg)
    except (ValueError, KeyError, TypeError) as exc:
        # a message that does not decode into today's images: recorded by another version of the
        # runtime (the images' fields changed since), or damaged
        print(
            f"plc-runtime replay: {args.recording}: a message does not match this version's images "
            f"({exc}); replay it with the version that recorded it, or record it again",
            file=sys.stderr,
        )
        return EXIT_INVALID
    if result.problem is not None:
        print(f"plc-runtime replay: {args.recording}: {result.problem}", file=sys.stderr)
        return EXIT_INVALID
    lines = report_lines(result, changed=bool(args.cell or args.overrides))
    for line in lines:
        print(line)
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "journal.jsonl").write_text(
            "".join(encode(e) for e in result.replayed_events), encoding="utf-8"
        )
        (out / "report.txt").write_text("\n".join(lines) + "\n", encoding="utf-8")
    return EXIT_OK if result.first_difference is None else EXIT_FAILED
