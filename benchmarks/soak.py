"""Soak: the daemon's memory over a long run at 500 Hz with 8 ur_rtde receivers and the robot client.

The daemon's memory is its own process's resident set plus its scan process's (the real-time
island, docs/architecture.md); both are sampled and the slope is of their sum.

Runs ``plc-runtime run configs/cell_ur5e.yaml --robot`` (2 ms scan, RTDE 500 Hz, the UR5
kinematic client as its child) with 8 unmodified ``ur_rtde`` ``RTDEReceiveInterface`` clients
at 500 Hz in another process, for ``--duration`` seconds (600 by default; an hour is
``--duration 3600``). Every ``--interval`` seconds it samples the daemon's resident set
(``VmRSS`` of /proc/PID/status) and prints the least-squares slope of RSS over time after the
first ``--warmup`` seconds, in MB per minute, against the target (under 0.01 MB/min), with the
slope of each half of that window (growth that levels off shows as a smaller second half).
It also checks that every receiver kept streaming and the robot link held.

``--tracemalloc SECONDS`` runs the daemon with tracemalloc on (``PLC_RUNTIME_TRACEMALLOC``,
plc_runtime/app/memtrace.py) and keeps its growth reports: that is how to find what grows.
The RSS figures of such a run are not the daemon's (tracing costs memory and time).
``--memstats SECONDS`` runs it with ``PLC_RUNTIME_MEMSTATS`` (plc_runtime/app/memstats.py): the
collector's generations, pymalloc's blocks per size class and glibc's heap every N seconds, for
what tracemalloc cannot see (objects parked in CPython's free lists); ``--memstats-walk`` adds
the containers that grew and who holds them (slow: that run's RSS is not the daemon's either).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from benchmarks.common import load_line, machine, table  # noqa: E402
from plc_runtime.app.memstats import rss_kb  # noqa: E402
from tests.conftest import free_loopback_host, wait_for_port  # noqa: E402

TARGET_MB_PER_MIN = 0.01
RECEIVERS = 8


def rss_mb(pid: int) -> float:
    return rss_kb(pid) / 1024.0


def scan_process_pid(daemon_pid: int) -> int | None:
    """The daemon's scan process (app/scan_process.py): the child forked from it, so with the daemon's
    own command line (the robot client, its other child, has another); None while the scan runs in
    the daemon's process."""
    command = Path(f"/proc/{daemon_pid}/cmdline").read_bytes()
    for status in Path("/proc").glob("[0-9]*/status"):
        try:
            text = status.read_text()
            if f"\nPPid:\t{daemon_pid}\n" in text and (status.parent / "cmdline").read_bytes() == command:
                return int(status.parent.name)
        except OSError:
            continue  # a process that just ended
    return None


def slope_mb_per_min(t_s: np.ndarray, rss: np.ndarray) -> float:
    if len(t_s) < 3:
        return float("nan")
    return float(np.polyfit(t_s / 60.0, rss, 1)[0])


# -- the receivers' process -----------------------------------------------------------------------


def run_receivers(host: str, count: int) -> int:
    """``count`` ur_rtde receivers at 500 Hz; each second, whose timestamp did not move; until SIGTERM."""
    import rtde_receive

    receivers = [rtde_receive.RTDEReceiveInterface(host, 500.0) for _ in range(count)]
    last = [r.getTimestamp() for r in receivers]
    stuck = [0] * count
    seconds = 0
    stopping = False

    def stop(*_: Any) -> None:
        nonlocal stopping
        stopping = True

    signal.signal(signal.SIGTERM, stop)
    print("ready", flush=True)
    while not stopping:
        time.sleep(1.0)
        seconds += 1
        for i, receiver in enumerate(receivers):
            stamp = receiver.getTimestamp()
            if stamp == last[i] or not receiver.isConnected():
                stuck[i] += 1
            last[i] = stamp
    summary = {
        "seconds": seconds,
        "stuck_seconds": stuck,
        "connected": [bool(r.isConnected()) for r in receivers],
        "timestamps_s": last,
    }
    for receiver in receivers:
        receiver.disconnect()
    print(json.dumps(summary), flush=True)
    return 0


