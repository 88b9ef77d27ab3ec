"""The PSENscan UDP protocol as bytes: start and stop requests, the scanner's reply, monitoring frames.

Sans-IO: ``encode_*`` turn a message into the bytes of one datagram, ``decode_*`` turn the bytes of
one datagram into a message or raise ``PsenscanDecodeError`` (``PsenscanCrcError`` for a checksum
that does not match). Layouts as Pilz's open-source driver (psen_scan_v2, its ``standalone/``
library) documents them; every integer is little endian except the host IP of the start request
(network order). The layouts, field by field, are in docs/psenscan.md.
"""

from __future__ import annotations

import ipaddress
import math
import struct
import zlib
from collections.abc import Sequence
from dataclasses import dataclass, field

OPCODE_START = 0x35
OPCODE_STOP = 0x36
OPCODE_MONITORING = 0xCA
RESULT_ACCEPTED = 0x00
RESULT_REFUSED = 0xEB
WORKING_MODE_ONLINE = 0x00
TRANSACTION_MONITORING = 0x05

START_REQUEST_BYTES = 58
STOP_REQUEST_BYTES = 20
REPLY_BYTES = 16
MASTER_ONLY = 0b00001000  # the enable masks of the start request: bit 3 = the master device

# additional fields of a monitoring frame: the driver's enum AdditionalFieldHeaderID
# (standalone/include/psen_scan_v2_standalone/data_conversion_layer/monitoring_frame_deserialization.h);
# 0x01 (io_pin_data) from the capture in standalone/test/include/.../communication_layer/udp_frame_dumps.h
# (WithIntensitiesAndDiagnostics: byte 21 = 0x01, length 0x003f = 62 + 1). docs/psenscan.md has the details.
FIELD_IO_PIN_DATA = 0x01
FIELD_SCAN_COUNTER = 0x02
FIELD_ZONE_SET = 0x03
FIELD_DIAGNOSTICS = 0x04
FIELD_MEASUREMENTS = 0x05
FIELD_INTENSITIES = 0x06
FIELD_END_OF_FRAME = 0x09

FIXED_FIELDS_BYTES = 21
NO_SIGNAL_ARRIVED = 59956  # a distance value: no echo (decoded as math.inf)
SIGNAL_TOO_LATE = 59958
INTENSITY_MASK = 0b0011_1111_1111_1111  # the top two bits of an intensity are channel bits

# I/O pin data (the driver's io_constants.h RAW_CHUNK_*_IN_BYTES, read in this order by io::deserializePins in
# standalone/src/data_conversion_layer/monitoring_frame_deserialization.cpp): three (reserved 4 + physical
# inputs 10) chunks, reserved 4 + logical inputs 8, reserved 4 + outputs 4 = 62 bytes
IO_PHYSICAL_BYTES = 3 * (4 + 10)
IO_LOGICAL_INPUT_BYTES = 8
IO_OUTPUT_BYTES = 4
IO_PIN_DATA_BYTES = IO_PHYSICAL_BYTES + 4 + IO_LOGICAL_INPUT_BYTES + 4 + IO_OUTPUT_BYTES
IO_LOGICAL_INPUT_AT = IO_PHYSICAL_BYTES + 4  # 46: offset of the logical inputs in the payload
IO_OUTPUT_AT = IO_LOGICAL_INPUT_AT + IO_LOGICAL_INPUT_BYTES + 4  # 58: offset of the outputs
# diagnostics: 4 unused bytes, then 9 bytes per device (master, subscriber 1..3)
DIAGNOSTIC_OFFSET_BYTES = 4
DIAGNOSTIC_DEVICE_BYTES = 9
DIAGNOSTIC_DEVICES = 4
DIAGNOSTICS_BYTES = DIAGNOSTIC_OFFSET_BYTES + DIAGNOSTIC_DEVICE_BYTES * DIAGNOSTIC_DEVICES

# output byte 0 of the I/O pin data: bit -> meaning (the scanner's own field evaluation), the driver's
# io_constants.h OUTPUT_BITS row 0 (bit 5 unused); byte 3 bit 4 "REFERENCE POINTS VIOLATION" (row 3)
SAFETY_INTRUSION_BITS = (0, 2, 4)  # "Safety 1/2/3 intrusion"
INTERLOCK_BITS = (1, 3)  # "INTERLOCK 1/2"
WARNING_INTRUSION_BITS = (6, 7)  # "Warning 1/2 intrusion"
REFERENCE_POINTS_BYTE, REFERENCE_POINTS_BIT = 3, 4
# logical input (byte, bit) of "Zone Set Switching Input 1" .. "8": io_constants.h LOGICAL_INPUT_BITS
# (rows 4 and 5; logical input bytes 0..3 are all unused)
ZONE_SWITCHING_INPUTS = ((4, 6), (4, 7), (5, 0), (5, 1), (5, 2), (5, 3), (5, 4), (5, 5))


