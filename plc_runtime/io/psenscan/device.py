"""A PSENscan scanner as a device of the cell: monitoring frames in, the program's ScannerFrame out.

What the runtime takes from which part of a monitoring frame (docs/psenscan.md):

- the OSSD pairs from the I/O pin data's output bits "Safety 1/2/3 intrusion": the scanner's own
  evaluation of its configured protective fields, the state its OSSDs carry. One bit per field, so
  both channels of a pair read the same level (the UDP data cannot show a channel discrepancy;
  the hardware path, OSSDs into the safety PLC, does);
- the warning outputs from "Warning 1/2 intrusion"; the field set from the active zone set field;
- the test-pulse counters from the scan counter: a scanner that keeps reporting a free field with
  a counter that no longer moves is treated like an OSSD without test pulses;
- the measurements (and intensities) are decoded and kept as the latest scan for diagnostics and
  tools; they do not decide a field: the scanner's safety configuration does, and a second,
  non-identical evaluation of its fields here would only disagree with it.

A frame's capture time is the instant its datagram arrived (the scanner's own response time comes
before it). No frame yet, or none for ``safety.max_frame_age_s``, is a stale scanner (field occupied).
Datagrams that do not decode are counted per problem; ``due_reports`` hands them to the journal at
most once a second each, so a flood of bad datagrams never floods the journal or stops the scan.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from plc_runtime.config.cell import AreaConfig, ScannerConfig
from plc_runtime.config.fields import scanner_field_sets
from plc_runtime.image import OssdPair, ScannerFrame
from plc_runtime.io.psenscan.codec import (
    INTERLOCK_BITS,
    SAFETY_INTRUSION_BITS,
    WARNING_INTRUSION_BITS,
    IoPinData,
    MonitoringFrame,
    PsenscanCrcError,
    PsenscanDecodeError,
    decode_monitoring_frame,
    encode_monitoring_frame,
)
from plc_runtime.io.scanner import LaserScanner
from plc_runtime.io.world import Circle

MEASUREMENTS_PER_FRAME = 500  # a revolution at a fine resolution is sent as several frames
REPORT_INTERVAL_S = 1.0


def field_counts(cfg: ScannerConfig, area: AreaConfig) -> tuple[int, int]:
    """(protective, warning) fields of the scanner's set 0; a PSENscan carries at most 3 and 2."""
    sets = scanner_field_sets(cfg, area)
    protective, warning = len(sets[0].protective_fields), len(sets[0].warning_fields)
    if protective > len(SAFETY_INTRUSION_BITS) or warning > len(WARNING_INTRUSION_BITS):
        raise ValueError(
            f"scanners.{cfg.name}: a PSENscan reports at most {len(SAFETY_INTRUSION_BITS)} protective and "
            f"{len(WARNING_INTRUSION_BITS)} warning fields, the config has {protective} and {warning}"
        )
    return protective, warning


@dataclass(frozen=True, slots=True)
class ProblemReport:
    """Bad datagrams of one kind since the last report: what the journal's ``device`` line says."""

    device: str
    problem: str
    count: int
    detail: str


