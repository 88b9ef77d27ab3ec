"""Paired differences between modes with seeded percentile-bootstrap confidence intervals (paired.csv).

Run k of every mode uses the same seeds (``study.py``: common random numbers), so the runs pair:
for modes a and b and a KPI, d_k = KPI_a(run k) - KPI_b(run k). The row gives the mean of d_k, its
95 % confidence interval by the percentile bootstrap over runs (resample the n pairs with
replacement ``BOOTSTRAP_RESAMPLES`` times from a generator seeded with ``BOOTSTRAP_SEED``; the
2.5th and 97.5th percentiles of the resampled means, numpy's linear percentile), and the
relative change mean(d) / mean(KPI_b). With one run there is no interval: ``nan``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from plc_runtime.study.kpi import RunKpi

BOOTSTRAP_RESAMPLES = 10_000
BOOTSTRAP_SEED = 20_160_215  # fixed: the same runs give the same interval, byte for byte
CONFIDENCE = 0.95
PAIRED_COLUMNS = ("mode_a", "mode_b", "kpi", "mean_diff", "ci_low", "ci_high", "rel_change")
PAIRED_KPIS: dict[str, Callable[[RunKpi], float]] = {
    "ct_mean_s": lambda run: run.ct_mean_s,
    "oee": lambda run: run.oee.oee,
    "fr": lambda run: run.fr,
}
BASELINE = "pfl"


@dataclass(frozen=True, slots=True)
class PairedRow:
    mode_a: str
    mode_b: str
    kpi: str
    mean_diff: float
    ci_low: float
    ci_high: float
    rel_change: float


def bootstrap_ci(
    differences: Sequence[float],
    confidence: float = CONFIDENCE,
    resamples: int = BOOTSTRAP_RESAMPLES,
    seed: int = BOOTSTRAP_SEED,
) -> tuple[float, float]:
    """The percentile-bootstrap interval of the mean of ``differences``; (nan, nan) below 2 values."""
    values = np.asarray(differences, dtype=float)
    if values.size < 2:
        return math.nan, math.nan
    rng = np.random.default_rng(seed)
    picks = rng.integers(0, values.size, size=(resamples, values.size))
    means = values[picks].mean(axis=1)
    tail = 100.0 * (1.0 - confidence) / 2.0
    low, high = np.percentile(means, [tail, 100.0 - tail])
    return float(low), float(high)


def mode_pairs(modes: Sequence[str]) -> list[tuple[str, str]]:
    """Every mode against pfl, then proposed against quadrants (those present)."""
    pairs = [(mode, BASELINE) for mode in modes if mode != BASELINE and BASELINE in modes]
    if "proposed" in modes and "quadrants" in modes:
        pairs.append(("proposed", "quadrants"))
    if not pairs and "proposed" in modes and "traditional" in modes:
        pairs.append(("proposed", "traditional"))
    return pairs


def paired_rows(runs: dict[str, list[RunKpi]]) -> list[PairedRow]:
    """The rows of paired.csv; a KPI undefined in a run of either mode (FR without a person) has none."""
    rows = []
    for a, b in mode_pairs(list(runs)):
        by_seed_b = {run.seed: run for run in runs[b]}
        pairs = [(run, by_seed_b[run.seed]) for run in runs[a] if run.seed in by_seed_b]
        if not pairs:
            continue
        for name, value in PAIRED_KPIS.items():
            values = [(value(ra), value(rb)) for ra, rb in pairs]
            if not all(math.isfinite(x) and math.isfinite(y) for x, y in values):
                continue
            diffs = [x - y for x, y in values]
            mean_diff = float(np.mean(diffs))
            mean_b = float(np.mean([y for _, y in values]))
            low, high = bootstrap_ci(diffs)
            rel = mean_diff / mean_b if mean_b != 0 else math.nan
            rows.append(PairedRow(a, b, name, mean_diff, low, high, rel))
    return rows


def _g(value: float) -> str:
    return "nan" if math.isnan(value) else f"{value:.6g}"


def paired_csv(rows: Sequence[PairedRow]) -> str:
    lines = [",".join(PAIRED_COLUMNS)]
    for r in rows:
        lines.append(
            ",".join(
                (r.mode_a, r.mode_b, r.kpi, _g(r.mean_diff), _g(r.ci_low), _g(r.ci_high), _g(r.rel_change))
            )
        )
    return "\n".join(lines) + "\n"