class PsenscanDecodeError(ValueError):
    """A datagram that is not a valid message of the protocol; the message says which rule it broke."""


class PsenscanCrcError(PsenscanDecodeError):
    """The datagram's CRC-32 does not match its content."""


def crc32(data: bytes) -> int:
    """CRC-32 (the IEEE 802.3 polynomial, reflected, as boost's crc_32_type and zlib compute it)."""
    return zlib.crc32(data) & 0xFFFFFFFF


def _checked(data: bytes, size: int, what: str) -> bytes:
    if len(data) != size:
        raise PsenscanDecodeError(f"{what}: {len(data)} bytes, the protocol's {what} has {size}")
    (crc,) = struct.unpack_from("<I", data)
    if crc != crc32(data[4:]):
        raise PsenscanCrcError(
            f"{what}: CRC 0x{crc:08x} does not match the content (0x{crc32(data[4:]):08x})"
        )
    return data[4:]


# -- start request ------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class AngleRange:
    """A scan range in tenths of a degree of the scanner's own angle (0 .. 2750 on a PSEN sc M 5.5)."""

    start_tenth_deg: int = 0
    end_tenth_deg: int = 0
    resolution_tenth_deg: int = 0


@dataclass(frozen=True, slots=True)
class StartRequest:
    """Host -> scanner control port: start sending monitoring frames to ``host_ip:host_data_port``."""

    host_ip: str
    host_data_port: int
    sequence: int = 0
    device_enabled: int = MASTER_ONLY
    intensities_enabled: int = 0
    point_in_safety_enabled: int = 0
    active_zone_set_enabled: int = MASTER_ONLY
    io_pin_data_enabled: int = MASTER_ONLY
    scan_counter_enabled: int = MASTER_ONLY
    speed_encoder_enabled: int = 0
    diagnostics_enabled: int = 0
    master: AngleRange = field(default_factory=lambda: AngleRange(0, 2751, 10))
    subscribers: tuple[AngleRange, AngleRange, AngleRange] = (AngleRange(), AngleRange(), AngleRange())


_START = struct.Struct("<IQI4sH8B3h9h")  # after the CRC: 54 bytes


def encode_start_request(request: StartRequest) -> bytes:
    ranges: list[int] = []
    for r in request.subscribers:
        ranges += [r.start_tenth_deg, r.end_tenth_deg, r.resolution_tenth_deg]
    body = _START.pack(
        request.sequence,
        0,
        OPCODE_START,
        ipaddress.IPv4Address(request.host_ip).packed,
        request.host_data_port,
        request.device_enabled,
        request.intensities_enabled,
        request.point_in_safety_enabled,
        request.active_zone_set_enabled,
        request.io_pin_data_enabled,
        request.scan_counter_enabled,
        request.speed_encoder_enabled,
        request.diagnostics_enabled,
        request.master.start_tenth_deg,
        request.master.end_tenth_deg,
        request.master.resolution_tenth_deg,
        *ranges,
    )
    return struct.pack("<I", crc32(body)) + body


def decode_start_request(data: bytes) -> StartRequest:
    body = _checked(data, START_REQUEST_BYTES, "start request")
    values = _START.unpack(body)
    sequence, _reserved, opcode, ip, port = values[:5]
    if opcode != OPCODE_START:
        raise PsenscanDecodeError(f"start request: opcode 0x{opcode:02x}, expected 0x{OPCODE_START:02x}")
    masks = values[5:13]
    m = values[13:16]
    s = values[16:25]
    return StartRequest(
        host_ip=str(ipaddress.IPv4Address(ip)),
        host_data_port=port,
        sequence=sequence,
        device_enabled=masks[0],
        intensities_enabled=masks[1],
        point_in_safety_enabled=masks[2],
        active_zone_set_enabled=masks[3],
        io_pin_data_enabled=masks[4],
        scan_counter_enabled=masks[5],
        speed_encoder_enabled=masks[6],
        diagnostics_enabled=masks[7],
        master=AngleRange(*m),
        subscribers=(AngleRange(*s[0:3]), AngleRange(*s[3:6]), AngleRange(*s[6:9])),
    )


