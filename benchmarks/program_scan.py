"""Execution time of the cell program per scan: standalone (p50 / p99) and inside the running daemon.

The full program is what the shipped cell runs with its camera on: 2 scanners (OSSD pair through
SF_Equivalent and SF_ESPE, test-pulse, field-set and frame-age monitoring), the e-stop, the robot
link and SF_SafetyRequest, the fault latches, SF_OutControl, the speed law, and the camera stage
over a 32-joint skeleton and the arm's 10 capsules (every link, the tool, the payload: the closest
pair, docs/safety.md) with measured approach speed. Inputs are precomputed (a person walking
through the fields, a new skeleton frame every 15 scans, the robot moving between quadrants with
new capsules every scan, the worst case: the daemon's mirror gives new ones once per RTDE
package), so only ``program.scan`` is timed.

Rows, all measured in the same run: the floor (building the OutputImage alone, what any program
pays), the program without the camera, the full program (back to back: the program's own cost),
the full program called once per 2 ms deadline by the daemon's clock (what a periodic task sees:
caches and branch predictors go cold between scans), and the full program inside the daemon
(``plc-runtime run`` in this process, a ur_rtde receive client in another, timed around the
program's own call). Wall-clock and thread CPU time are both shown. Target: full program p99 <=
100 us standalone (under 5 % of a 2 ms scan); the whole-arm distances may cost at most 10 % of the
scan: p99 <= 200 us.
"""

from __future__ import annotations

import argparse
import contextlib
import gc
import io
import math
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from benchmarks.common import machine, table  # noqa: E402
from benchmarks.scan_lateness import attach_client  # noqa: E402
from plc_runtime.app.daemon import Daemon  # noqa: E402
from plc_runtime.config.cell import CellConfig  # noqa: E402
from plc_runtime.config.load import load_cell  # noqa: E402
from plc_runtime.image import (  # noqa: E402
    EStopFrame,
    InputImage,
    OssdPair,
    OutputImage,
    RobotGeometry,
    RobotInputs,
    SafetyMode,
    ScannerFrame,
    SkeletonFrame,
    Zone,
)
from plc_runtime.io.devices import DeviceFrames, DeviceSet  # noqa: E402
from plc_runtime.logic import kernels  # noqa: E402
from plc_runtime.logic.capsules import capsules_of, closest_m, columns_of  # noqa: E402
from plc_runtime.logic.program import CellProgram  # noqa: E402
from plc_runtime.robot.capsules import radii_m, tool_down_segments  # noqa: E402
from plc_runtime.scan.clock import MonotonicClock  # noqa: E402
from plc_runtime.scan.cycle import ScanObserver  # noqa: E402
from plc_runtime.wiring import ScanParts  # noqa: E402

PERIOD_S = 0.002
TEST_PULSE_PERIOD_S = 0.040  # the scanners' OSSD self-test pulses, channel b half a period after a
CAMERA_ON = ["camera.enabled=true", "camera.measured_human_speed=true"]


def skeleton(frame: int, t_s: float, rng: np.random.Generator) -> SkeletonFrame:
    """A standing person swaying between 0.6 m and 2.6 m in front of the robot, with 1 cm joint noise."""
    x = 1.6 + math.sin(0.5 * t_s)
    body = np.array([[x, 0.2, 0.1 + 1.7 * k / 31] for k in range(32)])
    return SkeletonFrame(
        frame=frame,
        capture_t_s=t_s,
        joints_m=body + rng.normal(0.0, 0.01, (32, 3)),
        valid=np.ones(32, dtype=bool),
    )


CELL_CFG = load_cell(ROOT / "configs" / "cell.yaml")
RADII_M = radii_m(CELL_CFG)


def geometry(t_s: float) -> RobotGeometry:
    """The arm (tool down, robot/capsules.py) with its TCP sweeping from the left quadrant to the right
    and back: TCP, wrist, elbow and the 10 capsules."""
    y = 0.3 * math.sin(0.8 * t_s)
    segments, points = tool_down_segments(CELL_CFG, np.array([0.6, y, 0.9]))
    return RobotGeometry(points_m=points, tcp_speed_mps=0.3, segments_m=segments, radii_m=RADII_M)


