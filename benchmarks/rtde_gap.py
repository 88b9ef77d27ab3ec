"""The largest gap a ur_rtde receiver sees while the worst legal and the worst garbage client attack.

Daemon: ``plc-runtime run configs/cell_ur5e.yaml`` (2 ms scan, RTDE 500 Hz, the shipped budgets:
docs/rtde.md, "Limits"). Receiver: an unmodified ``ur_rtde`` ``RTDEReceiveInterface`` at 500 Hz
in a process of its own, polled every 0.2 ms; a gap is the wall-clock time between two new
timestamps, in RTDE periods (2 ms), and a step is the difference of two consecutive controller
timestamps (cycles the receiver never got). Attackers, at once, from another process:

- the worst legal client: output setups of 65 kB (6 500 names, the largest package) at 600 a
  second, reading its replies, reconnecting whenever it is closed;
- the worst garbage client: 60 kB packages of an unknown type as fast as TCP takes them,
  reconnecting whenever it is closed.

Same run, same time per phase: the baseline is the receiver alone; the control has the
attackers go for a second daemon on the same machine (what their CPU and loopback traffic cost
the receiver without the target daemon doing any of the work); then they attack the
receiver's daemon. In every phase a C loop sleeping to absolute 2 ms deadlines runs beside the
receiver (compiled here; skipped without a C compiler): its largest lateness is the machine's own
stall in that phase, which no process streams through. Target: no gap over 3 periods with the
attackers on.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import struct
import subprocess
import sys
import tempfile
import time
from collections.abc import Awaitable, Callable
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from benchmarks.common import machine, table  # noqa: E402
from benchmarks.scan_island import c_row, compile_loop  # noqa: E402
from plc_runtime.rtde import codec  # noqa: E402
from tests.conftest import free_loopback_host, wait_for_port  # noqa: E402

PERIOD_S = 0.002
HEAVY_NAMES = b",".join([b"timestamp"] * 6500)  # 64 999 bytes: with the frequency, the largest package
SETUPS_PER_S = 600


# -- the receiver's process -------------------------------------------------------------------------


def receive(host: str, seconds: float) -> dict[str, Any]:
    import rtde_receive

    receiver = rtde_receive.RTDEReceiveInterface(host, 500.0)
    try:
        stamp = receiver.getTimestamp()
        last_s = time.perf_counter()
        gaps: list[float] = []
        steps: list[float] = []
        end = last_s + seconds
        while (now := time.perf_counter()) < end:
            new = receiver.getTimestamp()
            if new != stamp:
                gaps.append(now - last_s)
                steps.append(new - stamp)
                stamp, last_s = new, now
            time.sleep(0.0002)
        connected = bool(receiver.isConnected())
    finally:
        receiver.disconnect()
    gaps.sort()
    return {
        "updates": len(gaps),
        "max_gap_s": gaps[-1] if gaps else float("inf"),
        "p99_gap_s": gaps[int(0.99 * (len(gaps) - 1))] if gaps else float("inf"),
        "over_3_periods": sum(g > 3 * PERIOD_S for g in gaps),
        "max_step_periods": round(max(steps) / PERIOD_S) if steps else 0,
        "connected": connected,
    }


# -- the attackers' process -------------------------------------------------------------------------


async def _drain(reader: asyncio.StreamReader) -> None:
    while await reader.read(65536):
        pass


async def reconnecting(
    host: str, end_s: float, stats: dict[str, int], send: Callable[[asyncio.StreamWriter], Awaitable[None]]
) -> None:
    """Connect, ``send`` until the server closes us (replies read meanwhile), reconnect, until ``end_s``."""
    loop = asyncio.get_running_loop()
    while loop.time() < end_s:
        try:
            reader, writer = await asyncio.open_connection(host, 30004)
        except OSError:
            await asyncio.sleep(0.05)
            continue
        stats["connections"] += 1
        draining = asyncio.create_task(_drain(reader))
        sending = asyncio.create_task(send(writer))
        await asyncio.wait(
            [draining, sending], timeout=max(0.0, end_s - loop.time()), return_when="FIRST_COMPLETED"
        )
        for task in (sending, draining):
            task.cancel()
        await asyncio.gather(sending, draining, return_exceptions=True)
        writer.transport.abort()
        stats["closed"] += 1


async def legal(host: str, end_s: float, stats: dict[str, int]) -> None:
    """65 kB output setups at 600 a second (paced every 10 ms), replies read; reconnect when closed."""
    setup = codec.frame(codec.SETUP_OUTPUTS, struct.pack(">d", 500.0) + HEAVY_NAMES)
    loop = asyncio.get_running_loop()

    async def send(writer: asyncio.StreamWriter) -> None:
        writer.write(codec.frame(codec.REQUEST_PROTOCOL_VERSION, b"\x00\x02"))
        next_s = loop.time()
        while True:
            writer.write(setup * (SETUPS_PER_S // 100))
            stats["setups"] += SETUPS_PER_S // 100
            await writer.drain()
            next_s += 0.01
            await asyncio.sleep(max(0.0, next_s - loop.time()))

    await reconnecting(host, end_s, stats, send)


async def garbage(host: str, end_s: float, stats: dict[str, int]) -> None:
    """60 kB packages of an unknown type as fast as TCP takes them; reconnect when closed."""
    junk = codec.frame(ord("X"), bytes(60000))

    async def send(writer: asyncio.StreamWriter) -> None:
        while True:
            writer.write(junk)
            stats["bytes"] += len(junk)
            await writer.drain()

    await reconnecting(host, end_s, stats, send)


async def attack(host: str, seconds: float) -> dict[str, Any]:
    end_s = asyncio.get_running_loop().time() + seconds
    stats: dict[str, dict[str, int]] = {
        "legal": {"connections": 0, "setups": 0, "closed": 0},
        "garbage": {"connections": 0, "bytes": 0, "closed": 0},
    }
    await asyncio.gather(legal(host, end_s, stats["legal"]), garbage(host, end_s, stats["garbage"]))
    return stats


# -- the parent -------------------------------------------------------------------------------------


def child(*args: str) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, __file__, *args], cwd=ROOT, stdout=subprocess.PIPE, text=True)


def result_of(proc: subprocess.Popen[str], timeout_s: float) -> Any:
    out, _ = proc.communicate(timeout=timeout_s)
    return json.loads(out.strip().splitlines()[-1])


def start_daemon(host: str, directory: Path) -> subprocess.Popen[bytes]:
    """``plc-runtime run configs/cell_ur5e.yaml`` on ``host``, its log and journal in ``directory``."""
    directory.mkdir()
    with (directory / "daemon.log").open("w") as log:
        return subprocess.Popen(
            [
                *(sys.executable, "-m", "plc_runtime.app.cli", "run"),
                *(str(ROOT / "configs" / "cell_ur5e.yaml"), "--set", f"rtde.host={host}"),
                *("--journal", str(directory / "journal.jsonl")),
            ],
            cwd=directory,
            stdout=subprocess.DEVNULL,
            stderr=log,
        )


class Floor:
    """The machine's own stalls during a phase: a C loop sleeping to absolute 2 ms deadlines beside
    the receiver (normal scheduling, as the receiver has); its largest wake-up lateness is how long
    the machine held up a process that does nothing else (none without a C compiler)."""

    def __init__(self, binary: Path | None, seconds: float):
        self.process = (
            subprocess.Popen([str(binary), f"{seconds:g}", "0"], stdout=subprocess.PIPE, text=True)
            if binary is not None
            else None
        )

    def max_late_ms(self) -> float | None:
        if self.process is None:
            return None
        out, _ = self.process.communicate(timeout=120)
        row = c_row("C loop", out)
        return row.late[3] / 1e3 if row.scans else None


def receive_while_attacked(
    host: str, target: str | None, seconds: float, binary: Path | None
) -> tuple[dict[str, Any], Any, float | None]:
    """The receiver on ``host`` while the attackers go for the daemon on ``target`` (None: no
    attacker), with the C loop beside it."""
    receiver = child("--receiver", host, str(seconds + 2 if target else seconds))
    floor = Floor(binary, seconds + 2 if target else seconds)
    if target is None:
        return result_of(receiver, seconds + 60), None, floor.max_late_ms()
    time.sleep(1.0)  # the receiver streams before the attack starts
    attackers = child("--attack", target, str(seconds))
    return result_of(receiver, seconds + 60), result_of(attackers, 60), floor.max_late_ms()


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--duration", type=float, default=20.0, help="seconds per phase (default 20)")
    parser.add_argument("--receiver", nargs=2, metavar=("HOST", "SECONDS"), help=argparse.SUPPRESS)
    parser.add_argument("--attack", nargs=2, metavar=("HOST", "SECONDS"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.receiver:
        print(json.dumps(receive(args.receiver[0], float(args.receiver[1]))), flush=True)
        return 0
    if args.attack:
        print(json.dumps(asyncio.run(attack(args.attack[0], float(args.attack[1])))), flush=True)
        return 0

    host, decoy = free_loopback_host(), free_loopback_host()
    load: list[float] = [os.getloadavg()[0]]
    with tempfile.TemporaryDirectory() as tmp:
        binary = compile_loop(Path(tmp))
        daemon = start_daemon(host, Path(tmp) / "target")
        other = start_daemon(decoy, Path(tmp) / "decoy")
        try:
            for address in (host, decoy):
                wait_for_port(address, 30004, 60.0)
            time.sleep(5.0)  # both daemons past their start-up
            baseline, _, floor_baseline = receive_while_attacked(host, None, args.duration, binary)
            load.append(os.getloadavg()[0])
            control, _, floor_control = receive_while_attacked(host, decoy, args.duration, binary)
            load.append(os.getloadavg()[0])
            attacked, attack_stats, floor_attacked = receive_while_attacked(host, host, args.duration, binary)
            load.append(os.getloadavg()[0])
        finally:
            for process in (daemon, other):
                process.terminate()
                process.wait(30)
        log_path = Path(tmp) / "target" / "daemon.log"
        lines = [json.loads(line) for line in log_path.read_text().splitlines() if line.startswith("{")]
        journal_path = Path(tmp) / "target" / "journal.jsonl"
        journal = [json.loads(line) for line in journal_path.read_text().splitlines()]
    summary = next((line for line in lines if line.get("event") == "rtde closed"), {})
    budget_refusals = [e for e in journal if e.get("event") == "refused" and e.get("lacked") == "budget"]

    print(f"machine: {machine()}")
    print(
        "load average (1 min) at start / after the baseline / after the control / after the attack: "
        + " / ".join(f"{v:.2f}" for v in load)
    )
    print(f"daemon configs/cell_ur5e.yaml (2 ms scan, RTDE 500 Hz), {args.duration:g} s per phase")
    rows = []
    phases = (
        ("baseline: receiver alone", baseline, floor_baseline),
        ("control: attackers on another daemon", control, floor_control),
        ("receiver, both attackers on its daemon", attacked, floor_attacked),
    )
    for name, r, floor_ms in phases:
        rows.append(
            [
                name,
                r["updates"],
                r["p99_gap_s"] * 1e3,
                r["max_gap_s"] * 1e3,
                r["max_gap_s"] / PERIOD_S,
                r["over_3_periods"],
                r["max_step_periods"],
                "yes" if r["connected"] else "NO",
                "-" if floor_ms is None else f"{floor_ms:.1f} ({floor_ms / 1e3 / PERIOD_S:.1f})",
            ]
        )
    print(
        table(
            [
                "ur_rtde receiver",
                "updates",
                "gap p99 (ms)",
                "gap max (ms)",
                "max / period",
                "gaps > 3 periods",
                "largest timestamp step (periods)",
                "connected at end",
                "C loop beside: max late, ms (periods)",
            ],
            rows,
        )
    )
    legal_stats, garbage_stats = attack_stats["legal"], attack_stats["garbage"]
    print(
        f"legal attacker: {legal_stats['setups']} setups of 65 kB written, {legal_stats['connections']} "
        f"connections, {legal_stats['closed']} closed; "
        f"garbage attacker: {garbage_stats['bytes'] / 1e6:.1f} MB "
        f"written, {garbage_stats['connections']} connections, {garbage_stats['closed']} closed"
    )
    print(
        f"daemon: throttled {summary.get('throttled', '?')} times, dropped {summary.get('dropped', {})}, "
        f"journaled budget refusals {len(budget_refusals)}"
    )
    worst = attacked["max_gap_s"] / PERIOD_S
    print(
        f"target: no gap over 3 periods under attack: {'met' if worst <= 3 else 'MISSED'} "
        f"({worst:.1f} periods)"
    )
    if floor_baseline is not None:
        # a gap the machine makes for a process that only sleeps is not the attack's: say which
        stalls = max(f for f in (floor_baseline, floor_control, floor_attacked) if f is not None)
        print(
            f"the machine's own stalls (the C loop's largest lateness in any phase): {stalls:.1f} ms "
            f"({stalls / 1e3 / PERIOD_S:.1f} periods); the attack's own cost, attacked against "
            f"control: {(attacked['max_gap_s'] - control['max_gap_s']) * 1e3:+.1f} ms"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
