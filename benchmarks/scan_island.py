"""The scan as a real-time island: the daemon under load against a C deadline loop beside it.

Runs ``plc-runtime run configs/cell_ur5e.yaml --robot --scenario WALK`` (2 ms scan, RTDE 500 Hz,
the UR5 kinematic client as its child, a person walking in and out of the left quadrant for the
whole run) with 8 unmodified ``ur_rtde`` ``RTDEReceiveInterface`` clients at 500 Hz in another
process, twice in one sitting: with the scan on the daemon's main thread (``scan.process=false``,
the path of main before the island) and in a process of its own (the default). Beside each, a C
program compiled here at run time sleeps to absolute 2 ms deadlines with ``clock_nanosleep`` at
the scan process's scheduling (SCHED_FIFO ``scan.process_priority`` where allowed), under the
same load: its overruns and lateness are the machine's floor for that sitting (no C compiler:
that row is skipped, with a message).

Prints per row: overruns and skipped periods, lateness p50 / p99 / p99.9 / max, execution p50 / p99,
the largest RTDE gap of the 8 receivers (the daemon's summary: the same counters its status line
and the metrics read), and the targets of issue 14 against the C loop of the same sitting.
The load average at the start and the end is printed: other work on the machine changes the floor.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from benchmarks.common import load_line, machine, steal_line, steal_ms, table  # noqa: E402
from benchmarks.scan_lateness import PLANT_PORTS, attach_plant_client  # noqa: E402
from plc_runtime.config.load import load_cell  # noqa: E402
from tests.conftest import free_loopback_host, wait_for_port  # noqa: E402

RECEIVERS = 8
OVERRIDES: list[str] = []  # --set KEY=VALUE for both daemons
PLANT: list[bool] = []  # --plant: the HMI, OPC UA and Modbus on, each with a client
PERIOD_US = 2000

C_LOOP = r"""
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <sched.h>

#define BINS 200000
static long counts[BINS];

static long pct(long n, double p) {
    long rank = (long)(n * p / 100.0 + 0.999999), seen = 0;
    if (rank < 1) rank = 1;
    for (long i = 0; i < BINS; i++) { seen += counts[i]; if (seen >= rank) return i; }
    return BINS - 1;
}

int main(int argc, char **argv) {
    double duration_s = atof(argv[1]);
    int priority = atoi(argv[2]);
    const char *policy = "normal";
    if (priority > 0) {
        struct sched_param param = { .sched_priority = priority };
        if (sched_setscheduler(0, SCHED_FIFO, &param) == 0) policy = "SCHED_FIFO";
    }
    const long period = 2000000;
    struct timespec next, now;
    clock_gettime(CLOCK_MONOTONIC, &next);
    long scans = (long)(duration_s * 1e9 / period), overruns = 0, skipped = 0, max = 0, n = 0;
    for (long k = 0; k < scans; k++) {
        next.tv_nsec += period;
        while (next.tv_nsec >= 1000000000) { next.tv_nsec -= 1000000000; next.tv_sec++; }
        clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, NULL);
        clock_gettime(CLOCK_MONOTONIC, &now);
        long late = (now.tv_sec - next.tv_sec) * 1000000000L + (now.tv_nsec - next.tv_nsec);
        if (late < 0) late = 0;
        long bin = late / 1000;
        counts[bin < BINS ? bin : BINS - 1]++;
        n++;
        if (late > max) max = late;
        if (late >= period) {  /* woke after the next release: an overrun; skip the missed ones */
            long missed = late / period;
            overruns++;
            skipped += missed;
            k += missed;
            for (long i = 0; i < missed; i++) {
                next.tv_nsec += period;
                while (next.tv_nsec >= 1000000000) { next.tv_nsec -= 1000000000; next.tv_sec++; }
            }
        }
    }
    printf("%s scans %ld overruns %ld skipped %ld p50 %ld p99 %ld p99.9 %ld max %ld\n", policy, n,
           overruns, skipped, pct(n, 50), pct(n, 99), pct(n, 99.9), max / 1000);
    return 0;
}
"""


@dataclass
class Row:
    name: str
    scans: int = 0
    overruns: int = 0
    skipped: int = 0
    late: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)  # p50, p99, p99.9, max (us)
    execution: tuple[float, float] = (0.0, 0.0)  # p50, p99 (us)
    largest_gap_periods: float = 0.0
    clients: int = 0
    notes: list[str] = field(default_factory=list)

    def cells(self) -> list[object]:
        return [
            self.name,
            self.scans,
            self.overruns,
            self.skipped,
            *self.late,
            *(self.execution if self.execution != (0.0, 0.0) else ("-", "-")),
            f"{self.largest_gap_periods:.1f} ({self.clients})" if self.clients else "-",
        ]


def compile_loop(tmp: Path) -> Path | None:
    compiler = shutil.which("cc") or shutil.which("gcc")
    if compiler is None:
        print("no C compiler (cc, gcc): the C deadline loop rows are skipped")
        return None
    source, binary = tmp / "deadline_loop.c", tmp / "deadline_loop"
    source.write_text(C_LOOP)
    subprocess.run([compiler, "-O2", "-o", str(binary), str(source)], check=True)
    return binary


def walk_scenario(tmp: Path, duration_s: float) -> Path:
    """A person walking into the left quadrant's protective field and out again, for the whole run."""
    rounds = int(duration_s / 19.0) + 2
    waypoints = ["      - {x_m: 5.5, y_m: 0.22, dwell_s: 2.0}"]
    for _ in range(rounds):
        waypoints += [
            "      - {x_m: 1.6, y_m: 0.22, speed_mps: 0.5, dwell_s: 4.0}",
            "      - {x_m: 5.5, y_m: 0.22, speed_mps: 0.8, dwell_s: 2.0}",
        ]
    path = tmp / "walk_loop.yaml"
    path.write_text(
        "name: walk_loop\n"
        f"cell: {ROOT / 'configs' / 'cell_ur5e.yaml'}\n"
        f"duration_s: {duration_s + 60:g}\n"
        "seed: 1\n"
        "persons:\n"
        "  - name: operator\n"
        "    appear_s: 0.0\n"
        "    waypoints:\n" + "\n".join(waypoints) + "\n"
    )
    return path