# -- stop request and reply ---------------------------------------------------------------------
def encode_stop_request() -> bytes:
    body = bytes(12) + struct.pack("<I", OPCODE_STOP)
    return struct.pack("<I", crc32(body)) + body


def decode_stop_request(data: bytes) -> None:
    body = _checked(data, STOP_REQUEST_BYTES, "stop request")
    (opcode,) = struct.unpack_from("<I", body, 12)
    if opcode != OPCODE_STOP:
        raise PsenscanDecodeError(f"stop request: opcode 0x{opcode:02x}, expected 0x{OPCODE_STOP:02x}")


@dataclass(frozen=True, slots=True)
class Reply:
    """Scanner -> host: the answer to a start (0x35) or stop (0x36) request."""

    opcode: int
    result: int = RESULT_ACCEPTED

    @property
    def accepted(self) -> bool:
        return self.result == RESULT_ACCEPTED


def encode_reply(reply: Reply) -> bytes:
    body = struct.pack("<III", 0, reply.opcode, reply.result)
    return struct.pack("<I", crc32(body)) + body


def decode_reply(data: bytes) -> Reply:
    body = _checked(data, REPLY_BYTES, "reply")
    _reserved, opcode, result = struct.unpack("<III", body)
    if opcode not in (OPCODE_START, OPCODE_STOP):
        raise PsenscanDecodeError(f"reply: opcode 0x{opcode:02x} is neither start nor stop")
    return Reply(opcode, result)


def decode_control(data: bytes) -> StartRequest | None:
    """A datagram on the scanner's control port: a start request, or None for a stop request."""
    if len(data) == START_REQUEST_BYTES:
        return decode_start_request(data)
    if len(data) == STOP_REQUEST_BYTES:
        decode_stop_request(data)
        return None
    raise PsenscanDecodeError(
        f"control datagram of {len(data)} bytes: a start request has {START_REQUEST_BYTES}, "
        f"a stop request {STOP_REQUEST_BYTES}"
    )


# -- monitoring frames --------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class IoPinData:
    """The I/O pin data field: raw physical inputs, logical inputs (zone set switching inputs, muting,
    override, reset, restart) and outputs (the scanner's own intrusion and interlock states)."""

    physical: bytes = bytes(IO_PHYSICAL_BYTES)
    logical_input: bytes = bytes(IO_LOGICAL_INPUT_BYTES)
    output: bytes = bytes(IO_OUTPUT_BYTES)

    def __post_init__(self) -> None:
        sizes = ((self.physical, IO_PHYSICAL_BYTES), (self.logical_input, IO_LOGICAL_INPUT_BYTES))
        if any(len(b) != n for b, n in (*sizes, (self.output, IO_OUTPUT_BYTES))):
            raise PsenscanDecodeError("I/O pin data: chunk sizes must be 42 / 8 / 4 bytes")

    def _out(self, bit: int) -> bool:
        return bool(self.output[0] >> bit & 1)

    def safety_intrusion(self, index: int) -> bool:
        """Safety field ``index`` (0..2) is intruded: the OSSD-equivalent state is OFF."""
        return self._out(SAFETY_INTRUSION_BITS[index])

    def warning_intrusion(self, index: int) -> bool:
        return self._out(WARNING_INTRUSION_BITS[index])

    def interlock(self, index: int) -> bool:
        return self._out(INTERLOCK_BITS[index])

    @property
    def zone_bits(self) -> int:
        """The zone set switching inputs 1..8 as bits 0..7 (logical input bytes 4 and 5)."""
        return sum(
            (self.logical_input[byte] >> bit & 1) << n for n, (byte, bit) in enumerate(ZONE_SWITCHING_INPUTS)
        )

    @property
    def reference_points_violation(self) -> bool:
        return bool(self.output[REFERENCE_POINTS_BYTE] >> REFERENCE_POINTS_BIT & 1)

    @classmethod
    def from_states(
        cls,
        safety: Sequence[bool] = (),
        warning: Sequence[bool] = (),
        interlock: Sequence[bool] = (),
        zone_bits: int = 0,
    ) -> IoPinData:
        """Build the field from intrusion states (True = intruded); at most 3 safety, 2 warning fields.

        ``zone_bits`` bit n sets "Zone Set Switching Input n+1" (``ZONE_SWITCHING_INPUTS``)."""
        byte = 0
        for bits, states in (
            (SAFETY_INTRUSION_BITS, safety),
            (WARNING_INTRUSION_BITS, warning),
            (INTERLOCK_BITS, interlock),
        ):
            if len(states) > len(bits):
                raise ValueError(f"the protocol carries at most {len(bits)} such fields, got {len(states)}")
            for bit, state in zip(bits, states, strict=False):
                byte |= int(bool(state)) << bit
        logical = bytearray(IO_LOGICAL_INPUT_BYTES)
        for n, (at, bit) in enumerate(ZONE_SWITCHING_INPUTS):
            logical[at] |= (zone_bits >> n & 1) << bit
        return cls(logical_input=bytes(logical), output=bytes([byte, 0, 0, 0]))


