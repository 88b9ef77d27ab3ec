"""Controller part of the reaction time over real sockets in real time (docs/kpi.md), split in parts.

Runs the daemon as a child process with two scripted persons (one per quadrant, mirrored)
stepping in and out of the protective fields at known times, and the robot client
(``RobotClient`` on the real asyncio RTDE client) in this process. Every OSSD edge that changed the
speed (found as the KPI study finds them, ``sim/recording.EdgeRecorder``: the scanner frame's
capture time plus its output delay, so the sensor part, the response time, is not counted here)
is matched to the scan that published the new speed and to the data package in which the client
applied it. Both processes stamp CLOCK_MONOTONIC (``time.perf_counter_ns``).

- scan: OSSD edge -> the scan that read it has published (waiting for the scan + execution);
- transport: publish -> the client holds the decoded data package (RTDE cycle + TCP + decode);
- client: package -> the control step has applied the new speed.

Target p99 <= 2 scan periods + 1 RTDE period + 1 ms; the seed's -3.25 ms (-29 %) implies 11.2 ms
(traditional) -> 8.0 ms (proposed), which can only be a controller part.
"""

from __future__ import annotations

import argparse
import asyncio
import io
import json
import subprocess
import sys
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from benchmarks.common import machine, table  # noqa: E402
from plc_runtime.config.cell import QUADRANTS, CellConfig  # noqa: E402
from plc_runtime.config.load import load_cell  # noqa: E402
from plc_runtime.config.person import PersonConfig, Waypoint  # noqa: E402
from plc_runtime.config.scenario import ScenarioConfig  # noqa: E402
from plc_runtime.io.devices import DeviceSet  # noqa: E402
from plc_runtime.study.recording import EdgeRecorder, ScannerWiring  # noqa: E402

START_S = 3.0  # the persons start stepping once the client runs
LEG_M, SPEED_MPS, DWELL_S = 0.2, 1.6, 0.12


def persons(cfg: CellConfig, edges: int) -> tuple[PersonConfig, ...]:
    """Two persons, one per quadrant, across the protective boundary and back, ``edges`` times."""
    boundary = cfg.area.near_x_m + cfg.scanners[0].protective_field.depth_m
    out, inside = boundary + LEG_M, boundary - LEG_M
    points = [(out if k % 2 == 0 else inside) for k in range(edges + 1)]
    return tuple(
        PersonConfig(
            f"operator_{side}", tuple(Waypoint(x, y, SPEED_MPS, DWELL_S) for x in points), appear_s=START_S
        )
        for side, y in (("left", 0.22), ("right", -0.22))
    )


def serve(cell: str, host: str, edges: int, out: str) -> None:
    """The daemon, recording when each change of the safe fraction was published."""
    from plc_runtime.app import log
    from plc_runtime.app.daemon import Daemon

    log.configure("console", level="warning")

    # A watchdog trip latches a stop until a Reset, which would end the measurement on a busy
    # machine; the watchdog is not what this measures, so it is made very tolerant here.
    cfg = load_cell(cell, [f"rtde.host={host}", "scan.watchdog_s=1.0", "scan.watchdog_sensitivity=1000000"])
    people = persons(cfg, edges)
    duration = START_S + edges * (2 * LEG_M / SPEED_MPS + DWELL_S) + 2.0
    scenario = ScenarioConfig(name="reaction", duration_s=duration, persons=people)
    daemon = Daemon(cfg, scenario, journal_path=str(ROOT / "out" / "bench_reaction.jsonl"), out=io.StringIO())
    changes: list[tuple[float, int, float]] = []
    origin = [2**63]
    # the scanners' own output edges (frame capture + output delay), as the KPI study finds them
    recorder = EdgeRecorder(
        [
            ScannerWiring(QUADRANTS.index(s.quadrant), device.output_delay_s)
            for s, device in zip(cfg.scanners, DeviceSet(cfg).scanners, strict=True)  # their output delays
        ]
    )

    class Recording:
        def __init__(self, inner: Any):
            self.inner = inner

        def run_scan(self, scan: int, t_ns: int, dt_ns: int, watchdog_tripped: bool) -> None:
            start = time.perf_counter_ns()
            if t_ns > 0:  # scan 0 runs before the executor's real-time origin is set
                origin[0] = min(origin[0], start - t_ns)  # release = origin + t: the least late scan shows it
            before = self.inner.latest.safe_fraction if self.inner.latest is not None else None
            self.inner.run_scan(scan, t_ns, dt_ns, watchdog_tripped)
            after = self.inner.latest.safe_fraction
            if after != before:
                changes.append((t_ns / 1e9, time.perf_counter_ns(), after))
            recorder.after_scan(self.inner.latest_input, self.inner.latest)

        def force_safe(self, scan: int, t_ns: int, cause: str) -> None:
            self.inner.force_safe(scan, t_ns, cause)

    from plc_runtime.scan.executor import ScanExecutor

    class RecordingExecutor(ScanExecutor):
        def __init__(self, clock: Any, cycle: Any, *args: Any):
            super().__init__(clock, Recording(cycle), *args)

    daemon.executor_class = RecordingExecutor
    daemon.run(install_signals=True)
    edges_s = [(e.t_edge_s, e.t_publish_s) for e in recorder.edges if e.speed_changed]
    Path(out).write_text(json.dumps({"origin_ns": origin[0], "changes": changes, "edges": edges_s}))