def c_row(name: str, output: str) -> Row:
    found = re.search(
        r"(\S+) scans (\d+) overruns (\d+) skipped (\d+) p50 (\d+) p99 (\d+) p99.9 (\d+) max (\d+)", output
    )
    if found is None:
        return Row(name, notes=[f"C loop: no result ({output.strip()!r})"])
    g = found.groups()
    return Row(
        f"{name} ({g[0]})",
        int(g[1]),
        int(g[2]),
        int(g[3]),
        (float(g[4]), float(g[5]), float(g[6]), float(g[7])),
    )


def daemon_row(name: str, output: str) -> Row:
    row = Row(name)
    found = re.search(r"^scans (\d+) at .*?overruns (\d+), skipped periods (\d+)", output, re.MULTILINE)
    if found is None:
        row.notes.append("no summary from the daemon")
        return row
    row.scans, row.overruns, row.skipped = (int(v) for v in found.groups())
    late = re.search(r"^lateness\s+p50 (\d+) us\s+p99 (\d+) us\s+p99.9 (\d+) us\s+max (\d+) us", output, re.M)
    if late:
        row.late = tuple(float(v) for v in late.groups())  # type: ignore[assignment]
    execution = re.search(r"^execution p50 (\d+) us\s+p99 (\d+) us", output, re.MULTILINE)
    if execution:
        row.execution = (float(execution.group(1)), float(execution.group(2)))
    gaps = [
        float(g)
        for g in re.findall(r"^rtde client .*largest gap [\d.]+ ms \(([\d.]+) periods\)", output, re.M)
    ]
    row.clients = len(gaps)
    row.largest_gap_periods = max(gaps, default=0.0)
    row.notes += [line for line in output.splitlines() if line.startswith(("scan:", "scan process"))]
    return row