def scanner_frame(name: str, t_s: float, phase: float) -> ScannerFrame:
    """Free, warning, protective in turn (4 s cycle, the two scanners out of phase)."""
    step = int((t_s + phase) / 1.0) % 4
    free = step != 2
    warning_free = step in (0, 3)
    number = int(t_s / 0.030)
    pulses_a, pulses_b = int(t_s / TEST_PULSE_PERIOD_S), int(t_s / TEST_PULSE_PERIOD_S + 0.5)
    return ScannerFrame(
        name, number, number * 0.030, (OssdPair(free, free, pulses_a, pulses_b),), (warning_free,)
    )


def images(count: int, seed: int = 1) -> list[InputImage]:
    rng = np.random.default_rng(seed)
    result = []
    frame: SkeletonFrame | None = None
    for scan in range(count):
        t_s = scan * PERIOD_S
        if scan % 15 == 0:
            frame = skeleton(scan // 15, t_s, rng)
        # the robot confirms standstill (status bit 1) at once, so SF_SafetyRequest never faults
        robot = RobotInputs(
            connected=True,
            heartbeat=scan,
            target_quadrant=int(t_s / 3.0) % 2,
            status_bits=0b10,
            geometry=geometry(t_s),
        )
        result.append(
            InputImage(
                scan=scan,
                t_s=t_s,
                dt_s=PERIOD_S,
                scanners=(scanner_frame("scanner_left", t_s, 0.0), scanner_frame("scanner_right", t_s, 2.0)),
                skeleton=frame,
                estop=EStopFrame(),
                robot=robot,
            )
        )
    return result


def floor_scan(image: InputImage) -> OutputImage:
    """What any program pays: one OutputImage with every field filled."""
    return OutputImage(
        scan=image.scan,
        t_s=image.t_s,
        safe_fraction=1.0,
        stop=False,
        stop_category=-1,
        safety_mode=SafetyMode.NORMAL,
        zones=(Zone.NORMAL, Zone.NORMAL),
        robot_quadrant=0,
        zone_causes=("", ""),
        mode_cause="",
        k_s=1.0,
        closest_distance_m=math.inf,
        required_sp_m=0.0,
        fault_bits=0,
        active_faults=(),
        fault_causes=(),
        diag=(("a", 0x8000),) * 8,
        first_failing_diag=0,
        lyapunov_v=0.0,
        robot_enable=True,
        field_sets=(0, 0),
    )


def time_calls(
    scan: Callable[[InputImage], OutputImage],
    inputs: list[InputImage],
    levels: dict[str, int] | None = None,
    paced: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """(wall-clock, thread CPU time) of each call in ns; ``levels`` counts the scans by outcome (a
    sanity check that the run exercised running, reduced and stopped scans, and no fault). CPU time
    leaves out the time the OS gave to other processes. ``paced``: one call per 2 ms deadline, slept
    and spun to by the daemon's own clock, instead of back to back."""
    wall = np.empty(len(inputs), dtype=np.int64)
    cpu = np.empty(len(inputs), dtype=np.int64)
    clock, cpu_clock = time.perf_counter_ns, time.thread_time_ns
    pacer = MonotonicClock()
    deadline = pacer.now_ns()
    gc.collect()
    gc.freeze()
    for index, image in enumerate(inputs):
        if paced:
            deadline += round(PERIOD_S * 1e9)
            pacer.sleep_until_ns(deadline)
        begin, cpu_begin = clock(), cpu_clock()
        out = scan(image)
        cpu[index] = cpu_clock() - cpu_begin
        wall[index] = clock() - begin
        if levels is not None:
            key = (
                "fault"
                if out.active_faults
                else "stop"
                if out.stop
                else "full"
                if out.safe_fraction == 1.0
                else "reduced"
            )
            levels[key] = levels.get(key, 0) + 1
    gc.unfreeze()
    return wall, cpu


def row(name: str, durations_ns: tuple[np.ndarray, np.ndarray], floor_p99_us: float | None) -> list[object]:
    us, cpu_us = durations_ns[0] / 1e3, durations_ns[1] / 1e3
    p50, p99, p999 = (float(np.percentile(us, q)) for q in (50, 99, 99.9))
    cpu_p50, cpu_p99 = (float(np.percentile(cpu_us, q)) for q in (50, 99))
    ratio = f"{p99 / floor_p99_us:.1f}x" if floor_p99_us else "1x"
    return [
        name,
        len(us),
        p50,
        p99,
        p999,
        float(us.max()),
        cpu_p50,
        cpu_p99,
        ratio,
        f"{100 * p99 / (PERIOD_S * 1e6):.1f} %",
    ]


class TimedProgram:
    """The daemon's program, timed around its own call; the robot client is played by a moving
    geometry written into the image before the timer starts."""

    def __init__(self, program: CellProgram):
        self.program = program
        self.cfg = program.cfg  # what the daemon's cycle reads of its program
        self.durations: list[int] = []
        self.cpu: list[int] = []
        self.faulted = 0

    def scan(self, image: InputImage) -> OutputImage:
        robot = replace(
            image.robot,
            connected=True,
            heartbeat_age_s=0.0,
            target_quadrant=0,
            status_bits=0b10,
            geometry=geometry(image.t_s),
        )
        image = replace(image, robot=robot)
        begin, cpu_begin = time.perf_counter_ns(), time.thread_time_ns()
        out = self.program.scan(image)
        self.cpu.append(time.thread_time_ns() - cpu_begin)
        self.durations.append(time.perf_counter_ns() - begin)
        self.faulted += bool(out.active_faults)
        return out


class CameraDevices:
    """The daemon's devices plus a skeleton frame every 1/30 s (the devices issue brings the real camera)."""

    def __init__(self, devices: DeviceSet):
        self.devices = devices
        self.rng = np.random.default_rng(2)
        self.frame: SkeletonFrame | None = None

    def sample(self, t_s: float, outputs: OutputImage | None = None) -> DeviceFrames:
        number = int(t_s * 30.0)
        if self.frame is None or self.frame.frame != number:
            self.frame = skeleton(number, number / 30.0, self.rng)
        return replace(self.devices.sample(t_s, outputs), skeleton=self.frame)


def in_daemon(cfg: CellConfig, duration_s: float, host: str) -> tuple[np.ndarray, np.ndarray]:
    clients = []
    timed: list[TimedProgram] = []

    def on_serving(port: int) -> None:
        clients.append(attach_client(host, max(1.0, duration_s - 2.0)))

    def instrument(parts: ScanParts) -> list[ScanObserver]:
        """The daemon's scan as composed, its program timed and its devices given a camera."""
        timed.append(TimedProgram(parts.cell.program))
        parts.cell.program = timed[0]  # type: ignore[assignment]
        parts.cell.devices = CameraDevices(parts.cell.devices)  # type: ignore[assignment]
        return []

    daemon = Daemon(
        cfg,
        journal_path=str(ROOT / "out" / "bench_program_journal.jsonl"),
        duration_s=duration_s,
        out=io.StringIO(),
        observers=instrument,
    )
    daemon.run(install_signals=False, on_serving=on_serving)
    for client in clients:
        client.communicate(timeout=30)
    return np.array(timed[0].durations[1:], dtype=np.int64), np.array(timed[0].cpu[1:], dtype=np.int64)


@contextlib.contextmanager
def numpy_path() -> Iterator[None]:
    """The kernels as if numba were not installed (logic/kernels.py), for the rows measured without."""
    saved = list(kernels._loaded)
    kernels._loaded[:] = [None]
    try:
        yield
    finally:
        kernels._loaded[:] = saved


def distance_rows(inputs: list[InputImage], floor_p99_us: float, path: str = "") -> list[list[object]]:
    """The camera's distance alone, once per scan with that scan's joints and robot, measured in this
    run: the 3 robot points as before the capsules (squared distances, one square root) and the
    closest pair over the 10 capsules (preparing the capsules, then the distance)."""
    joints = [columns_of(image.skeleton.joints_m) for image in inputs if image.skeleton is not None]
    robots = [image.robot.geometry for image in inputs if image.robot.geometry is not None]
    pairs = list(zip(joints, robots, strict=False))
    radius_m = CELL_CFG.camera.joint_radius_m

    def points_distance(pair: tuple[np.ndarray, RobotGeometry]) -> float:
        offsets = pair[0][:, :, 0].T[:, None, :] - pair[1].points_m
        return math.sqrt(float(np.minimum.reduce(np.add.reduce(offsets * offsets, 2), None)))

    def capsule_distance(pair: tuple[np.ndarray, RobotGeometry]) -> float:
        capsules = capsules_of(pair[1])
        assert capsules is not None
        return closest_m(pair[0], capsules, radius_m)

    rows = []
    for name, function in (
        ("camera distance alone: 3 robot points (before)", points_distance),
        (
            f"camera distance alone: 10 capsules, prepared and measured{', ' + path if path else ''}",
            capsule_distance,
        ),
    ):
        wall = np.empty(len(pairs), dtype=np.int64)
        cpu = np.empty(len(pairs), dtype=np.int64)
        for index, pair in enumerate(pairs):
            begin, cpu_begin = time.perf_counter_ns(), time.thread_time_ns()
            function(pair)
            cpu[index] = time.thread_time_ns() - cpu_begin
            wall[index] = time.perf_counter_ns() - begin
        rows.append(row(name, (wall, cpu), floor_p99_us))
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--scans", type=int, default=30000, help="standalone scans per row (default 30000 = 60 s)"
    )
    parser.add_argument(
        "--paced-scans", type=int, default=5000, help="scans of the paced row (default 5000 = 10 s)"
    )
    parser.add_argument(
        "--duration", type=float, default=20.0, help="seconds of the in-daemon row (0 = skip it)"
    )
    parser.add_argument("--host", default="127.0.0.3", help="loopback address of the in-daemon row")
    args, _ = parser.parse_known_args()
    cell = ROOT / "configs" / "cell.yaml"
    inputs = images(args.scans)
    floor = time_calls(floor_scan, inputs)
    floor_p99 = float(np.percentile(floor[0] / 1e3, 99))
    rows = [row("floor: build the OutputImage only", floor, None)]
    without_camera = CellProgram(load_cell(cell, ["camera.enabled=false"]))
    rows.append(
        row(
            "program, camera disabled (scanners, e-stop, all FBs)",
            time_calls(without_camera.scan, inputs),
            floor_p99,
        )
    )
    full = CellProgram(load_cell(cell, CAMERA_ON))
    levels: dict[str, int] = {}
    rows.append(
        row(
            "full program: 2 scanners, 32 joints, 10 robot capsules, all FBs",
            time_calls(full.scan, inputs, levels),
            floor_p99,
        )
    )
    rows += distance_rows(inputs, floor_p99)
    compiled = kernels.load()
    if compiled is not None:  # the same program and distance on the numpy path, as without the jit extra
        with numpy_path():
            plain = CellProgram(load_cell(cell, CAMERA_ON))
            rows.append(
                row(
                    "full program, numpy path (no jit extra)",
                    time_calls(plain.scan, inputs),
                    floor_p99,
                )
            )
            rows += distance_rows(inputs, floor_p99, "numpy path")[1:]
    paced_floor_p99 = floor_p99
    if args.paced_scans > 0:
        paced_floor = time_calls(floor_scan, inputs[: args.paced_scans], paced=True)
        paced_floor_p99 = float(np.percentile(paced_floor[0] / 1e3, 99))
        rows.append(row("floor, one call per 2 ms (executor clock)", paced_floor, None))
        paced = CellProgram(load_cell(cell, CAMERA_ON))
        paced_calls = time_calls(paced.scan, inputs[: args.paced_scans], paced=True)
        rows.append(
            row(
                "full program, one call per 2 ms (executor clock), no other thread",
                paced_calls,
                paced_floor_p99,
            )
        )
    if args.duration > 0:
        cfg = load_cell(cell, [*CAMERA_ON, f"rtde.host={args.host}"])
        rows.append(
            row(
                "full program inside the running daemon (+ ur_rtde client)",
                in_daemon(cfg, args.duration, args.host),
                paced_floor_p99,
            )
        )
    print(f"machine: {machine()}")
    print(f"camera kernels: {compiled.version if compiled else 'numpy (the jit extra is not installed)'}")
    print(
        f"configs/cell.yaml, 2 ms scan; standalone {args.scans} scans back to back per row, paced "
        f"{args.paced_scans} scans, daemon {args.duration:g} s"
    )
    print(
        table(
            [
                "program",
                "scans",
                "p50 us",
                "p99 us",
                "p99.9 us",
                "max us",
                "cpu p50 us",
                "cpu p99 us",
                "p99 / floor p99 (same pacing)",
                "p99 of the 2 ms scan",
            ],
            rows,
        )
    )
    print("full program scans by outcome: " + ", ".join(f"{k} {v}" for k, v in sorted(levels.items())))
    p99_us = float(rows[2][3])  # type: ignore[arg-type]
    verdict = "met" if p99_us <= 100.0 else "MISSED"
    print(f"target full program p99 <= 100 us standalone: {verdict} ({p99_us:.1f} us)")
    print(f"whole-arm bound p99 <= 200 us (10 % of the scan): {'met' if p99_us <= 200.0 else 'MISSED'}")


if __name__ == "__main__":
    main()