@dataclass(frozen=True, slots=True)
class DiagnosticBit:
    """One set bit of the diagnostics field: device (0 master, 1..3 subscribers), byte 0..8, bit 0..7."""

    device: int
    byte: int
    bit: int


@dataclass(frozen=True, slots=True)
class MonitoringFrame:
    """Scanner data port -> host: one part of a revolution and the state that goes with it.

    ``from_tenth_deg`` is the angle of the first measurement, ``resolution_tenth_deg`` the step;
    distances in m (``math.inf``: no echo), intensities without their channel bits.
    """

    scanner_id: int = 0
    from_tenth_deg: int = 0
    resolution_tenth_deg: int = 10
    scan_counter: int | None = None
    zone_set: int | None = None
    io: IoPinData | None = None
    measurements_m: tuple[float, ...] = ()
    intensities: tuple[int, ...] = ()
    diagnostics: tuple[DiagnosticBit, ...] | None = None
    device_status: int = 0


def _field_header(field_id: int, payload_bytes: int) -> bytes:
    # the length counts one byte more than the payload (the driver subtracts one on reading)
    return struct.pack("<BH", field_id, payload_bytes + 1)


def _distance_word(distance_m: float) -> int:
    if not math.isfinite(distance_m):
        return NO_SIGNAL_ARRIVED
    return min(max(round(distance_m * 1000.0), 0), NO_SIGNAL_ARRIVED - 1)


def encode_monitoring_frame(frame: MonitoringFrame) -> bytes:
    parts = [
        struct.pack(
            "<IIIIBhh",
            frame.device_status,
            OPCODE_MONITORING,
            WORKING_MODE_ONLINE,
            TRANSACTION_MONITORING,
            frame.scanner_id,
            frame.from_tenth_deg,
            frame.resolution_tenth_deg,
        )
    ]
    if frame.scan_counter is not None:
        parts += [_field_header(FIELD_SCAN_COUNTER, 4), struct.pack("<I", frame.scan_counter & 0xFFFFFFFF)]
    if frame.zone_set is not None:
        parts += [_field_header(FIELD_ZONE_SET, 1), struct.pack("<B", frame.zone_set)]
    if frame.io is not None:
        io = frame.io
        chunks = [io.physical, bytes(4), io.logical_input, bytes(4), io.output]
        parts += [_field_header(FIELD_IO_PIN_DATA, IO_PIN_DATA_BYTES), *chunks]
    if frame.diagnostics is not None:
        raw = bytearray(DIAGNOSTICS_BYTES)
        for d in frame.diagnostics:
            raw[DIAGNOSTIC_OFFSET_BYTES + d.device * DIAGNOSTIC_DEVICE_BYTES + d.byte] |= 1 << d.bit
        parts += [_field_header(FIELD_DIAGNOSTICS, DIAGNOSTICS_BYTES), bytes(raw)]
    words = [_distance_word(m) for m in frame.measurements_m]
    parts += [_field_header(FIELD_MEASUREMENTS, 2 * len(words)), struct.pack(f"<{len(words)}H", *words)]
    if frame.intensities:
        values = [int(v) & INTENSITY_MASK for v in frame.intensities]
        parts += [_field_header(FIELD_INTENSITIES, 2 * len(values)), struct.pack(f"<{len(values)}H", *values)]
    parts.append(bytes([FIELD_END_OF_FRAME, 0, 0, 0]))
    return b"".join(parts)


def _distance_m(word: int) -> float:
    return math.inf if word in (NO_SIGNAL_ARRIVED, SIGNAL_TOO_LATE) else word / 1000.0