async def client(cell: str, host: str, edges: int) -> list[tuple[float, int, int]]:
    from plc_runtime.robot.client import ClientOptions, RobotClient
    from plc_runtime.robot.step import RobotStep
    from plc_runtime.rtde import roles

    cfg = load_cell(cell)
    robot = RobotStep(cfg)
    records: list[tuple[float, int, int]] = []
    last = [-1.0]

    def observe(values: Mapping[str, Any], received_ns: int, applied_ns: int) -> None:
        scaling = float(values["speed_scaling"])
        if scaling != last[0]:
            last[0] = scaling
            records.append((scaling, received_ns, applied_ns))

    # A daemon stalled past the client's watchdog on a busy machine must not end the measurement.
    duration = START_S + edges * (2 * LEG_M / SPEED_MPS + DWELL_S) + 1.0
    # the robot registers are the robot role's (docs/rtde.md, "Roles"): present its token, as
    # ``plc-runtime robot`` does, read from the daemon's token file at every connection
    token_path = roles.default_token_path(host, 30004)
    options = ClientOptions(
        host=host, reconnect=True, status_interval_s=1e9, duration_s=duration,
        role_claim=lambda: roles.claim_from(token_path, "robot"),
    )  # fmt: skip
    robot_client = RobotClient(robot, options, io.StringIO())
    robot_client.observer = observe
    await robot_client.run()
    return records


def measure(
    cell: str, host: str, edges: int
) -> tuple[list[float], list[float], list[float], list[float], int]:
    out = ROOT / "out" / "bench_reaction_changes.json"  # the daemon's published changes
    out.parent.mkdir(exist_ok=True)
    daemon = subprocess.Popen(
        [sys.executable, __file__, "--serve", cell, "--host", host, "--edges", str(edges), "--out", str(out)],
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 20
        records: list[tuple[float, int, int]] = []
        while time.monotonic() < deadline:
            records = asyncio.run(client(cell, host, edges))
            if records:
                break
            time.sleep(0.2)  # not serving yet
        daemon.wait(timeout=120)
    finally:
        if daemon.poll() is None:
            daemon.kill()
    data = json.loads(out.read_text())
    print(
        f"{Path(cell).name}: {len(data['changes'])} published changes, {len(records)} client changes",
        file=sys.stderr,
    )
    origin, changes, edge_list = data["origin_ns"], data["changes"], data["edges"]
    published_at = {round(t_s, 6): (ns, fraction) for t_s, ns, fraction in changes}
    scan, transport, client_part, total = [], [], [], []
    for k, (edge_s, publish_s) in enumerate(edge_list):
        edge_ns = origin + round(edge_s * 1e9)
        next_edge_ns = origin + round(edge_list[k + 1][0] * 1e9) if k + 1 < len(edge_list) else 2**63
        published = published_at.get(round(publish_s, 6))
        if published is None:
            continue
        published_ns, new = published
        # the client's package with the new speed, before the next edge (else it missed this one)
        applied = next((r for r in records if r[0] == new and published_ns <= r[1] < next_edge_ns), None)
        if applied is None:
            continue
        scan.append((published_ns - edge_ns) / 1e6)
        transport.append((applied[1] - published_ns) / 1e6)
        client_part.append((applied[2] - applied[1]) / 1e6)
        total.append((applied[2] - edge_ns) / 1e6)
    return scan, transport, client_part, total, len(edge_list)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--edges", type=int, default=200, help="OSSD edges per config (about 0.37 s each)")
    parser.add_argument("--host", default="127.0.0.3")
    parser.add_argument(
        "--configs", nargs="+", default=["cell.yaml", "cell_ur5e.yaml"], help="cells of configs/"
    )
    parser.add_argument("--serve", help=argparse.SUPPRESS)
    parser.add_argument("--out", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.serve:
        serve(args.serve, args.host, args.edges, args.out)
        return
    rows = []
    results: dict[str, dict[str, object]] = {}
    for name in args.configs:
        cell = str(ROOT / "configs" / name)
        cfg = load_cell(cell)
        scan, transport, client_part, total, expected = measure(cell, args.host, args.edges)
        results[name] = {
            "edges": expected,
            "scan_ms": scan,
            "transport_ms": transport,
            "client_ms": client_part,
            "total_ms": total,
        }
        target_ms = (2 * cfg.scan.period_s + 1 / cfg.rtde.base_rate_hz + 0.001) * 1e3
        for part, values in (
            ("scan", scan),
            ("transport", transport),
            ("client", client_part),
            ("total", total),
        ):
            a = np.array(values) if values else np.zeros(1)
            rows.append(
                [
                    f"{name} ({cfg.rtde.base_rate_hz:g} Hz)",
                    part,
                    f"{len(values)}/{expected}",
                    float(np.percentile(a, 50)),
                    float(np.percentile(a, 99)),
                    float(a.max()),
                    f"{target_ms:.0f}" if part == "total" else "",
                ]
            )
    # the seed gives -3.25 ms (-29 %), proposed against traditional: 3.25 / 0.29 = 11.2 -> 8.0 ms
    rows.append(["seed paper, proposed (implied)", "total", "", 3.25 / 0.29 - 3.25, "", "", ""])
    rows.append(["seed paper, traditional (implied)", "total", "", 3.25 / 0.29, "", "", ""])
    print(f"machine: {machine()}")
    print("controller part of the reaction time: OSSD edge -> the robot client applied the new speed (ms)")
    print(table(["config", "part", "edges", "p50 ms", "p99 ms", "max ms", "target p99 ms"], rows))
    # the measurement for `plc-runtime kpi --reaction` (docs/kpi.md gives the format)
    measured = ROOT / "out" / "bench_reaction.json"
    measured.write_text(json.dumps({"machine": machine(), "configs": results}, indent=1) + "\n")
    print(f"wrote {measured.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
