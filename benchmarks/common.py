"""Shared helpers for the benchmark scripts: machine description and table printing."""

from __future__ import annotations

import contextlib
import os
import platform
import sys
from collections.abc import Sequence
from pathlib import Path


def machine() -> str:
    cpu = "unknown CPU"
    try:
        with open("/proc/cpuinfo", encoding="ascii", errors="replace") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return (
        f"{cpu}, {os.cpu_count()} cores, {platform.system()} {platform.release()}, "
        f"Python {sys.version.split()[0]}"
    )


def table(headers: Sequence[str], rows: Sequence[Sequence[object]]) -> str:
    cells = [[str(h) for h in headers]] + [[_fmt(c) for c in row] for row in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(headers))]
    lines = ["| " + " | ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)) + " |" for r in cells]
    lines.insert(1, "|" + "|".join("-" * (w + 2) for w in widths) + "|")
    return "\n".join(lines)


def _fmt(value: object) -> str:
    if isinstance(value, float):
        return f"{value:.1f}" if abs(value) >= 10 else f"{value:.2f}"
    return str(value)


def steal_ms() -> dict[str, float]:
    """Per CPU, the time the hypervisor has run something else on this VM's vCPU since boot (the
    ``steal`` column of /proc/stat), in ms; empty where the kernel does not report it."""
    ticks_per_s = os.sysconf("SC_CLK_TCK")
    stolen = {}
    with contextlib.suppress(OSError):
        for line in Path("/proc/stat").read_text().splitlines():
            fields = line.split()
            if fields and fields[0].startswith("cpu") and fields[0] != "cpu" and len(fields) > 8:
                stolen[fields[0]] = int(fields[8]) * 1e3 / ticks_per_s
    return stolen


def steal_line(start: dict[str, float], end: dict[str, float]) -> str:
    """The time stolen from each vCPU between two ``steal_ms`` readings, one line."""
    if not start or not end:
        return "host steal time: not reported by this kernel"
    return "host steal time during the run: " + ", ".join(
        f"{cpu} {end[cpu] - start[cpu]:.0f} ms" for cpu in sorted(start) if cpu in end
    )


def load_line(start: Sequence[float], end: Sequence[float]) -> str:
    """The 1/5/15-minute load averages at a run's start and end (``os.getloadavg()``), one line."""
    return (
        "load average (1/5/15 min) at start "
        + " / ".join(f"{v:.2f}" for v in start)
        + ", at end "
        + " / ".join(f"{v:.2f}" for v in end)
    )