def decode_monitoring_frame(data: bytes) -> MonitoringFrame:
    """One monitoring datagram; every field checked against its documented size."""
    if len(data) < FIXED_FIELDS_BYTES:
        raise PsenscanDecodeError(
            f"monitoring frame: {len(data)} bytes, shorter than its {FIXED_FIELDS_BYTES} fixed bytes"
        )
    status, opcode, mode, transaction, scanner_id, from_theta, resolution = struct.unpack_from(
        "<IIIIBhh", data
    )
    if opcode != OPCODE_MONITORING:
        raise PsenscanDecodeError(
            f"monitoring frame: opcode 0x{opcode:02x}, expected 0x{OPCODE_MONITORING:02x}"
        )
    if mode != WORKING_MODE_ONLINE or transaction != TRANSACTION_MONITORING:
        raise PsenscanDecodeError(
            f"monitoring frame: working mode {mode} / transaction {transaction}, expected online (0) / 5"
        )
    if scanner_id > 3:
        raise PsenscanDecodeError(f"monitoring frame: scanner id {scanner_id}, at most 3")
    values: dict[str, object] = {}
    offset = FIXED_FIELDS_BYTES
    while True:
        if offset + 3 > len(data):
            raise PsenscanDecodeError("monitoring frame: ends without its end-of-frame field")
        field_id, length = struct.unpack_from("<BH", data, offset)
        offset += 3
        if field_id == FIELD_END_OF_FRAME:
            break
        size = length - 1 if length > 0 else 0
        if length >= len(data) or offset + size > len(data):
            raise PsenscanDecodeError(
                f"monitoring frame: field 0x{field_id:02x} claims {size} bytes, the datagram has "
                f"{len(data) - offset} left"
            )
        payload = data[offset : offset + size]
        offset += size
        _decode_field(field_id, payload, values)
    return MonitoringFrame(
        scanner_id=scanner_id,
        from_tenth_deg=from_theta,
        resolution_tenth_deg=resolution,
        device_status=status,
        **values,  # type: ignore[arg-type]
    )


def _expect(field_name: str, payload: bytes, size: int) -> None:
    if len(payload) != size:
        raise PsenscanDecodeError(
            f"monitoring frame: {field_name} field of {len(payload)} bytes, must be {size}"
        )


def _decode_field(field_id: int, payload: bytes, values: dict[str, object]) -> None:
    if field_id == FIELD_SCAN_COUNTER:
        _expect("scan counter", payload, 4)
        values["scan_counter"] = struct.unpack("<I", payload)[0]
    elif field_id == FIELD_ZONE_SET:
        _expect("zone set", payload, 1)
        values["zone_set"] = payload[0]
    elif field_id == FIELD_IO_PIN_DATA:
        _expect("I/O pin data", payload, IO_PIN_DATA_BYTES)
        values["io"] = IoPinData(
            payload[:IO_PHYSICAL_BYTES],
            payload[IO_LOGICAL_INPUT_AT : IO_LOGICAL_INPUT_AT + IO_LOGICAL_INPUT_BYTES],
            payload[IO_OUTPUT_AT : IO_OUTPUT_AT + IO_OUTPUT_BYTES],
        )
    elif field_id == FIELD_DIAGNOSTICS:
        _expect("diagnostics", payload, DIAGNOSTICS_BYTES)
        bits = []
        for device in range(DIAGNOSTIC_DEVICES):
            for byte in range(DIAGNOSTIC_DEVICE_BYTES):
                raw = payload[DIAGNOSTIC_OFFSET_BYTES + device * DIAGNOSTIC_DEVICE_BYTES + byte]
                bits += [DiagnosticBit(device, byte, bit) for bit in range(8) if raw >> bit & 1]
        values["diagnostics"] = tuple(bits)
    elif field_id in (FIELD_MEASUREMENTS, FIELD_INTENSITIES):
        if len(payload) % 2:
            raise PsenscanDecodeError(
                f"monitoring frame: field 0x{field_id:02x} has an odd length {len(payload)}"
            )
        words = struct.unpack(f"<{len(payload) // 2}H", payload)
        if field_id == FIELD_MEASUREMENTS:
            values["measurements_m"] = tuple(_distance_m(w) for w in words)
        else:
            values["intensities"] = tuple(w & INTENSITY_MASK for w in words)
    else:
        raise PsenscanDecodeError(f"monitoring frame: unknown additional field id 0x{field_id:02x}")
