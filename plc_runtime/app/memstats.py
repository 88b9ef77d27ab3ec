"""A debugging aid for memory growth that tracemalloc cannot see: the collector's generations, live
objects by type, pymalloc's arenas and size classes and glibc's heap, sampled in the daemon over time.

Off unless ``PLC_RUNTIME_MEMSTATS=INTERVAL_S[:PATH]`` is set in the daemon's environment
(``benchmarks/soak.py --memstats`` sets it). Every interval one block is appended to PATH
(``memstats.txt`` by default): the resident set, the collector's counts and collections per
generation, the objects the collector tracks per generation, pymalloc's arenas and bytes in use
(``sys._debugmallocstats``) and its blocks in use per size class since the first block (freed
objects parked in CPython's free lists show there, and neither in tracemalloc nor among the
collector's objects), glibc's ``mallinfo2`` (heap bytes in use and free), and the types whose
live count grew most since the first block. With ``PLC_RUNTIME_MEMSTATS_WALK`` set it also walks
every object (the frozen ones too) for the containers whose length grew and who holds them.
Counting objects holds the interpreter lock for milliseconds, the walk for much longer (the RTDE
stream sees it; the scan process does not): a debugging aid only. docs/PERFORMANCE.md
("Memory: soak") shows its use.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import gc
import os
import re
import sys
import tempfile
import threading
import time
from collections import Counter, deque
from pathlib import Path
from typing import TextIO

from plc_runtime.app.memtrace import interval_spec

ENV = "PLC_RUNTIME_MEMSTATS"
WALK_ENV = "PLC_RUNTIME_MEMSTATS_WALK"  # set (to anything): also the containers that grew, and who holds them
TOP = 15  # types written per block

# pymalloc's figures worth a line, as sys._debugmallocstats() names them
_PYMALLOC = (
    "# arenas allocated total",
    "# arenas reclaimed",
    "# arenas highwater mark",
    "# arenas allocated current",
    "# bytes in allocated blocks",
    "# bytes in available blocks",
    "# bytes in unused pools",
    "bytes in allocated blocks",
)


class _Mallinfo2(ctypes.Structure):
    _fields_ = [
        (name, ctypes.c_size_t)
        for name in ("arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks", "fsmblks", "uordblks")
    ] + [(name, ctypes.c_size_t) for name in ("fordblks", "keepcost")]


def _libc() -> ctypes.CDLL | None:
    name = ctypes.util.find_library("c")
    try:
        return ctypes.CDLL(name) if name else None
    except OSError:
        return None


def status_kb(field: str, pid: int | str = "self") -> int:
    """The kB figure ``field`` (``VmRSS``, ``RssShmem``, ...) of /proc/PID/status."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith(f"{field}:"):
            return int(line.split()[1])
    raise RuntimeError(f"no {field} for pid {pid}")


def rss_kb(pid: int | str = "self") -> int:
    """The resident set of process ``pid`` (``VmRSS``), in kB."""
    return status_kb("VmRSS", pid)


def malloc_stats_text() -> str:
    """What ``sys._debugmallocstats`` prints (to fd 2: caught in a file)."""
    with tempfile.TemporaryFile(mode="w+") as caught:
        sys.stderr.flush()
        saved = os.dup(2)
        try:
            os.dup2(caught.fileno(), 2)
            sys._debugmallocstats()
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        caught.seek(0)
        return caught.read()


def pymalloc_figures(text: str) -> dict[str, int]:
    """The arena and block totals of ``sys._debugmallocstats``."""
    figures: dict[str, int] = {}
    for key in _PYMALLOC:
        match = re.search(rf"^{re.escape(key)}\s*=\s*([\d,]+)", text, re.MULTILINE)
        if match is not None and key not in figures:
            figures[key] = int(match.group(1).replace(",", ""))
    return figures


def blocks_by_size(text: str) -> dict[int, int]:
    """pymalloc's blocks in use per size class (bytes per block: count)."""
    return {
        int(size): int(used)
        for size, used in re.findall(r"^\s+\d+\s+(\d+)\s+\d+\s+(\d+)\s+\d+\s*$", text, re.MULTILINE)
    }


def type_counts(generation: int | None = None) -> Counter[str]:
    objects = gc.get_objects() if generation is None else gc.get_objects(generation)
    counts = Counter(f"{type(o).__module__}.{type(o).__qualname__}" for o in objects)
    del objects
    return counts


def _every_tracked_object() -> list[object]:
    """What the collector tracks, the frozen generation included (thawed and frozen again around it)."""
    frozen = gc.get_freeze_count()
    if frozen:
        gc.unfreeze()
    try:
        return gc.get_objects()
    finally:
        if frozen:
            gc.freeze()


_SIZED = (list, dict, set, frozenset, deque, bytearray, bytes, str, tuple)


