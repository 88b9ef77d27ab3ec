"""A debugging aid for memory growth: tracemalloc in the daemon, the top growth dumped to a file.

Off unless ``PLC_RUNTIME_TRACEMALLOC=INTERVAL_S[:PATH]`` is set in the daemon's environment
(``benchmarks/soak.py --tracemalloc`` sets it): tracing starts at once, the first snapshot
after one interval is the baseline (start-up allocations excluded), and every interval after
that the allocation sites that grew most since the baseline are appended to PATH
(``memtrace.txt`` by default) with their tracebacks. Tracing slows every allocation (the
daemon's timing figures mean nothing meanwhile); docs/PERFORMANCE.md ("Memory") shows its use.
"""

from __future__ import annotations

import os
import threading
import time
import tracemalloc
from pathlib import Path
from typing import TextIO

ENV = "PLC_RUNTIME_TRACEMALLOC"
FRAMES = 8  # traceback depth recorded per allocation
TOP = 25  # growth sites written per dump


class MemTrace:
    """The tracing thread: a baseline snapshot, then a growth report every ``interval_s``."""

    def __init__(self, interval_s: float, path: Path):
        self.interval_s = interval_s
        self.path = path
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="memtrace", daemon=True)

    def start(self) -> None:
        tracemalloc.start(FRAMES)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(5.0)
        tracemalloc.stop()

    @staticmethod
    def _snapshot() -> tracemalloc.Snapshot:
        return tracemalloc.take_snapshot().filter_traces(
            [  # what tracing and these reports allocate themselves (linecache for the tracebacks)
                tracemalloc.Filter(False, tracemalloc.__file__),
                tracemalloc.Filter(False, __file__, all_frames=True),
            ]
        )

    def _run(self) -> None:
        started = time.monotonic()
        if self._stop.wait(self.interval_s):
            return
        baseline = self._snapshot()
        with self.path.open("a", encoding="utf-8") as out:
            out.write(f"# baseline at {time.monotonic() - started:.0f} s, pid {os.getpid()}\n")
            while not self._stop.wait(self.interval_s):
                self._dump(out, baseline, time.monotonic() - started)

    def _dump(self, out: TextIO, baseline: tracemalloc.Snapshot, elapsed_s: float) -> None:
        current, peak = tracemalloc.get_traced_memory()
        stats = self._snapshot().compare_to(baseline, "traceback")
        grown = sum(s.size_diff for s in stats)
        out.write(
            f"\n## {elapsed_s:.0f} s: traced {current / 1e6:.2f} MB (peak {peak / 1e6:.2f}), "
            f"{grown / 1e3:+.1f} kB since the baseline\n"
        )
        for stat in sorted(stats, key=lambda s: s.size_diff, reverse=True)[:TOP]:
            out.write(f"{stat.size_diff / 1e3:+9.1f} kB {stat.count_diff:+7d} blocks\n")
            for line in stat.traceback.format(limit=FRAMES, most_recent_first=True):
                out.write(f"    {line}\n")
        out.flush()


def interval_spec(env: str, default_path: str) -> tuple[float, Path] | None:
    """``INTERVAL_S[:PATH]`` from the variable ``env`` (None if unset); ValueError naming it if bad."""
    spec = os.environ.get(env, "").strip()
    if not spec:
        return None
    interval, _, path = spec.partition(":")
    try:
        interval_s = float(interval)
    except ValueError:
        raise ValueError(f"{env}={spec!r}: must be INTERVAL_S[:PATH], e.g. 60:{default_path}") from None
    if not interval_s > 0:
        raise ValueError(f"{env}={spec!r}: the interval must be > 0 s")
    return interval_s, Path(path or default_path)


def start_from_env() -> MemTrace | None:
    """Start tracing if ``PLC_RUNTIME_TRACEMALLOC`` asks for it (``INTERVAL_S[:PATH]``); else None."""
    spec = interval_spec(ENV, "memtrace.txt")
    if spec is None:
        return None
    trace = MemTrace(*spec)
    trace.start()
    return trace
