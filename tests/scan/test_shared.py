"""The memory the scan process shares with the daemon: channels without torn reads, packed inputs, stats;
and the histograms' percentiles, which the daemon reads from that memory while the scan counts."""

from __future__ import annotations

import multiprocessing
import os
import struct
import time

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from plc_runtime.rtde.controller import RtdeInputs
from plc_runtime.scan.clock import VirtualClock
from plc_runtime.scan.executor import ScanExecutor
from plc_runtime.scan.shared import (
    INPUTS_BYTES,
    Channel,
    SharedRegion,
    SharedStats,
    pack_inputs,
    region_size,
    unpack_inputs,
)
from plc_runtime.scan.stats import Histogram

_COUNT = struct.Struct("<Q")


def _payload(number: int) -> bytes:
    """Self-checking: the number, then (number % 200 + 1) * 37 bytes all equal to number % 251."""
    return _COUNT.pack(number) + bytes([number % 251]) * ((number % 200 + 1) * 37)


def _check(payload: bytes) -> int:
    (number,) = _COUNT.unpack_from(payload)
    assert payload == _payload(number), f"torn payload for write {number}"
    return int(number)


def test_a_channel_returns_the_latest_write_and_nothing_when_nothing_is_newer() -> None:
    channel = Channel(SharedRegion(Channel.space(1024)), 1024)
    assert channel.published() == 0 and channel.read() is None
    assert channel.write(b"first") and channel.write(b"second")
    assert channel.read() == (2, b"second")
    assert channel.read(newer_than=2) is None
    assert not channel.write(b"x" * 1025) and channel.too_large == 1
    assert channel.read() == (2, b"second")


def test_a_writer_stopped_mid_write_leaves_readers_the_last_complete_payload() -> None:
    channel = Channel(SharedRegion(Channel.space(4096)), 4096)
    channel.write(_payload(1))
    channel.begin_write_for_test(_payload(2))  # half of write 2 is in the other slot, never finished
    assert channel.read() == (1, _payload(1))
    channel.write(_payload(3))  # the writer goes on: write 2's slot was never published
    got = channel.read()
    assert got is not None and _check(got[1]) == 3


def _write_forever(channel: Channel, stop_at_s: float) -> None:
    number = 0
    while time.monotonic() < stop_at_s:
        number += 1
        channel.write(_payload(number))
    os._exit(0)


def test_a_reader_beside_a_writer_in_another_process_never_sees_a_torn_payload() -> None:
    channel = Channel(SharedRegion(Channel.space(8192)), 8192)
    writer = multiprocessing.get_context("fork").Process(
        target=_write_forever, args=(channel, time.monotonic() + 1.5)
    )
    writer.start()
    try:
        last, reads, busy = 0, 0, 0
        end = time.monotonic() + 1.0
        while time.monotonic() < end:
            got = channel.read(tries=1)
            if got is None:
                busy += 1  # nothing newer, or the read overlapped the write: the reader keeps its last
                continue
            number = _check(got[1])
            assert number == got[0] and number >= last
            last, reads = number, reads + 1
        assert reads > 1000 and last > reads / 2
    finally:
        writer.join(5.0)
    assert writer.exitcode == 0


finite = st.floats(allow_nan=False, allow_infinity=False)
int64 = st.integers(min_value=-(2**63), max_value=2**63 - 1)


@given(
    st.builds(
        RtdeInputs,
        reset=st.booleans(),
        reset_edges=int64,
        stop_request=st.booleans(),
        heartbeat=int64,
        heartbeat_changes=int64,
        target_quadrant=int64,
        robot_status=int64,
        q_rad=st.tuples(*[finite] * 6),
        qd_rad_s=st.tuples(*[finite] * 6),
        lyapunov_v=finite,
        lyapunov_v_seed=finite,
        command_source=st.sampled_from(["rtde", "hmi"]),
    )
)
def test_packed_rtde_inputs_come_back_equal(inputs: RtdeInputs) -> None:
    data = pack_inputs(inputs)
    assert len(data) == INPUTS_BYTES
    assert unpack_inputs(data) == inputs


class _Nothing:
    def run_scan(self, scan: int, t_ns: int, dt_ns: int, watchdog_tripped: bool) -> None:
        pass

    def force_safe(self, scan: int, t_ns: int, cause: str) -> None:
        pass


