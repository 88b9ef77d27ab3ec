"""Scan statistics: lateness and execution histograms (1 us bins), overruns, skips, trips."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

_BIN_NS = 1_000  # histograms in 1 us bins


HISTOGRAM_BINS = _BINS = 200_000  # up to 200 ms; longer values land in the last bin (max is kept exactly)
_BLOCK = 1_024  # bins summed together by a percentile's first pass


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
        return self.percentiles_us((p,))[0]

    def percentiles_us(self, ps: Sequence[float]) -> list[float]:
        """Several percentiles from one pass over the bins up to the maximum's (the status line,
        the metrics and the summary read them while the scan runs: a few bins, not 200 000).

        The bins are summed in blocks first and only the block holding a rank is summed bin by bin,
        so the temporaries stay a few kB whatever the maximum (a cumulative sum up to a 50 ms
        maximum would be a 400 kB array, and the allocator keeps its high-water mark)."""
        count, max_ns = self.count, self.max_ns
        if count == 0:
            return [0.0 for _ in ps]
        used = self.counts[: min(max_ns // _BIN_NS, _BINS - 1) + 1]
        blocks = np.cumsum(np.add.reduceat(used, np.arange(0, used.size, _BLOCK)))
        values = []
        for p in ps:
            rank = max(1, int(np.ceil(count * p / 100.0)))
            block = min(int(np.searchsorted(blocks, rank)), blocks.size - 1)
            before = int(blocks[block - 1]) if block > 0 else 0
            within = np.cumsum(used[block * _BLOCK : (block + 1) * _BLOCK])
            index = block * _BLOCK + int(np.searchsorted(within, rank - before))
            values.append(min(index * _BIN_NS, max_ns) / 1e3)
        return values


@dataclass
class ScanStats:
    scans: int = 0
    overruns: int = 0
    skipped_periods: int = 0
    watchdog_trips: int = 0
    lateness: Histogram = field(default_factory=Histogram)
    execution: Histogram = field(default_factory=Histogram)

    def summary(self) -> dict[str, float]:
        lateness = self.lateness.percentiles_us((50, 99, 99.9))
        execution = self.execution.percentiles_us((50, 99, 99.9))
        return {
            "scans": self.scans,
            "overruns": self.overruns,
            "skipped_periods": self.skipped_periods,
            "watchdog_trips": self.watchdog_trips,
            "lateness_p50_us": lateness[0],
            "lateness_p99_us": lateness[1],
            "lateness_p99_9_us": lateness[2],
            "lateness_max_us": self.lateness.max_ns / 1e3,
            "execution_p50_us": execution[0],
            "execution_p99_us": execution[1],
            "execution_p99_9_us": execution[2],
            "execution_max_us": self.execution.max_ns / 1e3,
        }