class PsenscanReceiver:
    """Host side of one scanner, sans-IO: ``receive(datagram, stamp_s)``, ``frame_at(t_s, now_s)``.

    ``receive`` may run on a network thread while the scan reads ``frame_at``: the decoded state is
    one reference replaced whole, the counters have one writer.
    """

    def __init__(self, name: str, protective_fields: int, warning_fields: int):
        self.name = name
        self.protective_fields = protective_fields
        self.warning_fields = warning_fields
        self.frames = 0
        self.counts: dict[str, int] = {"crc": 0, "malformed": 0}
        self.last_detail: dict[str, str] = {}
        self.latest_scan: MonitoringFrame | None = None  # measurements and intensities, for tools
        self._state: tuple[MonitoringFrame, float] | None = None
        self._rounds = 0
        self._last_counter: int | None = None
        self._reported: dict[str, int] = {}
        self._reported_at: dict[str, float] = {}

    def receive(self, datagram: bytes, stamp_s: float) -> None:
        try:
            frame = decode_monitoring_frame(datagram)
        except PsenscanCrcError as exc:
            self._problem("crc", str(exc))
            return
        except PsenscanDecodeError as exc:
            self._problem("malformed", str(exc))
            return
        if frame.io is None:
            self._problem(
                "malformed", "monitoring frame without I/O pin data (enable it in the start request)"
            )
            return
        self.frames += 1
        self.latest_scan = frame
        if frame.scan_counter is None:
            self._rounds += 1  # no counter enabled: every frame counts as a round
        elif frame.scan_counter != self._last_counter:
            self._last_counter = frame.scan_counter
            self._rounds += 1
        self._state = (frame, stamp_s)

    def reject(self, problem: str, detail: str) -> None:
        """A datagram the transport refused before decoding (e.g. from a foreign address)."""
        self._problem(problem, detail)

    def _problem(self, problem: str, detail: str) -> None:
        self.counts[problem] = self.counts.get(problem, 0) + 1
        self.last_detail[problem] = detail

    def frame_at(self, t_s: float, now_s: float) -> ScannerFrame:
        """The scanner as the program reads it at scan time ``t_s``; ``now_s`` on the stamps' clock."""
        state = self._state
        if state is None:
            return ScannerFrame(
                name=self.name,
                frame=-1,
                capture_t_s=-math.inf,
                ossd=tuple(OssdPair(False, False) for _ in range(self.protective_fields)),
                warning_free=(False,) * self.warning_fields,
            )
        frame, stamp_s = state
        io = frame.io
        assert io is not None
        counter = frame.scan_counter if frame.scan_counter is not None else self._rounds
        ossd = tuple(
            OssdPair(free, free, counter, counter)
            for free in (not io.safety_intrusion(i) for i in range(self.protective_fields))
        )
        return ScannerFrame(
            name=self.name,
            frame=counter,
            capture_t_s=t_s - max(0.0, now_s - stamp_s),
            ossd=ossd,
            warning_free=tuple(not io.warning_intrusion(i) for i in range(self.warning_fields)),
            field_set=frame.zone_set if frame.zone_set is not None else 0,
        )

    def due_reports(self, now_s: float) -> list[ProblemReport]:
        """Problems counted since their last report, each at most once per ``REPORT_INTERVAL_S``."""
        reports = []
        for problem, count in list(self.counts.items()):
            new = count - self._reported.get(problem, 0)
            if new <= 0 or now_s - self._reported_at.get(problem, -math.inf) < REPORT_INTERVAL_S:
                continue
            self._reported[problem] = count
            self._reported_at[problem] = now_s
            reports.append(ProblemReport(self.name, problem, new, self.last_detail.get(problem, "")))
        return reports


class PsenscanScanner:
    """A ``type: psenscan`` scanner in the DeviceSet: the program reads what the network delivered.

    The PLC's field-set outputs are not sent over UDP (the scanner's switching inputs are wired),
    so ``frame`` ignores ``commanded_set``; the reported zone set is checked against it as usual.
    """

    def __init__(
        self,
        cfg: ScannerConfig,
        area: AreaConfig,
        index: int = 0,
        clock: Callable[[], float] = time.monotonic,
    ):
        self.cfg = cfg
        self.name = cfg.name
        self.index = index  # among the cell's scanners: its default address (config/cell.py psenscan_ip)
        self.clock = clock
        protective, warning = field_counts(cfg, area)
        self.receiver = PsenscanReceiver(cfg.name, protective, warning)

    def frame(self, t_s: float, commanded_set: int = 0) -> ScannerFrame:
        return self.receiver.frame_at(t_s, self.clock())


# -- the other direction: the device model's frame as monitoring frames (emulator, loopback) ------
def io_pins(frame: ScannerFrame) -> IoPinData:
    """The scanner's outputs as I/O pin data: a field is intruded when either channel is OFF."""
    intruded = [not (pair.level_a and pair.level_b) for pair in frame.ossd]
    return IoPinData.from_states(
        safety=intruded,
        warning=[not free for free in frame.warning_free],
        interlock=[False] * min(len(intruded), len(INTERLOCK_BITS)),
        zone_bits=frame.field_set,
    )


def beam_angles_tenth_deg(cfg: ScannerConfig) -> range:
    """The scanner's own angles, 0 at the first beam, one per degree across the opening angle."""
    return range(0, round(cfg.opening_angle_deg * 10) + 1, 10)


