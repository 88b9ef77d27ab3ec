"""Recording's cost: per scan on the scan's thread and on the writer thread, and the daemon's scan timing
with ``--record`` on and off in the same run.

Part 1 runs the walk_through scan under the virtual clock (no robot), 5000 scans, with and without the
recorder; the scan-thread cost is the difference in time per scan (the recorder's thread is held back,
so the figure is the queue hand-off alone), the writer's cost is its time to encode and write those
scans afterwards. Part 2 runs the live daemon (configs/cell.yaml, walk_through, no robot) for
--duration seconds per leg, alternating off / on / off / on, and prints each leg's scan timing.
"""

from __future__ import annotations

import argparse
import io
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from benchmarks.common import machine, table  # noqa: E402
from plc_runtime.app.daemon import Daemon  # noqa: E402
from plc_runtime.config.load import load_cell  # noqa: E402
from plc_runtime.config.scenario import load_scenario  # noqa: E402
from plc_runtime.journal import JournalWriter  # noqa: E402
from plc_runtime.ops.recording import Recorder, RecorderObserver, RecordingSource  # noqa: E402
from plc_runtime.scan.clock import VirtualClock  # noqa: E402
from plc_runtime.wiring import build_scan  # noqa: E402

WALK = ROOT / "configs" / "scenarios" / "walk_through.yaml"
CELL = ROOT / "configs" / "cell.yaml"


def per_scan_cost(scans: int, folder: Path) -> list[list[object]]:
    scenario = load_scenario(WALK)
    cfg = load_cell(CELL)
    rows: list[list[object]] = []
    timings: dict[str, float] = {}
    for name in ("off", "on"):
        clock = VirtualClock()
        journal = JournalWriter(folder / f"journal_{name}.jsonl", threaded=False, fsync=False)
        recorder = Recorder(folder / "cost.mcap", cfg, RecordingSource.of(cfg, ()), queue_items=scans + 100)

        def attach(parts, recorder=recorder):  # type: ignore[no-untyped-def]
            parts.journal.taps.append(recorder.journal_lines)
            return [RecorderObserver(recorder, parts.cell, parts.journal)]

        scan = build_scan(
            cfg,
            scenario,
            clock=clock,
            journal=journal,
            stall=clock.advance,
            observers=attach if name == "on" else None,
        )
        started = time.perf_counter()
        scan.executor.run(max_scans=scans)
        timings[name] = (time.perf_counter() - started) / scans * 1e6
        journal.close()
        if name == "on":
            started = time.perf_counter()
            stats = recorder.close()  # the writer's work, done here on this thread
            writer_us = (time.perf_counter() - started) / scans * 1e6
            size = stats.files[0].stat().st_size
        else:
            recorder.close()
    rows.append(["scan, no recorder (baseline)", f"{timings['off']:.1f}", "", ""])
    rows.append(
        [
            "scan + recorder hand-off",
            f"{timings['on']:.1f}",
            f"{timings['on'] - timings['off']:+.1f} ({timings['on'] / timings['off']:.3f}x)",
            "",
        ]
    )
    rows.append(
        ["writer thread: encode + write", f"{writer_us:.1f}", "", f"{size / scans:.0f} B/scan compressed"]
    )
    return rows


def live_leg(record: bool, duration_s: float, host: str, folder: Path, index: int) -> list[object]:
    scenario = load_scenario(WALK)
    cfg = load_cell(CELL, [f"rtde.host={host}"])
    recorder = (
        Recorder(folder / f"live_{index}.mcap", cfg, RecordingSource.of(cfg, (f"rtde.host={host}",)))
        if record
        else None
    )
    daemon = Daemon(
        cfg,
        scenario,
        journal_path=str(folder / f"live_{index}.jsonl"),
        duration_s=duration_s,
        out=io.StringIO(),
        observers=recorder.observers if recorder is not None else None,
    )
    result = daemon.run(install_signals=False)
    dropped = size = ""
    if recorder is not None:
        stats = recorder.close()
        dropped, size = str(stats.dropped), f"{stats.files[0].stat().st_size / 1e3:.0f} kB"
    s = result.stats.summary()
    return [
        "on" if record else "off",
        result.stats.scans,
        s["lateness_p50_us"],
        s["lateness_p99_us"],
        s["lateness_max_us"],
        s["execution_p50_us"],
        s["execution_p99_us"],
        result.stats.overruns,
        result.stats.watchdog_trips,
        dropped,
        size,
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--duration", type=float, default=10.0, help="seconds per live leg")
    parser.add_argument("--scans", type=int, default=5000)
    parser.add_argument("--host", default="127.0.0.2")
    args, _ = parser.parse_known_args()
    with tempfile.TemporaryDirectory() as name:
        folder = Path(name)
        cost = per_scan_cost(args.scans, folder)
        legs = [
            live_leg(record, args.duration, args.host, folder, i)
            for i, record in enumerate((False, True, False, True))
        ]
    print(f"machine: {machine()}")
    print(f"part 1: {args.scans} scans of walk_through under the virtual clock (no robot)")
    print(table(["what", "us per scan", "vs baseline", "file"], cost))
    print(
        f"part 2: the live daemon, configs/cell.yaml + walk_through, {args.duration:g} s per leg, alternating"
    )
    print(
        table(
            [
                "record",
                "scans",
                "late p50 us",
                "late p99 us",
                "late max us",
                "exec p50 us",
                "exec p99 us",
                "overruns",
                "watchdog trips",
                "dropped",
                "file",
            ],
            legs,
        )
    )


if __name__ == "__main__":
    main()
