"""Scan timing of the real-time daemon with one ur_rtde receive client at 500 Hz.

Runs the daemon on configs/cell_ur5e.yaml (2 ms scan, RTDE at 500 Hz) for --duration seconds
with ur_rtde's RTDEReceiveInterface attached and read by a user thread, twice in one run: with
the ScanExecutor (absolute deadlines, sleep then spin) and with a naive loop that sleeps one
period after each scan (the baseline). Prints lateness (start against the absolute schedule),
start-to-start period error, overruns and execution time. Its executors stamp every scan, so the
scan runs on the daemon's main thread here (docs/architecture.md); the scan in a process of its
own, under load, is ``benchmarks/scan_island.py``.
"""

from __future__ import annotations

import argparse
import io
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from benchmarks.common import machine, table  # noqa: E402
from plc_runtime.app.daemon import Daemon  # noqa: E402
from plc_runtime.app.plant import PlantOptions  # noqa: E402
from plc_runtime.config.load import load_cell  # noqa: E402
from plc_runtime.scan.executor import ScanExecutor  # noqa: E402
from plc_runtime.scan.stats import ScanStats  # noqa: E402


class RecordingExecutor(ScanExecutor):
    """The real executor, keeping every scan's start time for the period-error figure."""

    starts: list[int]

    def run(self, max_scans=None, until_t_s=None, should_stop=None):  # type: ignore[no-untyped-def]
        self.starts = getattr(self, "starts", [])
        inner = self.cycle
        clock = self.clock
        starts = self.starts

        class Stamp:
            def run_scan(self, *a):  # type: ignore[no-untyped-def]
                starts.append(clock.now_ns())
                inner.run_scan(*a)

            def force_safe(self, *a):  # type: ignore[no-untyped-def]
                inner.force_safe(*a)

        self.cycle = Stamp()  # type: ignore[assignment]
        try:
            return super().run(max_scans, until_t_s, should_stop)
        finally:
            self.cycle = inner


class NaiveSleepExecutor(RecordingExecutor):
    """Baseline: do the scan, then time.sleep(period). No deadlines, so it drifts."""

    def run(self, max_scans=None, until_t_s=None, should_stop=None):  # type: ignore[no-untyped-def]
        self.starts = getattr(self, "starts", [])
        period = self.period_ns
        stats = self.stats
        origin = time.perf_counter_ns() - self.tick * period
        until_ns = None if until_t_s is None else round(until_t_s * 1e9)
        while not self._stop and (max_scans is None or stats.scans < max_scans):
            t_ns = self.tick * period
            if until_ns is not None and t_ns >= until_ns:
                break
            begin = time.perf_counter_ns()
            self.starts.append(begin)
            stats.lateness.add(max(0, begin - (origin + t_ns)))
            self.cycle.run_scan(stats.scans, t_ns, period, False)
            end = time.perf_counter_ns()
            stats.execution.add(end - begin)
            stats.scans += 1
            self.tick += 1
            if end > origin + self.tick * period:
                stats.overruns += 1
            time.sleep(period / 1e9)
        return stats


CLIENT = """
import sys, time, rtde_receive
receive = rtde_receive.RTDEReceiveInterface(sys.argv[1], 500.0)
packages, last, end = 0, 0.0, time.monotonic() + float(sys.argv[2])
while time.monotonic() < end:
    stamp = receive.getTimestamp()
    if stamp != last:
        packages, last = packages + 1, stamp
    receive.getSpeedScaling()
    time.sleep(0.002)
print(packages, int(receive.isConnected()))
receive.disconnect()
"""