def ranges_m(cfg: ScannerConfig, circles: Sequence[Circle], angles_tenth_deg: Sequence[int]) -> list[float]:
    """Distance along each beam to the nearest circle (a leg in the scan plane); inf: no echo.

    Angle 0 is the first beam; angles grow counterclockwise in the cell frame, from
    ``yaw - opening / 2`` to ``yaw + opening / 2`` (docs/psenscan.md).
    """
    mount = cfg.mount
    own_deg = np.asarray(angles_tenth_deg, dtype=float) / 10.0
    bearings = mount.yaw_rad + np.radians(own_deg - cfg.opening_angle_deg / 2.0)
    best = np.full(len(bearings), np.inf)
    dx, dy = np.cos(bearings), np.sin(bearings)
    for x, y, radius in circles:
        cx, cy = x - mount.x_m, y - mount.y_m
        along = cx * dx + cy * dy
        across_sq = (cx * cx + cy * cy) - along * along
        hit = (along > 0) & (across_sq <= radius * radius)
        distance = along - np.sqrt(np.maximum(radius * radius - across_sq, 0.0))
        best = np.where(hit & (distance < best), np.maximum(distance, 0.0), best)
    best[best > cfg.warning_range_m] = np.inf
    return [float(v) for v in best]


def monitoring_frames(
    frame: ScannerFrame, measurements_m: Sequence[float], resolution_tenth_deg: int = 10, scanner_id: int = 0
) -> list[MonitoringFrame]:
    """One revolution as monitoring frames: the measurements split into parts, each part with the
    revolution's scan counter, zone set and I/O pin data."""
    io = io_pins(frame)
    counter = frame.frame & 0xFFFFFFFF
    step = MEASUREMENTS_PER_FRAME
    chunks = [measurements_m[i : i + step] for i in range(0, len(measurements_m), step)]
    return [
        MonitoringFrame(
            scanner_id=scanner_id,
            from_tenth_deg=k * MEASUREMENTS_PER_FRAME * resolution_tenth_deg,
            resolution_tenth_deg=resolution_tenth_deg,
            scan_counter=counter,
            zone_set=frame.field_set,
            io=io,
            measurements_m=tuple(chunk),
        )
        for k, chunk in enumerate(chunks or [()])
    ]


def encode_revolution(
    frame: ScannerFrame, measurements_m: Sequence[float], resolution_tenth_deg: int = 10
) -> list[bytes]:
    return [
        encode_monitoring_frame(m) for m in monitoring_frames(frame, measurements_m, resolution_tenth_deg)
    ]


class PsenscanLoopback:
    """A simulated scanner whose every frame goes through the protocol: the device model's outputs
    are encoded as a revolution of monitoring frames whenever they change, decoded by a receiver,
    and the program reads what the receiver made of them (``simulate --scanner-transport psenscan``).
    Stamps are scan times: a datagram arrives in the scan that sent it."""

    def __init__(self, model: LaserScanner, area: AreaConfig, measurements: bool = True):
        self.model = model
        self.cfg = model.cfg
        self.name = model.name
        protective, warning = field_counts(model.cfg, area)
        self.receiver = PsenscanReceiver(model.name, protective, warning)
        self.measurements = measurements
        self._angles = beam_angles_tenth_deg(model.cfg)
        self._sent: tuple[object, ...] | None = None
        self.datagrams = 0

    def frame(self, t_s: float, commanded_set: int = 0) -> ScannerFrame:
        inner = self.model.frame(t_s, commanded_set)
        levels = tuple((p.level_a, p.level_b) for p in inner.ossd)
        key = (inner.frame, levels, inner.warning_free, inner.field_set)
        if key != self._sent:
            self._sent = key
            circles = (
                self.model.world.cuts(inner.capture_t_s, self.cfg.height_m)
                if self.measurements and self.model.world.persons
                else []
            )
            for datagram in encode_revolution(inner, ranges_m(self.cfg, circles, self._angles)):
                self.receiver.receive(datagram, t_s)
                self.datagrams += 1
        return self.receiver.frame_at(t_s, t_s)
