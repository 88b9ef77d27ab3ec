"""Memory shared by the scan process and the daemon: double-buffered seqlock channels, the RTDE inputs
and the robot's geometry packed flat, and the scan's statistics counted in place.

The daemon maps one anonymous shared region (``mmap`` with ``MAP_SHARED``) before it forks the scan
process, so both see the same pages, nothing has a name in ``/dev/shm``, and nothing is left behind
when either process is killed (docs/architecture.md, "The scan process").

A ``Channel`` has one writer and any number of readers and never makes either wait: the writer
fills the slot the readers are not told about, then publishes its number; a reader copies the
published slot and checks that the slot's sequence word was even and unchanged across the copy
(a seqlock) and that the copy's CRC-32 matches. A read that overlapped a write is retried, and
given up after a few tries (the reader keeps what it had): a torn payload is never returned.
"""

from __future__ import annotations

import mmap
import struct
import zlib
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from plc_runtime.image import SPEED_LEVELS, RobotGeometry
from plc_runtime.rtde.controller import RtdeInputs
from plc_runtime.scan.stats import HISTOGRAM_BINS, Histogram, ScanStats

_ALIGN = 64
_PUBLISHED = struct.Struct("<Q")  # channel header: the number of the last complete write (0: none)
_SLOT = struct.Struct("<QQQI")  # slot header: sequence (odd while written), write number, length, CRC-32
_SLOT_HEADER = _ALIGN
_HEADER = _ALIGN


def _aligned(size: int) -> int:
    return (size + _ALIGN - 1) // _ALIGN * _ALIGN


class SharedRegion:
    """One anonymous shared mapping, cut into aligned pieces before the fork (both processes keep it)."""

    def __init__(self, size: int):
        self.size = _aligned(size)
        self._map = mmap.mmap(-1, self.size)  # anonymous and MAP_SHARED: the forked child sees the same pages
        # Touch every page now, in the process that maps the region first: a page first read later (a
        # histogram bin the lateness reaches for the first time, a longer image) would join this
        # process's resident set then, a step in its RSS for memory the system already had.
        for offset in range(0, self.size, mmap.PAGESIZE):
            self._map[offset] = 0
        self._view = memoryview(self._map)
        self._used = 0

    def take(self, size: int) -> memoryview:
        """The next ``size`` bytes (64-byte aligned); raises if the region is full."""
        start, end = self._used, self._used + _aligned(size)
        if end > self.size:
            raise ValueError(f"shared region: {size} bytes do not fit ({self.size - start} left)")
        self._used = end
        return self._view[start : start + size]


def _odd_after(sequence: int) -> int:
    """A slot's next sequence while it is written: odd (a write that never finished left it odd)."""
    return sequence + 1 if sequence % 2 == 0 else sequence + 2


