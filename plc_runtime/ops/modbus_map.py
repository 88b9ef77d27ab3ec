"""The Modbus TCP map (docs/registers.md): input registers, discrete inputs and the PSS 4000-style block.

One table the server and the generated page share. Every value is computed at request time from
the last published images; nothing is writable. The PSS 4000-style block sits at the addresses
of pilz_robots' published read spec (``prbt_hardware_support/config/modbus_read_api_spec_pss4000.yaml``:
OPERATION_MODE 970, BRAKETEST_REQUEST 973, STO 974, VERSION 977), served as holding registers
(function code 3, what its client reads) and mirrored in the input registers.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from plc_runtime.image import InputImage, OutputImage, Zone
from plc_runtime.ops.published import Published

U16 = 0xFFFF
SCALE = 10_000  # fractions and factors: value x 10000


@dataclass(frozen=True)
class View:
    """One request's view: one output image, its input image, the published stats."""

    out: OutputImage
    inp: InputImage
    published: Published


Encoder = Callable[[View], int]


@dataclass(frozen=True)
class Entry:
    address: int
    name: str
    meaning: str
    encode: Encoder


def _u16(value: float) -> int:
    """Saturate to 0..65535 (NaN and negatives to 0)."""
    if not math.isfinite(value):
        return U16 if value > 0 else 0
    return max(0, min(U16, round(value)))


def _int16(value: int) -> int:
    return value & U16


def _mm(value_m: float) -> int:
    return _u16(value_m * 1000.0)


def _scanner_bit(index: int, warning: bool) -> Encoder:
    def encode(v: View) -> int:
        scanners = v.inp.scanners
        if index >= len(scanners):
            return 0
        frame = scanners[index]
        if warning:
            return int(all(frame.warning_free))
        return int(all(p.level_a and p.level_b for p in frame.ossd))

    return encode


INPUT_REGISTERS: tuple[Entry, ...] = (
    Entry(
        0,
        "zone_left",
        "zone of the left quadrant: 0 normal, 1 warning, 2 danger",
        lambda v: int(v.out.zones[0]),
    ),
    Entry(
        1,
        "zone_right",
        "zone of the right quadrant: 0 normal, 1 warning, 2 danger",
        lambda v: int(v.out.zones[1]),
    ),
    Entry(
        2,
        "safe_fraction",
        "safe speed fraction x 10000 (10000 = full speed)",
        lambda v: _u16(v.out.safe_fraction * SCALE),
    ),
    Entry(3, "stop", "1 = stop commanded", lambda v: int(v.out.stop)),
    Entry(
        4,
        "stop_category",
        "stop category while a stop is commanded (1 or 2); int16 -1 (65535) when running",
        lambda v: _int16(v.out.stop_category),
    ),
    Entry(
        5,
        "safety_mode",
        "UR safety_mode: 1 normal, 2 reduced, 3 protective stop, 5 safeguard stop, 7 robot emergency stop",
        lambda v: int(v.out.safety_mode),
    ),
    Entry(
        6,
        "fault_bits_low",
        "latched faults, bits 0-15 (bit per fault as RTDE output_int_register_39)",
        lambda v: v.out.fault_bits & U16,
    ),
    Entry(7, "fault_bits_high", "latched faults, bits 16-31", lambda v: (v.out.fault_bits >> 16) & U16),
    Entry(
        8,
        "first_failing_diag",
        "DiagCode of the first failing function block (0 = none)",
        lambda v: v.out.first_failing_diag & U16,
    ),
    Entry(
        9, "robot_quadrant", "the robot's quadrant: 0 left, 1 right", lambda v: _int16(v.out.robot_quadrant)
    ),
    Entry(
        10,
        "closest_distance_mm",
        "closest human joint to the robot points (mm; 65535 = none in view)",
        lambda v: _mm(v.out.closest_distance_m),
    ),
    Entry(
        11,
        "required_sp_mm",
        "required protective separation distance S_p (mm)",
        lambda v: _mm(v.out.required_sp_m),
    ),
    Entry(12, "k_s", "camera scaling factor k_s x 10000", lambda v: _u16(v.out.k_s * SCALE)),
    Entry(13, "scan_low", "number of the published scan, bits 0-15", lambda v: v.out.scan & U16),
    Entry(14, "scan_high", "number of the published scan, bits 16-31", lambda v: (v.out.scan >> 16) & U16),
    Entry(
        15,
        "overruns",
        "scan overruns since start (saturates at 65535)",
        lambda v: _u16(v.published.stats.overruns),
    ),
    Entry(
        16,
        "watchdog_trips",
        "scan watchdog trips since start (saturates)",
        lambda v: _u16(v.published.stats.watchdog_trips),
    ),
    Entry(
        17,
        "image_age_ms",
        "ms since the scan last published (saturates; a stalled scan shows here)",
        lambda v: _u16(v.published.image_age_s() * 1000.0),
    ),
    Entry(
        18,
        "lateness_max_us",
        "largest scan lateness since start (us, saturates)",
        lambda v: _u16(v.published.stats.lateness.max_ns / 1e3),
    ),
    Entry(
        19,
        "execution_max_us",
        "longest scan execution since start (us, saturates)",
        lambda v: _u16(v.published.stats.execution.max_ns / 1e3),
    ),
)

