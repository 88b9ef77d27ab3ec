"""The psenscan device: monitoring frames into the program's ScannerFrame, stale, problems, loopback."""

from __future__ import annotations

import math

from plc_runtime.config.cell import ScannerConfig
from plc_runtime.config.load import load_cell
from plc_runtime.image import OssdPair, ScannerFrame
from plc_runtime.io.devices import DeviceSet
from plc_runtime.io.psenscan.codec import IoPinData, MonitoringFrame, encode_monitoring_frame
from plc_runtime.io.psenscan.device import (
    PsenscanLoopback,
    PsenscanReceiver,
    encode_revolution,
    ranges_m,
)
from tests.conftest import CONFIGS


def _frame(counter: int, safety: list[bool], warning: list[bool], zone: int = 0) -> bytes:
    io = IoPinData.from_states(safety, warning)
    return encode_monitoring_frame(MonitoringFrame(scan_counter=counter, zone_set=zone, io=io))


def test_no_frame_yet_is_stale_and_occupied() -> None:
    frame = PsenscanReceiver("s", 1, 1).frame_at(5.0, 5.0)
    assert frame.capture_t_s == -math.inf
    assert frame.ossd == (OssdPair(False, False),) and frame.warning_free == (False,)


def test_intrusion_bits_become_ossd_levels_and_warning_outputs() -> None:
    receiver = PsenscanReceiver("s", 2, 2)
    receiver.receive(_frame(7, [True, False], [False, True], zone=1), stamp_s=10.0)
    frame = receiver.frame_at(3.0, 10.25)
    assert frame.ossd == (OssdPair(False, False, 7, 7), OssdPair(True, True, 7, 7))
    assert frame.warning_free == (True, False)
    assert frame.field_set == 1 and frame.frame == 7
    assert math.isclose(frame.capture_t_s, 2.75)  # its age on the stamps' clock, on the scan's clock


def test_bad_datagrams_are_counted_and_reported_at_most_once_a_second() -> None:
    receiver = PsenscanReceiver("s", 1, 1)
    good = _frame(1, [False], [False])
    zeros = bytes(58)  # opcode 0: not a monitoring frame
    for _ in range(50):
        receiver.receive(good[:-2], 0.0)  # truncated: no end of frame
        receiver.receive(b"\x00" * 3, 0.0)
    receiver.reject("crc", "bad CRC")
    assert receiver.counts["malformed"] == 100 and receiver.counts["crc"] == 1
    first = receiver.due_reports(0.0)
    assert sorted((r.problem, r.count) for r in first) == [("crc", 1), ("malformed", 100)]
    receiver.receive(zeros, 0.1)
    assert receiver.due_reports(0.5) == []  # within the second: counted, not reported
    second = receiver.due_reports(1.2)
    assert [(r.problem, r.count) for r in second] == [("malformed", 1)]
    receiver.receive(good, 1.3)
    assert receiver.frame_at(1.3, 1.3).ossd[0].level_a  # a good frame after all that still counts


def test_ranges_hit_a_leg_in_front_of_the_scanner() -> None:
    cfg = ScannerConfig(name="s", quadrant="left")  # at the origin, looking along +x, 275 degrees
    middle = round(cfg.opening_angle_deg * 10 / 2)
    distances = ranges_m(cfg, [(2.0, 0.0, 0.05)], [middle, 0])
    assert math.isclose(distances[0], 1.95, abs_tol=1e-9)
    assert distances[1] == math.inf


def test_a_revolution_splits_into_frames_with_one_counter() -> None:
    frame = ScannerFrame("s", 12, 0.0, (OssdPair(True, True),), (True,), 0)
    datagrams = encode_revolution(frame, [1.0] * 1200)
    assert len(datagrams) == 3
    receiver = PsenscanReceiver("s", 1, 1)
    for d in datagrams:
        receiver.receive(d, 0.0)
    assert receiver.frames == 3 and receiver._rounds == 1
    assert receiver.latest_scan is not None and receiver.latest_scan.from_tenth_deg == 2 * 500 * 10


def test_loopback_reports_what_the_model_reports() -> None:
    cfg = load_cell(CONFIGS / "cell.yaml")
    from plc_runtime.config.scenario import load_scenario
    from tests.conftest import DATA

    scenario = load_scenario(DATA / "fast_walk.yaml")
    direct = DeviceSet.for_scenario(cfg, scenario)
    routed = DeviceSet.for_scenario(cfg, scenario, scanner_transport="psenscan")
    assert all(isinstance(s, PsenscanLoopback) for s in routed.sources)
    seen = set()
    for k in range(0, 6000, 7):
        t = k * 0.002
        a, b = direct.sample(t), routed.sample(t)
        for x, y in zip(a.scanners, b.scanners, strict=True):
            assert [(p.level_a, p.level_b) for p in x.ossd] == [(p.level_a, p.level_b) for p in y.ossd]
            assert (x.warning_free, x.field_set, x.frame) == (y.warning_free, y.field_set, y.frame)
            seen.add((x.ossd[0].level_a, x.warning_free))
    assert len(seen) >= 3  # the person crossed the warning and the protective field
    loopbacks = [s for s in routed.sources if isinstance(s, PsenscanLoopback)]
    assert all(s.datagrams > 100 for s in loopbacks)
    assert any(
        s.receiver.latest_scan is not None
        and any(math.isfinite(m) for m in s.receiver.latest_scan.measurements_m)
        for s in loopbacks
    )