class Channel:
    """Latest-value channel of up to ``capacity`` bytes: two slots, each a seqlock (see the module)."""

    def __init__(self, region: SharedRegion, capacity: int):
        self.capacity = capacity
        slot_size = _SLOT_HEADER + _aligned(capacity)
        self._header = region.take(_HEADER)
        self._slots = (region.take(slot_size), region.take(slot_size))
        self._written = 0  # the writer's count of its writes
        self.too_large = 0  # writes refused for exceeding the capacity

    @staticmethod
    def space(capacity: int) -> int:
        """Bytes of a ``SharedRegion`` one channel of ``capacity`` takes."""
        return _HEADER + 2 * (_SLOT_HEADER + _aligned(capacity))

    # -- the writer (one process, one thread) ------------------------------------------------
    def write(self, payload: bytes) -> bool:
        """Publish ``payload``; False (and counted) if it exceeds the capacity."""
        size = len(payload)
        if size > self.capacity:
            self.too_large += 1
            return False
        number = self._written + 1
        slot = self._slots[number & 1]  # never the slot the readers were last told about
        sequence = _odd_after(_SLOT.unpack_from(slot)[0])
        crc = zlib.crc32(payload)
        _SLOT.pack_into(slot, 0, sequence, number, size, crc)
        slot[_SLOT_HEADER : _SLOT_HEADER + size] = payload
        _SLOT.pack_into(slot, 0, sequence + 1, number, size, crc)
        _PUBLISHED.pack_into(self._header, 0, number)
        self._written = number
        return True

    def begin_write_for_test(self, payload: bytes) -> None:
        """The first half of ``write``, left open: what a reader sees of a writer stopped mid-write."""
        number = self._written + 1
        slot = self._slots[number & 1]
        sequence = _odd_after(_SLOT.unpack_from(slot)[0])
        _SLOT.pack_into(slot, 0, sequence, number, len(payload), zlib.crc32(payload))
        half = len(payload) // 2
        slot[_SLOT_HEADER : _SLOT_HEADER + half] = payload[:half]

    # -- readers -------------------------------------------------------------------------------
    def published(self) -> int:
        """The number of the last complete write (0: none yet); cheap, to see whether anything is new."""
        return int(_PUBLISHED.unpack_from(self._header)[0])

    def read(self, newer_than: int = 0, tries: int = 4) -> tuple[int, bytes] | None:
        """The latest complete payload and its number, if newer than ``newer_than``; else None
        (nothing newer, or every try overlapped a write: then the caller keeps what it had)."""
        for _ in range(tries):
            number = self.published()
            if number <= newer_than:
                return None
            slot = self._slots[number & 1]
            sequence, slot_number, size, crc = _SLOT.unpack_from(slot)
            if sequence & 1 or slot_number != number or size > self.capacity:
                continue
            payload = bytes(slot[_SLOT_HEADER : _SLOT_HEADER + size])
            if _SLOT.unpack_from(slot)[0] == sequence and zlib.crc32(payload) == crc:
                return number, payload
        return None


# -- the RTDE inputs, flat: the daemon writes them at every input package, the scan reads them ----

_INPUTS = struct.Struct("<?q?qqqq6d6ddd8s")


def pack_inputs(inputs: RtdeInputs) -> bytes:
    q = tuple(inputs.q_rad) + (0.0,) * (6 - len(inputs.q_rad))
    qd = tuple(inputs.qd_rad_s) + (0.0,) * (6 - len(inputs.qd_rad_s))
    return _INPUTS.pack(
        inputs.reset,
        inputs.reset_edges,
        inputs.stop_request,
        inputs.heartbeat,
        inputs.heartbeat_changes,
        inputs.target_quadrant,
        inputs.robot_status,
        *q[:6],
        *qd[:6],
        inputs.lyapunov_v,
        inputs.lyapunov_v_seed,
        inputs.command_source.encode("ascii", "replace")[:8],
    )


def unpack_inputs(data: bytes) -> RtdeInputs:
    v = _INPUTS.unpack(data)
    return RtdeInputs(
        reset=v[0],
        reset_edges=v[1],
        stop_request=v[2],
        heartbeat=v[3],
        heartbeat_changes=v[4],
        target_quadrant=v[5],
        robot_status=v[6],
        q_rad=v[7:13],
        qd_rad_s=v[13:19],
        lyapunov_v=v[19],
        lyapunov_v_seed=v[20],
        command_source=v[21].rstrip(b"\0").decode("ascii", "replace"),
    )


INPUTS_BYTES = _INPUTS.size


# -- the robot's geometry for those inputs, packed after them: the daemon's mirror computes it -----

GEOMETRY_CAPSULES = 10  # the mirror's chain (robot/capsules.py); any other geometry is not packed
_GEOMETRY_DOUBLES = 3 * 3 + 1 + GEOMETRY_CAPSULES * 2 * 3 + GEOMETRY_CAPSULES
GEOMETRY_BYTES = 8 * _GEOMETRY_DOUBLES


def pack_geometry(geometry: RobotGeometry | None) -> bytes:
    """TCP / wrist / elbow, the TCP speed, the capsules' ends and radii as float64; b"" for a geometry
    not of the mirror's shape (or none), which the reader takes as "not given"."""
    if (
        geometry is None
        or geometry.points_m.shape != (3, 3)
        or geometry.segments_m.shape != (GEOMETRY_CAPSULES, 2, 3)
        or geometry.radii_m.shape != (GEOMETRY_CAPSULES,)
    ):
        return b""
    values = np.concatenate(
        (geometry.points_m.ravel(), (geometry.tcp_speed_mps,), geometry.segments_m.ravel(), geometry.radii_m)
    )
    return values.tobytes()