def _count_scans(shared: SharedStats, scans: int) -> None:
    executor = ScanExecutor(VirtualClock(), _Nothing(), 0.002, 0.05, 10)
    executor.stats = shared.stats
    executor.run(max_scans=scans)
    shared.set_time_at_level({"full": 1.5, "stopped": 0.25})
    shared.link_lost = True
    os._exit(0)


def test_what_the_executor_counts_in_another_process_the_daemon_reads() -> None:
    shared = SharedStats(SharedRegion(region_size([])))
    counter = multiprocessing.get_context("fork").Process(target=_count_scans, args=(shared, 300))
    counter.start()
    counter.join(10.0)
    assert counter.exitcode == 0
    stats = shared.stats
    assert (stats.scans, stats.overruns, stats.skipped_periods, stats.watchdog_trips) == (300, 0, 0, 0)
    assert stats.lateness.count == stats.execution.count == 300
    assert int(stats.lateness.counts.sum()) == 300
    assert stats.summary()["scans"] == 300
    assert shared.time_at_level() == {"full": 1.5, "reduced": 0.0, "stopped": 0.25}
    assert shared.link_lost


def test_a_region_refuses_more_than_it_holds() -> None:
    region = SharedRegion(128)
    region.take(64)
    with pytest.raises(ValueError, match="do not fit"):
        region.take(65)


@given(st.lists(st.integers(min_value=0, max_value=250_000_000), min_size=1, max_size=300))
def test_percentiles_from_the_bins_up_to_the_maximum_are_those_of_every_bin(values: list[int]) -> None:
    histogram = Histogram()
    for value in values:
        histogram.add(value)
    everything = np.cumsum(histogram.counts)
    for p in (0.1, 50, 99, 99.9, 100):
        rank = max(1, int(np.ceil(len(values) * p / 100.0)))
        expected = min(int(np.searchsorted(everything, rank)) * 1_000, max(values)) / 1e3
        assert histogram.percentile_us(p) == expected


def _rss_shmem_kb() -> int:
    from plc_runtime.app.memstats import status_kb

    try:
        return status_kb("RssShmem")
    except RuntimeError:
        pytest.skip("this kernel reports no RssShmem in /proc/self/status")


def test_the_region_is_resident_in_its_creator_from_the_start() -> None:
    # A page first read later (a lateness bin reached for the first time) would be a step in the
    # daemon's RSS long after start-up: the soak's steps were these pages.
    before = _rss_shmem_kb()
    region = SharedRegion(8 << 20)
    assert _rss_shmem_kb() - before >= (8 << 20) // 1024
    region.take(64)


def test_percentiles_of_a_long_maximum_need_no_temporary_of_the_histogram_size() -> None:
    import tracemalloc

    histogram = Histogram()
    for value_ns in (120, 5_000, 150_000_000):  # a 150 ms maximum: 150 000 bins to read
        histogram.add(value_ns)
    tracemalloc.start()
    try:
        assert histogram.percentiles_us((50, 99, 99.9)) == [5.0, 150_000.0, 150_000.0]
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 64 * 1024  # a cumulative sum of the bins used would be 1.2 MB


def test_a_packed_geometry_comes_back_with_the_same_bits_and_others_are_not_packed() -> None:
    from plc_runtime.config.load import load_cell
    from plc_runtime.image import RobotGeometry
    from plc_runtime.robot.mirror import RobotMirror
    from plc_runtime.scan.shared import GEOMETRY_BYTES, pack_geometry, unpack_geometry
    from tests.conftest import CONFIGS

    mirror = RobotMirror(load_cell(CONFIGS / "cell_ur5e.yaml"))
    q = (0.3, -1.2, 1.1, -1.4, -1.6, 0.2)
    geometry = mirror.geometry(RtdeInputs(heartbeat_changes=1, q_rad=q, qd_rad_s=(0.1,) * 6), 0.0)
    data = pack_geometry(geometry)
    assert len(data) == GEOMETRY_BYTES
    back = unpack_geometry(data)
    assert back is not None and back.tcp_speed_mps == geometry.tcp_speed_mps > 0.0
    for name in ("points_m", "segments_m", "radii_m"):
        mine, theirs = getattr(back, name), getattr(geometry, name)
        assert mine.shape == theirs.shape and mine.tobytes() == theirs.tobytes(), name
        assert mine.flags.writeable and mine.flags.c_contiguous
    # a stand-in's geometry (its points only) or none: not packed, and read back as "not given"
    assert pack_geometry(RobotGeometry(points_m=geometry.points_m)) == b""
    assert pack_geometry(None) == b"" and unpack_geometry(b"") is None