# -- the parent -----------------------------------------------------------------------------------


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--duration", type=float, default=600.0, help="seconds of soak (default 600)")
    parser.add_argument("--warmup", type=float, default=60.0, help="seconds left out of the slope (60)")
    parser.add_argument("--interval", type=float, default=5.0, help="seconds between RSS samples (5)")
    parser.add_argument("--tracemalloc", type=float, metavar="SECONDS", help="tracemalloc reports every N s")
    parser.add_argument("--trace-file", default="out/memtrace.txt", help="where the reports go")
    parser.add_argument(
        "--memstats", type=float, metavar="SECONDS", help="object counts and allocator figures every N s"
    )
    parser.add_argument("--memstats-file", default="out/memstats.txt", help="where those go")
    parser.add_argument(
        "--memstats-walk",
        action="store_true",
        help="with --memstats: also the containers that grew and who holds them (slow: it disturbs the RSS)",
    )
    parser.add_argument("--receivers-process", nargs=2, metavar=("HOST", "COUNT"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.receivers_process:
        return run_receivers(args.receivers_process[0], int(args.receivers_process[1]))
    if args.duration <= args.warmup + 3 * args.interval:
        parser.error("--duration must leave at least 3 samples after --warmup")

    host = free_loopback_host()
    env = dict(os.environ)
    trace_path = (ROOT / args.trace_file).resolve()
    if args.tracemalloc:
        trace_path.parent.mkdir(parents=True, exist_ok=True)
        trace_path.unlink(missing_ok=True)
        env["PLC_RUNTIME_TRACEMALLOC"] = f"{args.tracemalloc:g}:{trace_path}"
    stats_path = (ROOT / args.memstats_file).resolve()
    if args.memstats:
        stats_path.parent.mkdir(parents=True, exist_ok=True)
        stats_path.unlink(missing_ok=True)
        env["PLC_RUNTIME_MEMSTATS"] = f"{args.memstats:g}:{stats_path}"
        if args.memstats_walk:
            env["PLC_RUNTIME_MEMSTATS_WALK"] = "1"
    load_start = os.getloadavg()
    samples: list[tuple[float, float]] = []
    with tempfile.TemporaryDirectory() as tmp:
        out_path = Path(tmp) / "daemon.out"
        with out_path.open("w") as daemon_out:
            daemon = subprocess.Popen(
                [
                    *(sys.executable, "-m", "plc_runtime.app.cli", "run"),
                    *(str(ROOT / "configs" / "cell_ur5e.yaml"), "--robot", "--set", f"rtde.host={host}"),
                    *("--journal", str(Path(tmp) / "journal.jsonl")),
                ],
                cwd=tmp,
                env=env,
                stdout=daemon_out,
                stderr=subprocess.DEVNULL,
            )
        receivers = None
        try:
            wait_for_port(host, 30004, 60.0)
            receivers = subprocess.Popen(
                [sys.executable, __file__, "--receivers-process", host, str(RECEIVERS)],
                cwd=ROOT,
                stdout=subprocess.PIPE,
                text=True,
            )
            assert receivers.stdout is not None
            if receivers.stdout.readline().strip() != "ready":
                raise RuntimeError("the ur_rtde receivers did not start")
            start = time.monotonic()
            scan_pid: int | None = None
            while (elapsed := time.monotonic() - start) < args.duration:
                if daemon.poll() is not None:
                    raise RuntimeError(f"the daemon exited early ({daemon.returncode})")
                if scan_pid is None:
                    scan_pid = scan_process_pid(daemon.pid)
                scan_mb = rss_mb(scan_pid) if scan_pid is not None else 0.0
                samples.append((elapsed, rss_mb(daemon.pid), scan_mb))
                time.sleep(max(0.0, start + len(samples) * args.interval - time.monotonic()))
            receivers.send_signal(signal.SIGTERM)
            summary = json.loads(receivers.stdout.readline())
            receivers.wait(30)
        finally:
            if receivers is not None and receivers.poll() is None:
                receivers.kill()
                receivers.wait()
            daemon.terminate()
            daemon.wait(60)
        daemon_lines = out_path.read_text().splitlines()
    load_end = os.getloadavg()

    t_s = np.array([t for t, _, _ in samples])
    rss_daemon = np.array([r for _, r, _ in samples])
    rss_scan = np.array([r for _, _, r in samples])
    rss = rss_daemon + rss_scan  # the daemon's memory is both processes'; the slope is of the sum
    window = t_s >= args.warmup
    middle = args.warmup + (args.duration - args.warmup) / 2
    slope = slope_mb_per_min(t_s[window], rss[window])
    first_half = slope_mb_per_min(t_s[window & (t_s < middle)], rss[window & (t_s < middle)])
    second_half = slope_mb_per_min(t_s[t_s >= middle], rss[t_s >= middle])

    print(f"machine: {machine()}")
    print(load_line(load_start, load_end))
    print(
        f"daemon configs/cell_ur5e.yaml --robot (2 ms scan, RTDE 500 Hz), {RECEIVERS} ur_rtde receivers at "
        f"500 Hz, {args.duration:g} s, RSS every {args.interval:g} s"
        + (f", tracemalloc every {args.tracemalloc:g} s (RSS not the daemon's)" if args.tracemalloc else "")
    )
    marks = sorted({0.0, args.warmup, *np.arange(0.0, args.duration, max(60.0, args.duration / 10))})
    rows = []
    for mark in marks:
        index = int(np.searchsorted(t_s, mark))
        if index < len(t_s):
            rows.append(
                [
                    f"{t_s[index]:.0f}",
                    f"{rss_daemon[index]:.2f}",
                    f"{rss_scan[index]:.2f}",
                    f"{rss[index]:.2f}",
                ]
            )
    rows.append([f"{t_s[-1]:.0f} (last)", f"{rss_daemon[-1]:.2f}", f"{rss_scan[-1]:.2f}", f"{rss[-1]:.2f}"])
    print(table(["t (s)", "daemon RSS (MB)", "scan process RSS (MB)", "sum (MB)"], rows))
    print(
        table(
            ["slope after the warm-up", "MB/min"],
            [
                [f"{args.warmup:g} s .. end (least squares, {int(window.sum())} samples)", f"{slope:+.4f}"],
                [f"first half ({args.warmup:g} .. {middle:.0f} s)", f"{first_half:+.4f}"],
                [f"second half ({middle:.0f} s .. end)", f"{second_half:+.4f}"],
                ["daemon alone, whole window", f"{slope_mb_per_min(t_s[window], rss_daemon[window]):+.4f}"],
                [
                    "scan process alone, whole window",
                    f"{slope_mb_per_min(t_s[window], rss_scan[window]):+.4f}",
                ],
            ],
        )
    )
    verdict = "met" if slope < TARGET_MB_PER_MIN else "MISSED"
    print(f"target: slope < {TARGET_MB_PER_MIN} MB/min after the warm-up: {verdict} ({slope:+.4f} MB/min)")
    stuck = summary["stuck_seconds"]
    print(
        f"receivers: {sum(summary['connected'])}/{RECEIVERS} connected at the end, seconds without a new "
        f"timestamp per receiver: {stuck} (of {summary['seconds']})"
    )
    lost = [line for line in daemon_lines if "link lost" in line]
    print(f"robot client: {'link lost: ' + lost[0] if lost else 'link held'}")
    if args.tracemalloc:
        print(f"tracemalloc reports: {trace_path}")
    if args.memstats:
        print(f"memstats: {stats_path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
