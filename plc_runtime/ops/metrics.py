"""``GET /metrics``: the scan's counters and histograms, RTDE and the process image in Prometheus text format.

A collector builds every family at scrape time from what the scan publishes (its ``ScanStats``
histograms are re-binned then, so the scan pays nothing per cycle); docs/metrics.md lists them.
"""

from __future__ import annotations

import functools
from collections.abc import Iterator

import numpy as np
import numpy.typing as npt
from prometheus_client import CollectorRegistry
from prometheus_client.core import (
    CounterMetricFamily,
    GaugeMetricFamily,
    HistogramMetricFamily,
    Metric,
)
from prometheus_client.exposition import CONTENT_TYPE_LATEST, generate_latest

from plc_runtime.image import FAULT_BITS, SafetyMode, Zone
from plc_runtime.ops.published import Published
from plc_runtime.rtde.server import RtdeServer
from plc_runtime.scan.stats import Histogram

# Bucket bounds of the exported histograms (seconds): the 1 us bins summed into these.
BUCKETS_S = (
    20e-6, 50e-6, 100e-6, 200e-6, 500e-6, 1e-3, 2e-3, 5e-3, 10e-3, 20e-3, 50e-3, 100e-3, 200e-3,
)  # fmt: skip
_BIN_S = 1e-6
_EDGES = [round(bound_s / _BIN_S) for bound_s in BUCKETS_S]  # bins [0, edge) hold values below the bound


@functools.cache
def _centres_s(bins: int) -> npt.NDArray[np.float64]:
    """Each bin's centre in seconds: made once, not at every scrape (a scrape's temporaries of the
    histogram's size would raise the allocator's high-water mark, a step in the daemon's RSS)."""
    return (np.arange(bins, dtype=np.float64) + 0.5) * _BIN_S


def histogram_buckets(histogram: Histogram) -> tuple[list[tuple[str, float]], float]:
    """Cumulative (bound, count) pairs ending with +Inf, and the sum in seconds (bin centres)."""
    counts = histogram.counts
    # below[k]: the bins under _EDGES[k] (the last edge, 200 ms, is HISTOGRAM_BINS: every bin)
    below = np.cumsum(np.add.reduceat(counts, [0, *_EDGES[:-1]]))
    buckets = [(repr(bound_s), float(n)) for bound_s, n in zip(BUCKETS_S, below, strict=True)]
    buckets.append(("+Inf", float(histogram.count)))
    return buckets, float(np.dot(counts, _centres_s(counts.size)))