DISCRETE_INPUTS: tuple[Entry, ...] = (
    Entry(0, "stop", "TRUE = stop commanded", lambda v: int(v.out.stop)),
    Entry(
        1,
        "robot_enable",
        "SF_OutControl's output: TRUE = the robot may run",
        lambda v: int(v.out.robot_enable),
    ),
    Entry(
        2,
        "left_normal",
        "TRUE = left quadrant in the normal zone",
        lambda v: int(v.out.zones[0] == Zone.NORMAL),
    ),
    Entry(
        3,
        "right_normal",
        "TRUE = right quadrant in the normal zone",
        lambda v: int(v.out.zones[1] == Zone.NORMAL),
    ),
    Entry(
        4,
        "left_danger",
        "TRUE = left quadrant in the danger zone",
        lambda v: int(v.out.zones[0] == Zone.DANGER),
    ),
    Entry(
        5,
        "right_danger",
        "TRUE = right quadrant in the danger zone",
        lambda v: int(v.out.zones[1] == Zone.DANGER),
    ),
    Entry(
        6,
        "fault_latched",
        "TRUE = at least one fault latched (Reset needed)",
        lambda v: int(bool(v.out.active_faults)),
    ),
    Entry(
        7,
        "estop_closed",
        "TRUE = both e-stop channels closed (not pressed)",
        lambda v: int(v.inp.estop.channel_a and v.inp.estop.channel_b),
    ),
    Entry(
        8,
        "scanner_0_protective_free",
        "TRUE = the first scanner's protective fields are free",
        _scanner_bit(0, False),
    ),
    Entry(
        9,
        "scanner_0_warning_free",
        "TRUE = the first scanner's warning fields are free",
        _scanner_bit(0, True),
    ),
    Entry(
        10,
        "scanner_1_protective_free",
        "TRUE = the second scanner's protective fields are free",
        _scanner_bit(1, False),
    ),
    Entry(
        11,
        "scanner_1_warning_free",
        "TRUE = the second scanner's warning fields are free",
        _scanner_bit(1, True),
    ),
)

PSS_OPERATION_MODE_AUTO = 3  # pilz_robots' operation modes: 1 T1, 2 T2, 3 AUTO
PSS_API_VERSION = 2  # the version pilz_robots' adapters require of this spec
PSS_BASE = 970
PSS_REGISTERS: tuple[Entry, ...] = (
    Entry(
        970,
        "OPERATION_MODE",
        "3 = AUTO (the cell runs in automatic; no T1/T2 here)",
        lambda v: PSS_OPERATION_MODE_AUTO,
    ),
    Entry(
        973, "BRAKETEST_REQUEST", "0 = no brake test requested (the UR controller does its own)", lambda v: 0
    ),
    Entry(
        974,
        "STO",
        "1 = the robot may run (SF_OutControl enabled), 0 = stop (pilz_robots then holds and "
        "disables the drives)",
        lambda v: int(v.out.robot_enable and not (v.out.stop and v.out.stop_category < 2)),
    ),
    Entry(977, "VERSION", "API version of the spec: 2", lambda v: PSS_API_VERSION),
)
PSS_COUNT = 8  # 970..977; the addresses in between read 0


def register_values(entries: tuple[Entry, ...], view: View) -> dict[int, int]:
    return {entry.address: entry.encode(view) for entry in entries}
