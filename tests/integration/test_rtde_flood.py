"""Thousands of malformed packets at the live daemon while a well-behaved client keeps receiving.

The stream must keep flowing (no gap over 250 ms here; the exact gap is a benchmark figure),
the flooder is throttled to ``rtde.max_packages_per_s`` (so its cost to the loop, and to the
scan that shares the GIL with it, is bounded), its bad values never reach the outputs, and
the log stays bounded. Whether the scan keeps every deadline is a timing figure of this
shared machine, not asserted here.
"""

from __future__ import annotations

import asyncio
import json
import math
import random
import struct
import time
from typing import Any

from plc_runtime.rtde import codec
from plc_runtime.rtde.client import RtdeClient
from tests.conftest import CONFIGS


def malformed_batch(rng: random.Random, size: int) -> bytes:
    """Framed packages that each get "ignore and log": every kind the reaction table lists."""
    choices = [
        codec.frame(ord("X"), b"junk"),
        codec.frame(ord("U"), struct.pack(">BId", 1, 1, 0.5) + b"\x00"),  # wrong length
        codec.frame(ord("U"), struct.pack(">BId", 7, 1, 0.5)),  # unknown recipe id
        codec.frame(ord("U"), struct.pack(">BId", 1, 1, math.nan)),  # NaN slider
        codec.frame(ord("U"), struct.pack(">BId", 1, 1, math.inf)),
        codec.frame(ord("U")),
        codec.frame(ord("V"), b"\x07"),
        codec.frame(ord("M"), b"\x05hello\x01x\x02"),
        codec.frame(ord("O"), b"\x00\x01"),
        codec.frame(ord("O"), struct.pack(">d", 500.0) + "tïmestamp,\u20ac".encode()),
    ]
    return b"".join(rng.choice(choices) for _ in range(size))


async def flood(host: str, duration_s: float) -> int:
    rng = random.Random(3)
    reader, writer = await asyncio.open_connection(host, 30004)
    writer.write(codec.frame(ord("V"), b"\x00\x02"))
    writer.write(codec.frame(ord("I"), b"speed_slider_mask,speed_slider_fraction"))
    replies = asyncio.create_task(reader.read(-1))  # the replies (V, O) are read, as a real client would
    sent = 0
    end = time.monotonic() + duration_s
    while time.monotonic() < end:
        writer.write(malformed_batch(rng, 100))
        await writer.drain()
        sent += 100
        if sent % 1000 == 0:  # and now and then a connection whose stream cannot be framed
            _, broken = await asyncio.open_connection(host, 30004)
            broken.write(b"\x00\x01V" + bytes(50))
            await broken.drain()
            broken.close()
            sent += 1
        await asyncio.sleep(0.01)
    writer.close()
    await replies
    return sent


async def receive_during_flood(host: str, duration_s: float) -> tuple[float, int, list[dict[str, Any]], int]:
    good = RtdeClient(host)
    await good.connect()
    await good.negotiate()
    await good.setup_outputs(
        ["timestamp", "safety_mode", "output_int_register_39", "target_speed_fraction"], 500.0
    )
    await good.start()
    await good.receive()
    flooding = asyncio.create_task(flood(host, duration_s))
    longest_gap_s, last, seen = 0.0, time.monotonic(), []
    while not flooding.done():
        seen.append(await good.receive(1.0))
        now = time.monotonic()
        longest_gap_s, last = max(longest_gap_s, now - last), now
    sent = await flooding
    await good.close()
    return longest_gap_s, sent, seen, good.packages_received


def test_a_flood_of_malformed_packets_never_interrupts_a_good_client(daemon_factory: Any) -> None:
    daemon = daemon_factory(str(CONFIGS / "cell_ur5e.yaml"))
    longest_gap_s, sent, seen, received = asyncio.run(receive_during_flood(daemon.host, 2.5))
    assert sent >= 2000
    assert longest_gap_s < 0.25, f"longest gap {longest_gap_s * 1e3:.0f} ms"
    assert received > 200
    assert {values["target_speed_fraction"] for values in seen} == {1.0}  # NaN / inf never reached it
    code, _, err = daemon.stop()
    assert code == 0
    assert len(err.splitlines()) < 400  # notices are rate-limited, not one line per bad package
    assert "notices suppressed" in err
    (summary,) = [json.loads(line) for line in err.splitlines() if '"rtde closed"' in line]
    assert summary["throttled"] >= 1  # the flooder was read more slowly, not dropped
    handled = sum(summary["notices"].values())
    # two of the ten kinds are setups (O): rtde.max_setups_per_s (50) throttles the flooder to
    # about 250 packages a second, below max_packages_per_s; either way its work is bounded
    assert 400 <= handled <= 2000 * 4