class _Collector:
    def __init__(self, published: Published):
        self.published = published

    def collect(self) -> Iterator[Metric]:
        p = self.published
        stats = p.stats
        yield CounterMetricFamily("plc_scans", "Scans run", value=stats.scans)
        yield CounterMetricFamily(
            "plc_scan_overruns", "Scans still running at the next release", value=stats.overruns
        )
        yield CounterMetricFamily(
            "plc_scan_skipped_periods", "Releases skipped after overruns", value=stats.skipped_periods
        )
        yield CounterMetricFamily("plc_watchdog_trips", "Scan watchdog trips", value=stats.watchdog_trips)
        for name, text, histogram in (
            ("plc_scan_lateness_seconds", "Scan start minus its release time", stats.lateness),
            ("plc_scan_execution_seconds", "Scan execution time", stats.execution),
        ):
            buckets, total_s = histogram_buckets(histogram)
            yield HistogramMetricFamily(name, text, buckets=buckets, sum_value=total_s)
        yield GaugeMetricFamily(
            "plc_image_age_seconds",
            "Seconds since the scan last published its image",
            value=min(p.image_age_s(), 1e9),
        )
        transitions = CounterMetricFamily(
            "plc_transitions", "Journal transitions by what changed", labels=["what"]
        )
        for what, count in sorted(dict(p.transitions).items()):
            transitions.add_metric([what], count)
        yield transitions
        yield CounterMetricFamily("plc_journal_lines", "Journal lines written", value=p.journal_lines())
        out = p.output()
        if out is not None:
            active = set(out.active_faults)
            faults = GaugeMetricFamily("plc_fault_active", "1 while the fault is latched", labels=["fault"])
            for fault in FAULT_BITS:
                faults.add_metric([fault], 1.0 if fault in active else 0.0)
            yield faults
            yield GaugeMetricFamily(
                "plc_safe_fraction", "Safe speed fraction of the last scan", value=out.safe_fraction
            )
            yield GaugeMetricFamily("plc_stop", "1 while a stop is commanded", value=float(out.stop))
            zones = GaugeMetricFamily(
                "plc_zone", "Zone per quadrant (0 normal, 1 warning, 2 danger)", labels=["quadrant"]
            )
            for quadrant, zone in zip(("left", "right"), out.zones, strict=True):
                zones.add_metric([quadrant], float(zone))
            yield zones
            zone_state = GaugeMetricFamily(
                "plc_zone_state", "1 for the quadrant's current zone", labels=["quadrant", "zone"]
            )
            for quadrant, zone in zip(("left", "right"), out.zones, strict=True):
                for candidate in Zone:
                    zone_state.add_metric([quadrant, candidate.name.lower()], float(zone == candidate))
            yield zone_state
            yield GaugeMetricFamily(
                "plc_safety_mode",
                "UR safety_mode of the last scan (1 normal, 3 protective stop, ...)",
                value=float(out.safety_mode),
            )
            mode = GaugeMetricFamily(
                "plc_safety_mode_state", "1 for the current safety mode", labels=["mode"]
            )
            for safety_mode in SafetyMode:
                mode.add_metric([safety_mode.name], float(out.safety_mode == safety_mode))
            yield mode
        yield from self._rtde()

    def _rtde(self) -> Iterator[Metric]:
        server = self.published.server
        if server is None:
            return
        yield GaugeMetricFamily("rtde_connections", "Open RTDE connections", value=len(server.connections))
        yield CounterMetricFamily(
            "rtde_packages_sent", "Data packages sent to all clients", value=server.packages_sent
        )
        received = GaugeMetricFamily(
            "rtde_client_packages_received", "Packages received from each open connection", labels=["peer"]
        )
        for connection in list(server.connections):
            if connection.session is not None:
                received.add_metric([connection.peer], connection.session.packages_received)
        yield received
        yield CounterMetricFamily(
            "rtde_packages_refused",
            "Packages and requests refused or dropped, all clients",
            value=server.packages_refused,
        )
        yield from _per_connection(server)
        refused = CounterMetricFamily(
            "rtde_connections_refused", "Connections refused, by rule", labels=["rule"]
        )
        for rule, count in sorted(server.refused.items()):
            refused.add_metric([rule], count)
        yield refused
        dropped = CounterMetricFamily(
            "rtde_connections_dropped", "Connections closed by the server, by reason", labels=["reason"]
        )
        for reason, count in sorted(server.dropped.items()):
            dropped.add_metric([reason], count)
        yield dropped
        notices = CounterMetricFamily(
            "rtde_notices", "Packages or requests refused, by kind", labels=["kind"]
        )
        for kind, count in sorted(server.notice_counts.items()):
            notices.add_metric([kind], count)
        yield notices
        yield CounterMetricFamily(
            "rtde_stalled_cycles",
            "RTDE cycles streamed forced safe (scan stalled)",
            value=server.stalled_cycles,
        )


def _per_connection(server: RtdeServer) -> Iterator[Metric]:
    """Sent and refused packages of each open connection, labelled by its number and peer.

    Only open connections have series (at most ``rtde.max_connections``, which the schema
    bounds), and a connection's number is never reused, so a series never restarts from zero;
    a closed connection's series ends with it, its counts stay in the totals above.
    """
    labels = ["connection", "peer"]
    sent = CounterMetricFamily(
        "rtde_client_packages_sent", "Data packages sent to each open connection", labels=labels
    )
    refused = CounterMetricFamily(
        "rtde_client_packages_refused",
        "Packages and requests of each open connection refused or dropped",
        labels=labels,
    )
    for connection in sorted(server.connections, key=lambda c: c.number()):
        key = [str(connection.number()), connection.peer]
        sent.add_metric(key, connection.packages_sent)
        refused.add_metric(key, connection.packages_refused)
    yield sent
    yield refused


class MetricsExporter:
    """A registry of its own holding one collector over ``published``."""

    def __init__(self, published: Published):
        self.registry = CollectorRegistry(auto_describe=False)
        self.registry.register(_Collector(published))

    def render(self) -> tuple[bytes, str]:
        return generate_latest(self.registry), CONTENT_TYPE_LATEST
