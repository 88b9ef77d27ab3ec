"""The PSENscan codec against frames built by hand from the documented layout, and round trips."""

from __future__ import annotations

import contextlib
import math
import struct
import zlib

import pytest
from hypothesis import given
from hypothesis import strategies as st

from plc_runtime.io.psenscan.codec import (
    AngleRange,
    DiagnosticBit,
    IoPinData,
    MonitoringFrame,
    PsenscanCrcError,
    PsenscanDecodeError,
    Reply,
    StartRequest,
    decode_control,
    decode_monitoring_frame,
    decode_reply,
    decode_start_request,
    encode_monitoring_frame,
    encode_reply,
    encode_start_request,
    encode_stop_request,
)

FIXED = bytes.fromhex("00000000ca0000000000000005000000") + b"\x00" + struct.pack("<hh", 1500, 10)


def test_stop_request_matches_the_crc_of_a_captured_one() -> None:
    data = encode_stop_request()
    assert len(data) == 20
    assert data[:4] == bytes([0x28, 0xEC, 0xFB, 0x39])  # the driver's test quotes this from Wireshark
    assert data[4:16] == bytes(12) and data[16:] == bytes([0x36, 0, 0, 0])
    assert decode_control(data) is None


def test_start_request_layout_by_hand() -> None:
    data = encode_start_request(StartRequest("192.168.0.50", 55115, sequence=7))
    assert len(data) == 58
    assert struct.unpack_from("<I", data, 0)[0] == zlib.crc32(data[4:])
    assert struct.unpack_from("<I", data, 4)[0] == 7  # sequence number
    assert data[8:16] == bytes(8)  # reserved
    assert struct.unpack_from("<I", data, 16)[0] == 0x35  # opcode
    assert data[20:24] == bytes([192, 168, 0, 50])  # host IP, network order
    assert struct.unpack_from("<H", data, 24)[0] == 55115  # host data port
    # enable masks: device, intensities, point in safety, zone set, I/O, scan counter, encoder, diag
    assert list(data[26:34]) == [8, 0, 0, 8, 8, 8, 0, 0]
    assert struct.unpack_from("<3h", data, 34) == (0, 2751, 10)  # master range, end one past
    assert data[40:58] == bytes(18)  # three subscribers unused


def test_start_request_round_trip_and_crc_check() -> None:
    request = StartRequest(
        "10.0.0.1",
        2001,
        3,
        intensities_enabled=8,
        diagnostics_enabled=8,
        master=AngleRange(100, 2601, 5),
        subscribers=(AngleRange(1, 2, 3), AngleRange(), AngleRange(4, 5, 6)),
    )
    data = encode_start_request(request)
    assert decode_start_request(data) == request
    broken = bytearray(data)
    broken[30] ^= 0x01
    with pytest.raises(PsenscanCrcError):
        decode_start_request(bytes(broken))
    with pytest.raises(PsenscanDecodeError, match="58"):
        decode_start_request(data[:-1])


def test_reply_by_hand_and_round_trip() -> None:
    body = struct.pack("<III", 0, 0x35, 0xEB)
    data = struct.pack("<I", zlib.crc32(body)) + body
    reply = decode_reply(data)
    assert reply == Reply(0x35, 0xEB) and not reply.accepted
    assert encode_reply(reply) == data
    with pytest.raises(PsenscanCrcError):
        decode_reply(bytes(4) + body)


def test_frame_without_measurements_by_hand() -> None:
    data = (
        FIXED
        + bytes([0x02])
        + struct.pack("<H", 5)
        + struct.pack("<I", 0x0661FC)  # scan counter, length 4 + 1
        + bytes([0x05, 0x01, 0x00])  # measurements: none
        + bytes([0x09, 0x00, 0x00, 0x00])  # end of frame
    )
    frame = decode_monitoring_frame(data)
    assert (frame.from_tenth_deg, frame.resolution_tenth_deg, frame.scan_counter) == (1500, 10, 0x0661FC)
    assert frame.measurements_m == () and frame.io is None and frame.zone_set is None
    assert encode_monitoring_frame(frame) == data


def test_frame_with_io_zone_set_measurements_by_hand() -> None:
    physical = bytes(42)
    # logical bytes 0..3 unused; byte 4 bit 7 = "Zone Set Switching Input 2" (driver: io_constants.h)
    logical = bytes(4) + bytes([0b1000_0000, 0, 0, 0])
    outputs = bytes([0b0100_0001, 0, 0, 0b0001_0000])  # safety 1 intrusion, warning 1, reference points
    io_payload = physical + bytes(4) + logical + bytes(4) + outputs
    data = (
        FIXED
        + bytes([0x02])
        + struct.pack("<HI", 5, 42)
        + bytes([0x03])
        + struct.pack("<HB", 2, 1)  # zone set 1
        + bytes([0x01])
        + struct.pack("<H", len(io_payload) + 1)
        + io_payload
        + bytes([0x05])
        + struct.pack("<H", 7)
        + struct.pack("<3H", 1234, 59956, 40)
        + bytes([0x06])
        + struct.pack("<H", 5)
        + struct.pack("<2H", 0xC000 | 77, 12)
        + bytes([0x09, 0, 0, 0])
    )
    frame = decode_monitoring_frame(data)
    assert frame.zone_set == 1 and frame.scan_counter == 42
    assert frame.measurements_m == (1.234, math.inf, 0.04)
    assert frame.intensities == (77, 12)  # channel bits dropped
    io = frame.io
    assert io is not None
    assert io.safety_intrusion(0) and not io.safety_intrusion(1) and not io.safety_intrusion(2)
    assert io.warning_intrusion(0) and not io.warning_intrusion(1)
    assert io.zone_bits == 2 and io.reference_points_violation