PLANT_CLIENT = """
import asyncio, sys, time, urllib.request
import aiohttp
from asyncua import Client
from pymodbus.client import AsyncModbusTcpClient

host, duration = sys.argv[1], float(sys.argv[5])
hmi, opcua, modbus = (int(a) for a in sys.argv[2:5])
counts = {"ws": 0, "opcua": 0, "modbus": 0, "metrics": 0}

class Handler:
    def datachange_notification(self, node, value, data):
        counts["opcua"] += 1

async def websocket(end):
    async with aiohttp.ClientSession() as session, session.ws_connect(f"http://{host}:{hmi}/ws") as ws:
        while time.monotonic() < end:
            message = await ws.receive(timeout=2)
            if message.type != aiohttp.WSMsgType.TEXT:
                raise ConnectionError(f"websocket: {message.type.name} after {counts['ws']} frames")
            counts["ws"] += 1

async def scrape(end):
    while time.monotonic() < end:
        url = f"http://{host}:{hmi}/metrics"
        await asyncio.to_thread(lambda: urllib.request.urlopen(url, timeout=5).read())
        counts["metrics"] += 1
        await asyncio.sleep(1.0)

async def subscribe(end):
    async with Client(f"opc.tcp://{host}:{opcua}") as client:
        idx = await client.get_namespace_index("urn:plc-runtime:cell")
        outputs = await client.nodes.objects.get_child([f"{idx}:Cell", f"{idx}:Outputs"])
        subscription = await client.create_subscription(50, Handler())
        await subscription.subscribe_data_change(await outputs.get_children())
        await asyncio.sleep(max(0.0, end - time.monotonic()))

async def poll(end):
    client = AsyncModbusTcpClient(host, port=modbus, timeout=5)
    while not await client.connect() and time.monotonic() < end:
        await asyncio.sleep(0.5)
    while time.monotonic() < end:
        try:
            await client.read_input_registers(0, count=20)
            counts["modbus"] += 1
        except Exception:  # a reply lost on the loaded machine: reconnect and go on
            counts["modbus_errors"] = counts.get("modbus_errors", 0) + 1
            client.close()
            await client.connect()
        await asyncio.sleep(0.1)
    client.close()

async def main():
    end = time.monotonic() + duration
    tasks = (websocket(end), scrape(end), subscribe(end), poll(end))
    results = await asyncio.gather(*tasks, return_exceptions=True)
    errors = [repr(r) for r in results if isinstance(r, BaseException)]
    print(" ".join(f"{k}={v}" for k, v in counts.items()), *errors)

asyncio.run(main())
"""


def attach_plant_client(host: str, ports: tuple[int, int, int], duration_s: float) -> subprocess.Popen[str]:
    """A WebSocket viewer of the HMI, a /metrics scrape per second, an OPC UA subscription to every
    output (50 ms) and a Modbus poll at 10 Hz, in a process of their own."""
    return subprocess.Popen(
        [sys.executable, "-c", PLANT_CLIENT, host, *map(str, ports), str(duration_s)],
        stdout=subprocess.PIPE,
        text=True,
    )


def attach_client(host: str, duration_s: float) -> subprocess.Popen[str]:
    """ur_rtde in a process of its own: its constructor holds the GIL while it waits for data."""
    return subprocess.Popen(
        [sys.executable, "-c", CLIENT, host, str(duration_s)], stdout=subprocess.PIPE, text=True
    )


def bare_loop(duration_s: float) -> tuple[ScanStats, list[int]]:
    """The machine's floor: the same sleep-then-spin deadline loop with no work and no threads."""
    from plc_runtime.scan.clock import MonotonicClock

    clock = MonotonicClock()

    class Nothing:
        def run_scan(self, *a):  # type: ignore[no-untyped-def]
            pass

        def force_safe(self, *a):  # type: ignore[no-untyped-def]
            pass

    executor = RecordingExecutor(clock, Nothing(), 0.002, 1.0, 1000)  # type: ignore[arg-type]
    stats = executor.run(until_t_s=duration_s)
    return stats, executor.starts


PLANT_PORTS = (18080, 14840, 15020)  # HMI, OPC UA, Modbus on the benchmark's own host address


