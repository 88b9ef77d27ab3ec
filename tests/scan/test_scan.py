"""ScanExecutor on the virtual clock: exact times, determinism, overruns and the latched watchdog."""

from __future__ import annotations

from pathlib import Path

from plc_runtime.config.load import load_cell
from plc_runtime.config.scenario import load_scenario
from plc_runtime.image import InputImage, OutputImage, SafetyMode
from plc_runtime.io.devices import DeviceSet
from plc_runtime.journal import JournalWriter
from plc_runtime.logic.program import CellProgram
from plc_runtime.rtde.controller import ControllerState
from plc_runtime.scan.clock import VirtualClock
from plc_runtime.scan.cycle import CellCycle
from plc_runtime.scan.executor import ScanExecutor
from plc_runtime.scan.stats import Histogram
from tests.conftest import CONFIGS

CELL = load_cell(CONFIGS / "cell.yaml")


class Recorder:
    def __init__(self, clock: VirtualClock, long_scans: dict[int, float] | None = None):
        self.clock = clock
        self.calls: list[tuple[int, int, int, bool]] = []
        self.forced: list[tuple[int, int, str]] = []
        self.long_scans = long_scans or {}

    def run_scan(self, scan: int, t_ns: int, dt_ns: int, watchdog_tripped: bool) -> None:
        self.calls.append((scan, t_ns, dt_ns, watchdog_tripped))
        if scan in self.long_scans:
            self.clock.advance(self.long_scans[scan])

    def force_safe(self, scan: int, t_ns: int, cause: str) -> None:
        self.forced.append((scan, t_ns, cause))


def test_n_scans_give_n_calls_at_exact_times() -> None:
    clock = VirtualClock()
    recorder = Recorder(clock)
    stats = ScanExecutor(clock, recorder, 0.002, 0.010, 3).run(max_scans=1000)
    assert stats.scans == len(recorder.calls) == 1000
    assert [c[1] for c in recorder.calls] == [i * 2_000_000 for i in range(1000)]
    assert all(c[2] == 2_000_000 for c in recorder.calls)
    assert stats.overruns == 0 and stats.lateness.max_ns == 0


def test_until_t_stops_at_the_duration() -> None:
    clock = VirtualClock()
    recorder = Recorder(clock)
    ScanExecutor(clock, recorder, 0.002, 0.010, 3).run(until_t_s=1.0)
    assert len(recorder.calls) == 500
    assert recorder.calls[-1][1] == 998_000_000


def test_an_overrun_skips_missed_periods_and_never_bursts() -> None:
    clock = VirtualClock()
    recorder = Recorder(clock, long_scans={10: 0.005})  # 5 ms of work in a 2 ms period
    stats = ScanExecutor(clock, recorder, 0.002, 0.010, 3).run(max_scans=20)
    assert stats.overruns == 1
    times = [c[1] for c in recorder.calls]
    # scan 10 started at 20 ms and ended at 25 ms: the releases at 22 and 24 ms are skipped
    assert times[10:12] == [20_000_000, 26_000_000]
    assert recorder.calls[11][2] == 6_000_000
    assert stats.skipped_periods == 2
    assert recorder.forced == []  # one overrun is below the sensitivity of 3


def test_consecutive_overruns_reaching_the_sensitivity_trip_the_watchdog() -> None:
    clock = VirtualClock()
    recorder = Recorder(clock, long_scans={5: 0.003, 6: 0.003, 7: 0.003})
    stats = ScanExecutor(clock, recorder, 0.002, 0.010, 3).run(max_scans=12)
    assert stats.watchdog_trips == 1
    assert recorder.forced[0][2] == "watchdog_overruns"
    assert recorder.calls[8][3] is True  # the next scan is told


def build_cycle(clock: VirtualClock, journal: JournalWriter | None = None, scenario: str | None = None):  # type: ignore[no-untyped-def]
    persons = load_scenario(scenario).persons if scenario else ()
    controller = ControllerState()
    cycle = CellCycle(CellProgram(CELL), DeviceSet(CELL, persons), controller, journal)
    return cycle, controller


