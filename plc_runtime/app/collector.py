"""The daemon's full collection every few seconds, which empties CPython's free lists.

The daemon reads the scan's images by unpickling them (app/scan_process.py): the image pair once a
second for the status line (more often for the HMI and the metrics), the output image at the RTDE
rate while clients stream. Unpickling a dataclass calls ``dataclasses.fields``, which builds its
tuple from a generator: the tuple is taken at one length and resized to the number of fields, so
at every call one tuple leaves the free list of one length and is freed into another's. CPython
keeps up to 2000 freed tuples per length (3.11) and empties its free lists only in a full
collection, which the daemon, its start-up objects frozen (``gc.freeze``), never otherwise runs:
so its resident set grew about 0.06 MB/min for half an hour and more before levelling off
(docs/PERFORMANCE.md, "Memory: soak"). A full collection every ``FULL_COLLECTION_EVERY_S`` keeps
those lists short; with everything built at start-up frozen it visits only the few hundred
objects made since, well under a millisecond on the RTDE loop.
"""

from __future__ import annotations

import asyncio
import gc
import time
from dataclasses import dataclass

FULL_COLLECTION_EVERY_S = 10.0


@dataclass
class CollectorStats:
    collections: int = 0
    max_pause_ns: int = 0


async def collect_every(stats: CollectorStats, interval_s: float = FULL_COLLECTION_EVERY_S) -> None:
    """Run a full collection every ``interval_s`` on the running loop, until cancelled."""
    while True:
        await asyncio.sleep(interval_s)
        started = time.perf_counter_ns()
        gc.collect()
        stats.max_pause_ns = max(stats.max_pause_ns, time.perf_counter_ns() - started)
        stats.collections += 1
