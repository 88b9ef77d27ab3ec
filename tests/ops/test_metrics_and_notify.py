"""``GET /metrics`` parsed by prometheus_client's own parser, and the systemd notify protocol on a
test-owned ``NOTIFY_SOCKET``: READY, WATCHDOG pings that stop while the scan is stalled on purpose
(a 1.5 s scan_overrun) and come back, STOPPING at SIGTERM."""

from __future__ import annotations

import socket
import time
import urllib.request
from itertools import pairwise
from pathlib import Path

import pytest

from tests.conftest import (
    CONFIGS,
    DATA,
    DaemonProcess,
    free_loopback_host,
    patient_watchdog,
    poll,
    wait_for_port,
)
from tests.ops.support import free_port

parser = pytest.importorskip("prometheus_client.parser")
# a host stall of the shared 2 cores must not latch the watchdog before the planned 1.5 s one: the
# 0.3 s watchdog still trips on it and leaves a gap of about 1.2 s in the pings
WIDE_WATCHDOG = patient_watchdog(0.3)


def _scrape(url: str) -> dict[str, list[tuple[dict[str, str], float]]]:
    with urllib.request.urlopen(url, timeout=5) as response:
        assert response.headers["Content-Type"].startswith("text/plain")
        text = response.read().decode()
    samples: dict[str, list[tuple[dict[str, str], float]]] = {}
    for family in parser.text_string_to_metric_families(text):
        for sample in family.samples:
            samples.setdefault(sample.name, []).append((sample.labels, sample.value))
    return samples


def test_metrics_and_notify_with_a_stalled_scan(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    notify_path = tmp_path / "notify.sock"
    listener = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    listener.bind(str(notify_path))
    listener.settimeout(0.05)
    monkeypatch.setenv("NOTIFY_SOCKET", str(notify_path))
    monkeypatch.setenv("WATCHDOG_USEC", "200000")  # pings every 0.1 s
    monkeypatch.delenv("WATCHDOG_PID", raising=False)
    host = free_loopback_host()
    port = free_port(host)
    daemon = DaemonProcess(
        tmp_path, str(CONFIGS / "cell.yaml"), "--scenario", str(DATA / "stall.yaml"),
        "--hmi", f"{host}:{port}", *WIDE_WATCHDOG, host=host,
    )  # fmt: skip
    received: list[tuple[float, str]] = []

    def drain() -> None:
        while True:
            try:
                data = listener.recv(4096)
            except TimeoutError:
                return
            received.extend((time.monotonic(), state) for state in data.decode().splitlines())

    def states(name: str) -> list[float]:
        drain()
        return [t for t, state in received if state == name]

    try:
        wait_for_port(host, port)
        poll(lambda: states("READY=1"), 10.0, 0.0, "READY=1")
        poll(lambda: len(states("WATCHDOG=1")) >= 5, 10.0, 0.0, "watchdog pings")
        metrics = _scrape(f"http://{host}:{port}/metrics")
        assert metrics["plc_scans_total"][0][1] > 0
        assert {labels["quadrant"]: v for labels, v in metrics["plc_zone"]} == {"left": 0.0, "right": 0.0}
        assert metrics["plc_safe_fraction"][0][1] == 1.0, metrics["plc_fault_active"]
        buckets = [v for labels, v in metrics["plc_scan_lateness_seconds_bucket"]]
        assert buckets == sorted(buckets) and buckets[-1] == metrics["plc_scan_lateness_seconds_count"][0][1]
        assert ({"fault": "watchdog"}, 0.0) in metrics["plc_fault_active"]
        assert metrics["rtde_connections"][0][1] == 0.0

        # the stall at 3 s: the pings stop for about 1.5 s, then come back
        def gap_seen() -> bool:
            pings = states("WATCHDOG=1")
            return any(b - a > 1.0 for a, b in pairwise(pings)) and pings[-1] > max(
                b for a, b in pairwise(pings) if b - a > 1.0
            )

        poll(gap_seen, 20.0, 0.0, "a gap of over 1 s in the pings, and pings after it")
        pings = states("WATCHDOG=1")
        gaps = [b - a for a, b in pairwise(pings)]
        assert max(gaps) < 3.0, gaps  # they came back once the scan did
        metrics = _scrape(f"http://{host}:{port}/metrics")
        assert metrics["plc_watchdog_trips_total"][0][1] >= 1
        assert ({"fault": "watchdog"}, 1.0) in metrics["plc_fault_active"]
        transitions = {labels["what"]: v for labels, v in metrics["plc_transitions_total"]}
        assert transitions["fault:watchdog"] == 1.0
    finally:
        code, _, err = daemon.stop()
    assert code == 0, err[-2000:]
    assert poll(lambda: states("STOPPING=1"), 5.0, 0.0, "STOPPING=1")
    listener.close()


def test_histogram_buckets_count_the_bins_below_each_bound() -> None:
    import numpy as np

    from plc_runtime.ops.metrics import BUCKETS_S, histogram_buckets
    from plc_runtime.scan.stats import Histogram

    histogram = Histogram()
    values_ns = np.random.default_rng(5).integers(0, 250_000_000, 2_000)
    for value_ns in values_ns:
        histogram.add(int(value_ns))
    buckets, total_s = histogram_buckets(histogram)
    assert [bound for bound, _ in buckets] == [repr(b) for b in BUCKETS_S] + ["+Inf"]
    clipped_us = np.minimum(values_ns // 1_000, 199_999)  # the last bin holds everything longer
    for (_, count), bound_s in zip(buckets, BUCKETS_S, strict=False):
        assert count == float(np.count_nonzero(clipped_us < round(bound_s * 1e6)))
    assert buckets[-1][1] == 2_000.0
    assert total_s == pytest.approx(float(np.sum((clipped_us + 0.5) * 1e-6)), rel=1e-12)
