"""RTDE server under load: 8 clients at 500 Hz on configs/cell_ur5e.yaml (the daemon, a child process).

Each client streams ur_rtde's 58-variable default recipe at 500 Hz from a separate client
process that timestamps every package on arrival. Prints per client the packages, the largest
inter-package gap (target: never over 3 periods) and the skipped cycles; the daemon's CPU per
client (against the same daemon with no client, measured first in the same run); and the
latency from a speed-slider write to the first data package showing it in
``target_speed_fraction`` (target p99 <= 1 RTDE period + 1 ms), against a loopback TCP round
trip measured in the same client process.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import socket
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from benchmarks.common import machine, table  # noqa: E402
from benchmarks.rtde_codec import DEFAULT_RECIPE  # noqa: E402
from plc_runtime.rtde import codec, variables  # noqa: E402
from tests.conftest import free_loopback_host  # noqa: E402

PERIOD_S = 0.002
TICKS = os.sysconf("SC_CLK_TCK")


def cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICKS


# -- the client process ------------------------------------------------------------------------


class Stream(asyncio.Protocol):
    """One RTDE connection that records the arrival time and timestamp of every data package."""

    def __init__(self, recipe: codec.Recipe, slider_offset: int):
        self.framer = codec.Framer()
        self.recipe = recipe
        self.slider_offset = slider_offset
        self.arrivals: list[float] = []
        self.stamps: list[float] = []
        self.replies: asyncio.Queue[tuple[int, bytes]] = asyncio.Queue()
        self.waiting_for: float | None = None
        self.seen: asyncio.Event = asyncio.Event()
        self.transport: asyncio.Transport | None = None

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        assert isinstance(transport, asyncio.Transport)
        self.transport = transport

    def data_received(self, data: bytes) -> None:
        now = time.perf_counter()
        for kind, payload in self.framer.feed(data):
            if kind != codec.DATA_PACKAGE:
                self.replies.put_nowait((kind, payload))
                continue
            self.arrivals.append(now)
            self.stamps.append(struct.unpack_from(">d", payload, 1)[0])
            waiting = self.waiting_for
            if waiting is not None and struct.unpack_from(">d", payload, self.slider_offset)[0] == waiting:
                self.waiting_for = None
                self.seen.set()

    async def request(self, kind: int, payload: bytes = b"") -> bytes:
        assert self.transport is not None
        self.transport.write(codec.frame(kind, payload))
        while True:
            got, reply = await self.replies.get()
            if got == kind:
                return reply


async def loopback_round_trips(count: int) -> list[float]:
    """The baseline: a 20-byte ping-pong over loopback TCP in this process, one at a time."""
    done = asyncio.Event()

    async def echo(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        while data := await reader.read(64):
            writer.write(data)
        writer.close()
        done.set()

    server = await asyncio.start_server(echo, "127.0.0.1", 0)
    reader, writer = await asyncio.open_connection("127.0.0.1", server.sockets[0].getsockname()[1])
    times = []
    for _ in range(count):
        start = time.perf_counter()
        writer.write(b"x" * 20)
        await reader.readexactly(20)
        times.append(time.perf_counter() - start)
        await asyncio.sleep(0.005)
    writer.close()
    await done.wait()
    server.close()
    return times


async def run_clients(host: str, duration_s: float, count: int) -> dict[str, Any]:
    loop = asyncio.get_running_loop()
    types = [variables.output_type(n) or "" for n in DEFAULT_RECIPE]
    recipe = codec.Recipe.of(DEFAULT_RECIPE, types)
    index = DEFAULT_RECIPE.index("target_speed_fraction")
    slider_offset = 1 + struct.calcsize(">" + "".join(variables.TYPE_FORMATS[t] for t in types[:index]))
    streams = []
    for _ in range(count):
        _, stream = await loop.create_connection(lambda: Stream(recipe, slider_offset), host, 30004)
        await stream.request(codec.REQUEST_PROTOCOL_VERSION, b"\x00\x02")
        await stream.request(
            codec.SETUP_OUTPUTS, struct.pack(">d", 500.0) + ",".join(DEFAULT_RECIPE).encode()
        )
        streams.append(stream)
    probe = streams[0]
    reply = await probe.request(codec.SETUP_INPUTS, b"speed_slider_mask,speed_slider_fraction")
    assert reply[0] == 1, reply
    for stream in streams:
        await stream.request(codec.START)
    await asyncio.sleep(1.0)  # warm-up, not measured
    for stream in streams:
        stream.arrivals.clear()
        stream.stamps.clear()
    print("ready", flush=True)
    cpu_start = time.process_time()
    latencies: list[float] = []
    end = time.monotonic() + duration_s
    value = 0.5
    while time.monotonic() < end:
        value = 0.5 if value != 0.5 else 0.25
        probe.waiting_for = value
        probe.seen.clear()
        assert probe.transport is not None
        start = time.perf_counter()
        probe.transport.write(codec.frame(codec.DATA_PACKAGE, struct.pack(">BId", 1, 1, value)))
        await asyncio.wait_for(probe.seen.wait(), 2.0)
        latencies.append(time.perf_counter() - start)
        await asyncio.sleep(0.047)  # ~20 writes a second, at varying phases of the cycle
    client_cpu_s = time.process_time() - cpu_start
    results = []
    for stream in streams:
        gaps = np.diff(stream.arrivals)
        steps = np.round(np.diff(stream.stamps) / PERIOD_S)
        results.append(
            {
                "packages": len(stream.arrivals),
                "max_gap_s": float(gaps.max()),
                "p99_gap_s": float(np.percentile(gaps, 99)),
                "skipped_cycles": int((steps - 1).clip(min=0).sum()),
                "bursts": int((steps < 1).sum()),
            }
        )
        assert stream.transport is not None
        stream.transport.close()
    rtt = await loopback_round_trips(400)
    return {"clients": results, "latency_s": latencies, "rtt_s": rtt, "client_cpu_s": client_cpu_s}


# -- the parent ----------------------------------------------------------------------------------


def percentiles(values: list[float]) -> tuple[float, float, float]:
    array = np.array(values) * 1e3
    return float(np.percentile(array, 50)), float(np.percentile(array, 99)), float(array.max())


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--duration", type=float, default=60.0, help="seconds per phase (default 60)")
    parser.add_argument("--clients", type=int, default=8, help="receive clients (default 8)")
    parser.add_argument("--client-process", nargs=2, metavar=("HOST", "DURATION"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.client_process:
        host, duration = args.client_process
        print(json.dumps(asyncio.run(run_clients(host, float(duration), args.clients))), flush=True)
        return 0

    host = free_loopback_host()
    with tempfile.TemporaryDirectory() as tmp:
        daemon = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "plc_runtime.app.cli",
                "run",
                str(ROOT / "configs" / "cell_ur5e.yaml"),
                "--set",
                f"rtde.host={host}",
                "--journal",
                str(Path(tmp) / "journal.jsonl"),
            ],
            cwd=ROOT,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        try:
            deadline = time.monotonic() + 20
            while socket.socket().connect_ex((host, 30004)) != 0:
                if time.monotonic() > deadline:
                    raise RuntimeError("the daemon did not start")
                time.sleep(0.1)
            time.sleep(1.0)
            idle_start = cpu_s(daemon.pid)
            time.sleep(args.duration)
            idle_cpu = (cpu_s(daemon.pid) - idle_start) / args.duration
            clients = subprocess.Popen(
                [
                    sys.executable,
                    __file__,
                    "--clients",
                    str(args.clients),
                    "--client-process",
                    host,
                    str(args.duration),
                ],
                cwd=ROOT,
                stdout=subprocess.PIPE,
                text=True,
            )
            assert clients.stdout is not None
            assert clients.stdout.readline().strip() == "ready"
            loaded_start, wall_start = cpu_s(daemon.pid), time.monotonic()
            output = clients.stdout.readline()
            loaded_cpu = (cpu_s(daemon.pid) - loaded_start) / (time.monotonic() - wall_start)
            clients.wait(60)
            result = json.loads(output)
        finally:
            daemon.terminate()
            daemon.wait(20)

    print(f"machine: {machine()}")
    print(
        f"daemon configs/cell_ur5e.yaml (2 ms scan, RTDE 500 Hz), {args.clients} clients, "
        f"{args.duration:g} s per phase"
    )
    rows = []
    for i, c in enumerate(result["clients"]):
        rows.append(
            [
                f"client {i + 1}",
                c["packages"],
                round(c["packages"] / args.duration, 1),
                c["p99_gap_s"] * 1e3,
                c["max_gap_s"] * 1e3,
                c["max_gap_s"] / PERIOD_S,
                c["skipped_cycles"],
                c["bursts"],
            ]
        )
    print(
        table(
            [
                "stream",
                "packages",
                "rate (Hz)",
                "gap p99 (ms)",
                "gap max (ms)",
                "max / period",
                "skipped cycles",
                "bursts",
            ],
            rows,
        )
    )
    worst = max(c["max_gap_s"] for c in result["clients"]) / PERIOD_S
    print(
        f"target: largest gap never over 3 periods: {'met' if worst <= 3 else 'MISSED'} ({worst:.1f} periods)"
    )
    per_client = (loaded_cpu - idle_cpu) / args.clients
    print(
        table(
            ["daemon CPU", "% of one core"],
            [
                ["baseline: no client", idle_cpu * 100],
                [f"{args.clients} clients", loaded_cpu * 100],
                ["per client (difference / clients)", per_client * 100],
            ],
        )
    )
    lat, rtt = percentiles(result["latency_s"]), percentiles(result["rtt_s"])
    print(
        table(
            ["latency", "samples", "p50 (ms)", "p99 (ms)", "max (ms)"],
            [
                ["baseline: loopback TCP round trip", len(result["rtt_s"]), *rtt],
                ["slider write -> target_speed_fraction", len(result["latency_s"]), *lat],
            ],
        )
    )
    print(
        f"slider p99 / loopback RTT p99: {lat[1] / rtt[1]:.1f}x; target p99 <= {PERIOD_S * 1e3 + 1:g} ms: "
        f"{'met' if lat[1] <= PERIOD_S * 1e3 + 1 else 'MISSED'}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