def unpack_geometry(data: bytes) -> RobotGeometry | None:
    """The geometry ``pack_geometry`` packed (the same bits), None for b""."""
    if len(data) != GEOMETRY_BYTES:
        return None
    values = np.frombuffer(data, dtype=np.float64).copy()  # writeable: the program takes it as is
    capsules_end = 10 + GEOMETRY_CAPSULES * 6
    return RobotGeometry(
        points_m=values[:9].reshape(3, 3),
        tcp_speed_mps=float(values[9]),
        segments_m=values[10:capsules_end].reshape(GEOMETRY_CAPSULES, 2, 3),
        radii_m=values[capsules_end:],
    )


# -- the scan's statistics, counted in place: the scan process adds, the daemon reads ----------

_SCALARS = (
    "scans",
    "overruns",
    "skipped_periods",
    "watchdog_trips",
    "lateness_count",
    "lateness_max_ns",
    "execution_count",
    "execution_max_ns",
    "link_lost",
)
_LEVELS = len(SPEED_LEVELS)


class SharedHistogram(Histogram):
    """A ``Histogram`` whose bins, count and maximum are in shared memory."""

    def __init__(self, counts: npt.NDArray[np.int64], scalars: memoryview, index: int):
        self._scalars = scalars
        self._index = index
        super().__init__(counts)

    @property
    def count(self) -> int:
        return int(self._scalars[self._index])

    @count.setter
    def count(self, value: int) -> None:
        self._scalars[self._index] = value

    @property
    def max_ns(self) -> int:
        return int(self._scalars[self._index + 1])

    @max_ns.setter
    def max_ns(self, value: int) -> None:
        self._scalars[self._index + 1] = value


class SharedStats:
    """The scan's ``ScanStats`` and its time at each speed level, in one piece of a ``SharedRegion``."""

    def __init__(self, region: SharedRegion):
        self._scalars = region.take(8 * len(_SCALARS)).cast("q")
        self._levels = region.take(8 * _LEVELS).cast("d")
        bins = region.take(2 * 8 * HISTOGRAM_BINS)
        counts = np.frombuffer(bins, dtype=np.int64)
        self.stats = _SharedScanStats(
            self._scalars,
            SharedHistogram(counts[:HISTOGRAM_BINS], self._scalars, _SCALARS.index("lateness_count")),
            SharedHistogram(counts[HISTOGRAM_BINS:], self._scalars, _SCALARS.index("execution_count")),
        )

    @staticmethod
    def space() -> int:
        return _aligned(8 * len(_SCALARS)) + _aligned(8 * _LEVELS) + _aligned(2 * 8 * HISTOGRAM_BINS)

    def set_time_at_level(self, time_at_level_s: dict[str, float]) -> None:
        for i, name in enumerate(SPEED_LEVELS):
            self._levels[i] = time_at_level_s.get(name, 0.0)

    def time_at_level(self) -> dict[str, float]:
        return {name: float(self._levels[i]) for i, name in enumerate(SPEED_LEVELS)}

    @property
    def link_lost(self) -> bool:
        return bool(self._scalars[_SCALARS.index("link_lost")])

    @link_lost.setter
    def link_lost(self, lost: bool) -> None:
        self._scalars[_SCALARS.index("link_lost")] = int(lost)


def _counter(index: int) -> property:
    def get(self: _SharedScanStats) -> int:
        return int(self._scalars[index])

    def put(self: _SharedScanStats, value: int) -> None:
        self._scalars[index] = value

    return property(get, put)


class _SharedScanStats(ScanStats):
    """``ScanStats`` whose counters are words of shared memory (the executor adds to them as usual)."""

    def __init__(self, scalars: memoryview, lateness: Histogram, execution: Histogram):
        self._scalars = scalars
        self.lateness = lateness
        self.execution = execution

    scans = _counter(0)
    overruns = _counter(1)
    skipped_periods = _counter(2)
    watchdog_trips = _counter(3)


def region_size(capacities: Sequence[int]) -> int:
    """The size of a region holding channels of ``capacities`` and one ``SharedStats``."""
    return sum(Channel.space(c) for c in capacities) + SharedStats.space()
