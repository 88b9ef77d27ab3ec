"""Scan statistics: lateness and execution histograms (1 us bins), overruns, skips, trips.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

_BIN_NS = 1_000  # histograms in 1 us bins


HISTOGRAM_BINS = _BINS = 200_000  # up to 200 ms; longer values land in the last bin (max is kept exactly)


class Histogram:
    """Counts durations in 1 us bins; percentiles without keeping every sample."""

    def __init__(self, counts: npt.NDArray[np.int64] | None = None) -> None:
        # ``counts`` may live elsewhere (the scan process's shared memory, scan/shared.py)
        self.counts: npt.NDArray[np.int64] = np.zeros(_BINS, dtype=np.int64) if counts is None else counts
        self.count = 0
        self.max_ns = 0

    def add(self, value_ns: int) -> None:
        index = value_ns // _BIN_NS
        self.counts[index if index < _BINS else _BINS - 1] += 1
        self.count += 1
        if value_ns > self.max_ns:
            self.max_ns = value_ns

    def percentile_us(self, p: float) -> float:
        """The p-th percentile in microseconds, to the microsecond below (0 if empty)."""
        if self.count == 0:
            return 0.0
        rank = max(1, int(np.ceil(self.count * p / 100.0)))
        index = int(np.searchsorted(np.cumsum(self.counts), rank))
        return min(index * _BIN_NS, self.max_ns) / 1e3


@dataclass
class ScanStats:
    scans: int = 0
    overruns: int = 0
    skipped_periods: int = 0
    watchdog_trips: int = 0
    lateness: Histogram = field(default_factory=Histogram)
    execution: Histogram = field(default_factory=Histogram)

    def summary(self) -> dict[str, float]:
        return {
            "scans": self.scans,
            "overruns": self.overruns,
            "skipped_periods": self.skipped_periods,
            "watchdog_trips": self.watchdog_trips,
            "lateness_p50_us": self.lateness.percentile_us(50),
            "lateness_p99_us": self.lateness.percentile_us(99),
            "lateness_p99_9_us": self.lateness.percentile_us(99.9),
            "lateness_max_us": self.lateness.max_ns / 1e3,
            "execution_p50_us": self.execution.percentile_us(50),
            "execution_p99_us": self.execution.percentile_us(99),
            "execution_p99_9_us": self.execution.percentile_us(99.9),
            "execution_max_us": self.execution.max_ns / 1e3,
        }
