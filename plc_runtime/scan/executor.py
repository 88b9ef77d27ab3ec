"""The ScanExecutor: one scan per period against absolute deadlines, with watchdog and statistics.

Words (docs/architecture.md): *lateness* is how late a scan starts after its release time; an *overrun*
is a scan that has not finished when the next one is due. Missed periods are skipped, never
run in a burst, and counted. The watchdog, as in CODESYS, has a time and a sensitivity: a scan
executing longer than ``watchdog_s``, or ``watchdog_sensitivity`` overruns in a row, forces
the safe state at once and tells the program, which latches the fault until a Reset edge.

The executor owns time only: what a scan does is the ``ScanCycle``'s business.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

from plc_runtime.scan.clock import Clock
from plc_runtime.scan.stats import ScanStats


class ScanCycle(Protocol):
    def run_scan(self, scan: int, t_ns: int, dt_ns: int, watchdog_tripped: bool) -> None:
        """Freeze inputs, run the program, publish outputs."""
        ...

    def force_safe(self, scan: int, t_ns: int, cause: str) -> None:
        """Publish the safe state now, without running the program."""
        ...


class ScanExecutor:
    """Runs ``cycle`` every ``period_s`` on ``clock`` until told to stop."""

    def __init__(
        self,
        clock: Clock,
        cycle: ScanCycle,
        period_s: float,
        watchdog_s: float,
        watchdog_sensitivity: int,
    ):
        self.clock = clock
        self.cycle = cycle
        self.period_ns = round(period_s * 1e9)
        self.watchdog_ns = round(watchdog_s * 1e9)
        self.watchdog_sensitivity = watchdog_sensitivity
        self.stats = ScanStats()
        self._stop = False
        self.tick = 0  # periods since start; t = tick * period
        self._watchdog_pending = False  # the next scan must be told the watchdog tripped
        self._consecutive_overruns = 0

    def stop(self) -> None:
        """Ask the loop to end after the current scan (safe from a signal handler)."""
        self._stop = True

    def run(
        self,
        max_scans: int | None = None,
        until_t_s: float | None = None,
        should_stop: Callable[[], bool] | None = None,
    ) -> ScanStats:
        period = self.period_ns
        until_ns = None if until_t_s is None else round(until_t_s * 1e9)
        origin = self.clock.now_ns()
        release = origin + self.tick * period
        last_tick = self.tick - 1
        stats = self.stats
        while not self._stop:
            if max_scans is not None and stats.scans >= max_scans:
                break
            t_ns = self.tick * period
            if until_ns is not None and t_ns >= until_ns:
                break
            if should_stop is not None and should_stop():
                break
            self.clock.sleep_until_ns(release)
            begin = self.clock.now_ns()
            stats.lateness.add(begin - release)
            dt_ns = (self.tick - last_tick) * period
            self.cycle.run_scan(stats.scans, t_ns, dt_ns, self._watchdog_pending)
            self._watchdog_pending = False
            end = self.clock.now_ns()
            execution = end - begin
            stats.execution.add(execution)
            stats.scans += 1
            last_tick = self.tick
            self.tick += 1
            release += period
            cause = ""
            if end > release:
                stats.overruns += 1
                self._consecutive_overruns += 1
                missed = (end - release) // period + 1
                stats.skipped_periods += missed
                self.tick += missed
                release += missed * period
                if self._consecutive_overruns >= self.watchdog_sensitivity:
                    cause = "watchdog_overruns"
            else:
                self._consecutive_overruns = 0
            if execution > self.watchdog_ns:
                cause = "watchdog_time"
            if cause:
                stats.watchdog_trips += 1
                self._consecutive_overruns = 0
                self.cycle.force_safe(stats.scans - 1, last_tick * period, cause)
                self._watchdog_pending = True
        return stats