class SlowProgram:
    """Wraps the cell program and makes chosen scans take long (virtual time)."""

    def __init__(self, program: CellProgram, clock: VirtualClock, long_scans: dict[int, float]):
        self.program, self.clock, self.long_scans = program, clock, long_scans

    def scan(self, image: InputImage) -> OutputImage:
        if image.scan in self.long_scans:
            self.clock.advance(self.long_scans[image.scan])
        return self.program.scan(image)


def set_reset(controller: ControllerState, level: bool) -> None:
    controller.apply(["input_bit_register_64"], [level])


def test_long_scan_trips_the_watchdog_which_latches_until_a_reset_edge(tmp_path: Path) -> None:
    clock = VirtualClock()
    journal = JournalWriter(tmp_path / "j.jsonl", threaded=False)
    cycle, controller = build_cycle(clock, journal)
    cycle.program = SlowProgram(cycle.program, clock, {50: 0.025})  # type: ignore[assignment]
    executor = ScanExecutor(clock, cycle, 0.002, 0.010, 3)
    executor.run(max_scans=50)
    assert cycle.latest is not None and cycle.latest.safety_mode is SafetyMode.NORMAL
    executor.run(max_scans=51)
    assert executor.stats.watchdog_trips == 1
    assert cycle.latest.safe_fraction == 0.0 and cycle.latest.stop  # forced at once, before any new scan
    executor.run(max_scans=300)
    assert cycle.latest.safe_fraction == 0.0 and "watchdog" in cycle.latest.active_faults  # latched
    set_reset(controller, True)  # a static TRUE held before the fault would not reset ...
    executor.run(max_scans=301)
    assert "watchdog" not in cycle.latest.active_faults  # ... but this rising edge does
    executor.run(max_scans=400)
    assert cycle.latest.safe_fraction == 1.0
    set_reset(controller, False)
    journal.close()
    lines = (tmp_path / "j.jsonl").read_text().splitlines()
    assert any(
        '"what": "fault:watchdog", "old": "clear", "new": "active", "cause": "watchdog_time"' in line
        for line in lines
    )
    assert any('"event": "command", "name": "reset"' in line for line in lines)


def test_reset_held_true_through_a_fault_does_not_clear_it() -> None:
    clock = VirtualClock()
    cycle, controller = build_cycle(clock)
    cycle.program = SlowProgram(cycle.program, clock, {20: 0.025})  # type: ignore[assignment]
    set_reset(controller, True)
    executor = ScanExecutor(clock, cycle, 0.002, 0.010, 3)
    executor.run(max_scans=200)
    assert cycle.latest is not None and "watchdog" in cycle.latest.active_faults


def run_walk_through(journal_path: Path) -> bytes:
    clock = VirtualClock()
    journal = JournalWriter(journal_path, threaded=False)
    cycle, _ = build_cycle(clock, journal, str(CONFIGS / "scenarios" / "walk_through.yaml"))
    ScanExecutor(clock, cycle, CELL.scan.period_s, 0.010, 3).run(until_t_s=25.0)
    journal.close()
    return journal_path.read_bytes()


def test_two_virtual_runs_give_byte_identical_journals(tmp_path: Path) -> None:
    first = run_walk_through(tmp_path / "a" / "journal.jsonl")
    second = run_walk_through(tmp_path / "b" / "other.jsonl")
    assert first == second
    text = first.decode()
    for expected in ('"new": "warning"', '"new": "danger"', '"new": "SAFEGUARD_STOP"', '"new": "REDUCED"'):
        assert expected in text


def test_histogram_percentiles() -> None:
    histogram = Histogram()
    for value_us in range(1, 1001):
        histogram.add(value_us * 1000)
    assert histogram.percentile_us(50) == 500
    assert histogram.percentile_us(99) == 990
    assert histogram.max_ns == 1_000_000
