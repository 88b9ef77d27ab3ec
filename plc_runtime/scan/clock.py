"""The two clocks a scan can run on: the machine's monotonic clock and a virtual one.

Logic never reads a clock (docs/architecture.md); only the executor does, through this interface, so the
same scan runs in real time in the daemon and back to back under ``plc-runtime simulate``.
Times are integer nanoseconds so that a virtual run is exact and reproducible.
"""

from __future__ import annotations

import time
from typing import Protocol


class Clock(Protocol):
    def now_ns(self) -> int:
        """Current time in nanoseconds (an arbitrary but fixed origin)."""
        ...

    def sleep_until_ns(self, deadline_ns: int) -> None:
        """Return at, or as soon as possible after, ``deadline_ns``."""
        ...


class MonotonicClock:
    """CLOCK_MONOTONIC; sleeps to ``spin_ns`` before a deadline, then busy-waits the rest.

    ``time.sleep`` on Linux wakes up tens to hundreds of microseconds late; the final spin
    trades a little CPU for a release time that is late by microseconds instead.
    """

    def __init__(self, spin_ns: int = 300_000):
        self.spin_ns = spin_ns

    def now_ns(self) -> int:
        return time.perf_counter_ns()

    def sleep_until_ns(self, deadline_ns: int) -> None:
        remaining = deadline_ns - time.perf_counter_ns() - self.spin_ns
        if remaining > 0:
            time.sleep(remaining / 1e9)
        while time.perf_counter_ns() < deadline_ns:
            pass


class VirtualClock:
    """Time that moves only when told: sleeping jumps to the deadline, ``advance`` models work."""

    def __init__(self, start_ns: int = 0):
        self._now_ns = start_ns

    def now_ns(self) -> int:
        return self._now_ns

    def sleep_until_ns(self, deadline_ns: int) -> None:
        self._now_ns = max(self._now_ns, deadline_ns)

    def advance(self, duration_s: float) -> None:
        """Let ``duration_s`` of virtual time pass (an injected long scan, a modelled delay)."""
        self._now_ns += round(duration_s * 1e9)