def measure(
    executor_class: type[ScanExecutor],
    duration_s: float,
    host: str,
    overrides: list[str],
    plant: bool = False,
) -> tuple[ScanStats, list[int], float]:
    cfg = load_cell(ROOT / "configs" / "cell_ur5e.yaml", [f"rtde.host={host}", *overrides])
    clients: list[subprocess.Popen[str]] = []
    hmi, opcua, modbus = PLANT_PORTS
    options = (
        PlantOptions(hmi=(host, hmi), opcua=f"opc.tcp://{host}:{opcua}", modbus=(host, modbus))
        if plant
        else None
    )

    started_s = time.monotonic()

    def on_serving(port: int) -> None:
        clients.append(attach_client(host, duration_s - 2.0))
        if plant:  # the scan's clock ran while the interfaces started: the clients stop before it ends
            remaining_s = duration_s - (time.monotonic() - started_s) - 3.0
            startup_s = time.monotonic() - started_s
            print(f"plant interfaces started in {startup_s:.1f} s; clients for {remaining_s:.1f} s")
            clients.append(attach_plant_client(host, PLANT_PORTS, remaining_s))

    daemon = Daemon(
        cfg,
        journal_path=str(ROOT / "out" / "bench_journal.jsonl"),
        duration_s=duration_s,
        out=io.StringIO(),
        executor_class=executor_class,
        plant=options,
    )
    result = daemon.run(install_signals=False, on_serving=on_serving)
    for extra in clients[1:]:
        print(f"plant clients: {extra.communicate(timeout=30)[0].strip()}")
    out, _ = clients[0].communicate(timeout=30)
    packages = int(out.split()[0]) if out.strip() else 0
    assert daemon.executor is not None
    return result.stats, getattr(daemon.executor, "starts", []), packages / (duration_s - 2.0)


def period_error_us(starts: list[int], period_ns: int) -> tuple[float, float]:
    if len(starts) < 3:
        return 0.0, 0.0
    error = np.abs(np.diff(np.array(starts[1:], dtype=np.int64)) - period_ns) / 1e3
    return float(np.percentile(error, 99)), float(error.max())


def row(name: str, stats: ScanStats, starts: list[int], rate: float) -> list[object]:
    """One line of the table: lateness, overruns, execution, period error, the client's rate."""
    s = stats.summary()
    return [
        name,
        stats.scans,
        s["lateness_p50_us"],
        s["lateness_p99_us"],
        s["lateness_p99_9_us"],
        s["lateness_max_us"],
        stats.overruns,
        s["execution_p50_us"],
        s["execution_p99_us"],
        *period_error_us(starts, 2_000_000),
        rate,
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--duration", type=float, default=60.0)
    parser.add_argument("--host", default="127.0.0.2")
    parser.add_argument(
        "--realtime-priority", type=int, default=0, help="also measure with SCHED_FIFO at this priority"
    )
    args, _ = parser.parse_known_args()
    rows = []
    stats, starts = bare_loop(min(args.duration, 30.0))
    rows.append(row("floor: bare deadline loop, no work, no threads", stats, starts, 0.0))
    variants: list[tuple[str, type[ScanExecutor], list[str]]] = [
        ("ScanExecutor (deadline, sleep+spin)", RecordingExecutor, []),
        ("ScanExecutor + HMI, metrics, OPC UA, Modbus, each with a client", RecordingExecutor, ["plant"]),
        ("naive time.sleep(period) loop", NaiveSleepExecutor, []),
    ]
    if args.realtime_priority:
        variants.insert(
            1,
            (
                f"ScanExecutor + SCHED_FIFO {args.realtime_priority}",
                RecordingExecutor,
                [f"scan.realtime_priority={args.realtime_priority}"],
            ),
        )
    for name, cls, overrides in variants:
        plant = "plant" in overrides
        overrides = [o for o in overrides if o != "plant"]
        stats, starts, rate = measure(cls, args.duration, args.host, overrides, plant=plant)
        rows.append(row(name, stats, starts, rate))
    print(f"machine: {machine()}")
    print(
        "2 ms scan, configs/cell_ur5e.yaml, one ur_rtde RTDEReceiveInterface at 500 Hz, "
        f"{args.duration:g} s each"
    )
    print(
        table(
            [
                "loop",
                "scans",
                "late p50 us",
                "late p99 us",
                "late p99.9 us",
                "late max us",
                "overruns",
                "exec p50 us",
                "exec p99 us",
                "period err p99 us",
                "period err max us",
                "client pkg/s",
            ],
            rows,
        )
    )
    ours, base = rows[1], rows[-1]
    if ours[3] > 0:
        print(
            f"lateness p99: naive loop / ScanExecutor = {base[3] / ours[3]:.0f}x "
            "(the naive loop drifts: its lateness grows without bound; histogram bins end at 200 ms)"
        )
    print(f"period error p99: naive loop / ScanExecutor = {base[9] / max(ours[9], 1e-9):.1f}x")


if __name__ == "__main__":
    main()