def container_sizes() -> dict[int, tuple[str, int]]:
    """Every sized container reachable in one step from an object the collector tracks, frozen ones
    included (a container untracked by the collector, e.g. a dict of floats, is found through its
    owner), by id: (type, len)."""
    tracked = _every_tracked_object()
    sizes: dict[int, tuple[str, int]] = {}
    for obj in tracked:
        for item in (obj, *gc.get_referents(obj)):
            if isinstance(item, _SIZED) and id(item) not in sizes:
                sizes[id(item)] = (type(item).__qualname__, len(item))
    del tracked
    return sizes


def owner(target_id: int) -> str:
    """Who holds the object with id ``target_id`` (a type and, for an attribute, its name)."""
    tracked = _every_tracked_object()
    found = []
    for obj in tracked:
        if any(id(r) == target_id for r in gc.get_referents(obj)):
            if isinstance(obj, dict):
                keys = [k for k, v in obj.items() if id(v) == target_id]
                found.append(f"dict key {keys[:1]!r}")
            else:
                found.append(f"{type(obj).__module__}.{type(obj).__qualname__}")
            if len(found) >= 3:
                break
    del tracked
    return ", ".join(found) or "?"


class MemStats:
    """The sampling thread: one block of figures every ``interval_s``, growth against the first."""

    def __init__(self, interval_s: float, path: Path, walk: bool = False):
        self.interval_s = interval_s
        self.path = path
        self.walk = walk
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="memstats", daemon=True)
        self._libc = _libc()
        self._mallinfo2 = getattr(self._libc, "mallinfo2", None) if self._libc is not None else None
        if self._mallinfo2 is not None:
            self._mallinfo2.restype = _Mallinfo2

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(5.0)

    def _run(self) -> None:
        started = time.monotonic()
        baseline: Counter[str] | None = None
        sizes: dict[int, tuple[str, int]] | None = None
        self._blocks: dict[int, int] | None = None
        with self.path.open("a", encoding="utf-8") as out:
            out.write(f"# memstats of pid {os.getpid()}, every {self.interval_s:g} s\n")
            while not self._stop.wait(self.interval_s):
                baseline = self._block(out, time.monotonic() - started, baseline)
                if self.walk:
                    sizes = self._containers(out, sizes)

    def _containers(
        self, out: TextIO, baseline: dict[int, tuple[str, int]] | None
    ) -> dict[int, tuple[str, int]]:
        """The containers whose length grew most since the first block (the same object: id and type)."""
        sizes = container_sizes()
        if baseline is None:
            return sizes
        grown = sorted(
            (
                (size - baseline[key][1], key, kind, size)
                for key, (kind, size) in sizes.items()
                if key in baseline and baseline[key][0] == kind and size > baseline[key][1]
            ),
            reverse=True,
        )
        for diff, key, kind, size in grown[:5]:
            out.write(f"  container {kind} len {size} ({diff:+d}), held by {owner(key)}\n")
        out.flush()
        return baseline

    def _block(self, out: TextIO, elapsed_s: float, baseline: Counter[str] | None) -> Counter[str]:
        counts = type_counts()
        lines = [f"\n## {elapsed_s:.0f} s: VmRSS {rss_kb()} kB"]
        stats = gc.get_stats()
        lines.append(
            f"gc counts {gc.get_count()}, frozen {gc.get_freeze_count()}, collections "
            + ", ".join(f"gen{g} {s['collections']} ({s['collected']} freed)" for g, s in enumerate(stats))
        )
        lines.append(
            "tracked objects per generation "
            + ", ".join(str(len(gc.get_objects(g))) for g in range(3))
            + f" (all {sum(counts.values())})"
        )
        text = malloc_stats_text()
        figures = pymalloc_figures(text)
        lines.append("pymalloc " + ", ".join(f"{k.lstrip('# ')} {v}" for k, v in figures.items()))
        blocks = blocks_by_size(text)
        if self._blocks is None:
            self._blocks = blocks
        else:
            first = self._blocks
            lines.append(
                "pymalloc blocks in use since the first block, by size class: "
                + ", ".join(
                    f"{size} B {blocks.get(size, 0) - first.get(size, 0):+d}"
                    for size in sorted(blocks | first)
                    if blocks.get(size, 0) != first.get(size, 0)
                )
            )
        if self._mallinfo2 is not None:
            info = self._mallinfo2()
            lines.append(
                f"glibc malloc: arena {info.arena} B, in use {info.uordblks} B, free {info.fordblks} B, "
                f"mmapped {info.hblkhd} B in {info.hblks}, top releasable {info.keepcost} B"
            )
        if baseline is not None:
            grown = sorted(((counts[k] - baseline[k], k) for k in counts | baseline), reverse=True)
            lines += [f"{diff:+8d} {name} (now {counts[name]})" for diff, name in grown[:TOP] if diff]
        out.write("\n".join(lines) + "\n")
        out.flush()
        return baseline if baseline is not None else counts


def start_from_env() -> MemStats | None:
    """Start sampling if ``PLC_RUNTIME_MEMSTATS`` asks for it (``INTERVAL_S[:PATH]``); else None."""
    spec = interval_spec(ENV, "memstats.txt")
    if spec is None:
        return None
    stats = MemStats(*spec, walk=bool(os.environ.get(WALK_ENV)))
    stats.start()
    return stats