def sitting(
    name: str, process: bool, duration_s: float, scenario: Path, loop: Path | None, priority: int, tmp: Path
) -> tuple[Row, Row | None]:
    host = free_loopback_host()
    command = [
        *(sys.executable, "-m", "plc_runtime.app.cli", "run", str(ROOT / "configs" / "cell_ur5e.yaml")),
        *("--robot", "--scenario", str(scenario), "--duration", f"{duration_s:g}"),
        *("--set", f"rtde.host={host}", "--set", f"scan.process={'true' if process else 'false'}"),
        *("--journal", str(tmp / f"journal_{int(process)}.jsonl")),
        *(item for override in OVERRIDES for item in ("--set", override)),
    ]
    hmi, opcua, modbus = PLANT_PORTS
    if PLANT:
        command += [
            "--hmi",
            f"{host}:{hmi}",
            "--opcua",
            f"opc.tcp://{host}:{opcua}",
            "--modbus",
            f"{host}:{modbus}",
        ]
    stolen_before = steal_ms()
    daemon = subprocess.Popen(command, cwd=tmp, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    receivers = c_loop = plant = None
    try:
        wait_for_port(host, 30004, 120.0)
        if PLANT:
            wait_for_port(host, hmi, 120.0)
            # the daemon's clock starts once the interfaces are up: the clients stop before it ends
            plant = attach_plant_client(host, PLANT_PORTS, max(5.0, duration_s - 5.0))
        receivers = subprocess.Popen(
            [
                sys.executable,
                str(ROOT / "benchmarks" / "soak.py"),
                "--receivers-process",
                host,
                str(RECEIVERS),
            ],
            cwd=ROOT,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,  # ur_rtde's "End of file" when the daemon closes first
            text=True,
        )
        assert receivers.stdout is not None
        if receivers.stdout.readline().strip() != "ready":
            raise RuntimeError("the ur_rtde receivers did not start")
        if loop is not None:  # beside the daemon, for all but the start and the end of its run
            c_loop = subprocess.Popen(
                [str(loop), f"{max(5.0, duration_s - 8.0):g}", str(priority)],
                stdout=subprocess.PIPE,
                text=True,
            )
        out, _ = daemon.communicate(timeout=duration_s + 240)
        stolen = steal_line(stolen_before, steal_ms())
        if plant is not None:
            print(f"{name}: plant clients: {plant.communicate(timeout=60)[0].strip()}")
    finally:
        if receivers is not None and receivers.poll() is None:
            receivers.send_signal(signal.SIGTERM)
            receivers.communicate(timeout=30)
        if daemon.poll() is None:
            daemon.kill()
            daemon.communicate()
        if plant is not None and plant.poll() is None:
            plant.kill()
            plant.communicate()
    beside = None
    if c_loop is not None:
        c_out, _ = c_loop.communicate(timeout=60)
        beside = c_row("C clock_nanosleep loop beside it", c_out)
    row = daemon_row(name, out)
    # a vCPU the hypervisor holds stalls whatever runs on it, the scan or the C loop
    row.notes.append(stolen)
    return row, beside


def bare_scan(duration_s: float, scenario: str) -> int:
    """The scan alone (``--bare-scan``): the daemon's scan of the same cell and person in a process of
    its own at the scan process's scheduling, with no daemon, no RTDE and no robot client: the arm's
    joints swing by 0.3 rad around home (new RTDE inputs every scan, as the robot client writes
    them), so the distances to the arm run as in the daemon. As in the scan process, each period's
    slack before the scan writes the new inputs with their geometry (the daemon's mirror computes
    it from another process there) and makes the simulated devices' frames for that scan
    (``DeviceSet.prepare``); prints its statistics as the daemon's summary lines."""
    import gc
    import math

    from plc_runtime.app.scan_process import PREPARE_SLACK_NS, realtime_setup
    from plc_runtime.app.status import summary_lines
    from plc_runtime.config.scenario import load_scenario
    from plc_runtime.robot.mirror import RobotMirror
    from plc_runtime.rtde.controller import ControllerState, RtdeInputs
    from plc_runtime.scan.clock import MonotonicClock
    from plc_runtime.wiring import build_scan

    cfg = load_cell(ROOT / "configs" / "cell_ur5e.yaml", OVERRIDES)
    controller = ControllerState()
    home = cfg.robot.home_q_rad
    mirror = RobotMirror(cfg)

    class Slack(MonotonicClock):
        """The scan process's slack: the next scan's inputs and geometry, then its device frames."""

        def sleep_until_ns(self, deadline_ns: int) -> None:
            executor = scan.executor
            t_ns = executor.tick * executor.period_ns
            q = tuple(a + 0.3 * math.sin(0.5 * t_ns / 1e9 + i) for i, a in enumerate(home))
            scans = executor.stats.scans
            inputs = RtdeInputs(heartbeat=scans, heartbeat_changes=scans + 1, q_rad=q)
            mirror.geometry(inputs, 0.0)  # the daemon's part; the scan then finds it made
            controller.scan_inputs = inputs
            if deadline_ns - time.perf_counter_ns() > PREPARE_SLACK_NS:
                scan.cell.prepare(t_ns)
            super().sleep_until_ns(deadline_ns)

    scan = build_scan(
        cfg,
        load_scenario(scenario),
        clock=Slack(round(cfg.scan.spin_s * 1e9)),
        journal=None,
        stall=time.sleep,
        controller=controller,
        geometry=mirror.geometry,
    )
    got = realtime_setup(cfg.scan.process_priority, cfg.scan.cpu)
    gc.collect()
    gc.freeze()
    gc.disable()
    stats = scan.executor.run(until_t_s=duration_s)
    print("\n".join(summary_lines(stats, scan.cell.transitions, cfg.scan.period_s)))
    print("scan: " + "; ".join(got))
    return 0


def targets(island: Row, floor: Row | None) -> list[str]:
    lines = []
    if floor is not None:
        lines.append(
            f"overruns {island.overruns} <= C loop's {floor.overruns} + 2: "
            + ("met" if island.overruns <= floor.overruns + 2 else "NOT met")
        )
        lines.append(
            f"lateness p99.9 {island.late[2]:.0f} us <= 2 x C loop's {floor.late[2]:.0f} us: "
            + ("met" if island.late[2] <= 2 * max(floor.late[2], 1.0) else "NOT met")
        )
    lines.append(
        f"execution p99 {island.execution[1]:.0f} us <= 300 us: "
        + ("met" if island.execution[1] <= 300 else "NOT met")
    )
    lines.append(
        f"largest RTDE gap {island.largest_gap_periods:.1f} periods <= 3 over {island.clients} clients: "
        + ("met" if island.clients and island.largest_gap_periods <= 3 else "NOT met")
    )
    return lines


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--duration", type=float, default=60.0, help="seconds per daemon run (600 for the report)"
    )
    parser.add_argument("--only", choices=("before", "after"), help="run one of the two sittings")
    parser.add_argument(
        "--plant", action="store_true", help="also the HMI + /metrics, OPC UA and Modbus on, a client each"
    )
    parser.add_argument("--bare-scan", nargs=2, metavar=("DURATION", "SCENARIO"), help=argparse.SUPPRESS)
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="a config override")
    args = parser.parse_args()
    OVERRIDES.extend(args.set)
    if args.plant:
        PLANT.append(True)
    if args.bare_scan:
        return bare_scan(float(args.bare_scan[0]), args.bare_scan[1])
    priority = load_cell(ROOT / "configs" / "cell_ur5e.yaml").scan.process_priority
    load_start = os.getloadavg()
    rows: list[Row] = []
    pairs: list[tuple[Row, Row | None]] = []
    with tempfile.TemporaryDirectory() as name:
        tmp = Path(name)
        loop = compile_loop(tmp)
        scenario = walk_scenario(tmp, args.duration)
        runs = [("before: scan on the daemon's main thread", False), ("after: scan in its own process", True)]
        for title, process in runs:
            if args.only and (args.only == "after") != process:
                continue
            daemon, beside = sitting(title, process, args.duration, scenario, loop, priority, tmp)
            pairs.append((daemon, beside))
            rows.append(daemon)
            if beside is not None:
                rows.append(beside)
        if not args.only:  # the program's own cost in real time, right after, without the load
            sets = [item for override in OVERRIDES for item in ("--set", override)]
            bare = subprocess.run(
                [
                    sys.executable,
                    __file__,
                    *sets,
                    "--bare-scan",
                    f"{min(args.duration, 60.0):g}",
                    str(scenario),
                ],
                capture_output=True,
                text=True,
                check=False,
            )
            rows.append(
                daemon_row(
                    "the scan alone, the arm swinging (no daemon, RTDE, clients; <= 60 s)", bare.stdout
                )
            )
    load_end = os.getloadavg()
    print(f"machine: {machine()}")
    print(load_line(load_start, load_end))
    print(
        f"configs/cell_ur5e.yaml --robot, a person walking in and out, {RECEIVERS} ur_rtde receivers "
        "at 500 Hz, "
        f"{args.duration:g} s per daemon; the C loop at the scan process's scheduling (priority {priority})"
    )
    headers = [
        "loop",
        "scans",
        "overruns",
        "skipped",
        "late p50 us",
        "late p99 us",
        "late p99.9 us",
        "late max us",
        "exec p50 us",
        "exec p99 us",
        "largest RTDE gap, periods (clients)",
    ]
    print(table(headers, [r.cells() for r in rows]))
    for row in rows:
        for note in row.notes:
            print(f"{row.name}: {note}")
    for daemon, beside in pairs:
        if daemon.name.startswith("after"):
            print("issue 14 item 1 targets (against the C loop of the same sitting):")
            for line in targets(daemon, beside):
                print(f"  {line}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