def test_diagnostics_field_by_hand() -> None:
    diag = bytearray(40)
    diag[4 + 2] = 0b0000_0001  # master, byte 2 bit 0
    diag[4 + 9 * 2 + 4] = 0b0000_1000  # subscriber 2, byte 4 bit 3
    data = FIXED + bytes([0x04]) + struct.pack("<H", 41) + bytes(diag) + bytes([0x05, 1, 0, 0x09, 0, 0, 0])
    frame = decode_monitoring_frame(data)
    assert frame.diagnostics == (DiagnosticBit(0, 2, 0), DiagnosticBit(2, 4, 3))
    assert encode_monitoring_frame(frame) == data


def test_io_pin_data_at_the_driver_offsets_by_hand() -> None:
    """The I/O field as the driver's capture has it (udp_frame_dumps.h, WithIntensitiesAndDiagnostics): id
    0x01 at frame byte 21, length 0x003f, payload from byte 24; logical inputs at payload 46..53, outputs
    at 58..61. Values here: "Zone Set Switching Input 1" (logical byte 4 bit 6) and 3, 8 (byte 5 bits 0, 5);
    outputs 0x55 = Safety 1, 2, 3 and Warning 1 intrusion."""
    payload = bytearray(62)
    payload[46 + 4] = 0b0100_0000
    payload[46 + 5] = 0b0010_0001
    payload[58] = 0x55
    payload[58 + 3] = 0b0001_0000  # "REFERENCE POINTS VIOLATION"
    data = FIXED + bytes([0x01, 0x3F, 0x00]) + bytes(payload) + bytes([0x05, 0x01, 0x00, 0x09, 0, 0, 0])
    assert data[21] == 0x01 and len(FIXED) == 21
    frame = decode_monitoring_frame(data)
    io = frame.io
    assert io is not None
    assert [io.safety_intrusion(i) for i in range(3)] == [True, True, True]
    assert [io.warning_intrusion(i) for i in range(2)] == [True, False]
    assert not io.interlock(0) and not io.interlock(1)
    assert io.zone_bits == 0b1000_0101 and io.reference_points_violation
    assert IoPinData.from_states([True] * 3, [True, False], zone_bits=0b1000_0101).logical_input == bytes(
        payload[46:54]
    )
    assert encode_monitoring_frame(frame) == data


@pytest.mark.parametrize("n", range(8))
def test_zone_switching_inputs_are_logical_bytes_4_and_5(n: int) -> None:
    logical = IoPinData.from_states(zone_bits=1 << n).logical_input
    assert logical[:4] == bytes(4) and logical[6:] == bytes(2)  # unused / not zone inputs
    assert logical[4:6] == (bytes([0x40 << n, 0]) if n < 2 else bytes([0, 1 << (n - 2)]))


@pytest.mark.parametrize(
    ("data", "rule"),
    [
        (FIXED[:10], "fixed"),
        (FIXED + bytes([0x0A, 0x01, 0x00, 0x09, 0, 0, 0]), "unknown"),
        (FIXED + bytes([0x05, 0xCF, 0xFF, 0x09, 0, 0, 0]), "claims"),
        (FIXED + bytes([0x02, 0x06, 0x00]) + bytes(5) + bytes([0x09, 0, 0, 0]), "scan counter"),
        (FIXED + bytes([0x05, 0x00, 0x00]), "end-of-frame"),
        (bytes.fromhex("00000000cb000000") + FIXED[8:] + bytes([0x09, 0, 0, 0]), "opcode"),
        (FIXED + bytes([0x05, 0x04, 0x00, 1, 2, 3, 0x09, 0, 0, 0]), "odd"),
    ],
)
def test_malformed_frames_name_the_rule(data: bytes, rule: str) -> None:
    with pytest.raises(PsenscanDecodeError, match=rule):
        decode_monitoring_frame(data)


distances = st.one_of(st.just(math.inf), st.integers(0, 59000).map(lambda mm: mm / 1000.0))


@given(
    counter=st.integers(0, 2**32 - 1),
    zone=st.integers(0, 255),
    safety=st.lists(st.booleans(), max_size=3),
    warning=st.lists(st.booleans(), max_size=2),
    measurements=st.lists(distances, max_size=600),
    intensities=st.lists(st.integers(0, 0x3FFF), max_size=50),
    from_deg=st.integers(-3000, 3000),
)
def test_monitoring_round_trip(
    counter: int,
    zone: int,
    safety: list[bool],
    warning: list[bool],
    measurements: list[float],
    intensities: list[int],
    from_deg: int,
) -> None:
    frame = MonitoringFrame(
        scanner_id=0,
        from_tenth_deg=from_deg,
        resolution_tenth_deg=1,
        scan_counter=counter,
        zone_set=zone,
        io=IoPinData.from_states(safety, warning, zone_bits=zone),
        measurements_m=tuple(measurements),
        intensities=tuple(intensities),
        diagnostics=(DiagnosticBit(1, 0, 7),),
    )
    assert decode_monitoring_frame(encode_monitoring_frame(frame)) == frame


@given(st.binary(max_size=200))
def test_any_bytes_decode_or_raise_the_protocol_error(data: bytes) -> None:
    for decode in (decode_monitoring_frame, decode_control, decode_reply):
        with contextlib.suppress(PsenscanDecodeError):
            decode(data)
