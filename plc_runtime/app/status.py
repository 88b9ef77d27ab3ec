"""What the daemon shows a person: the live status line and the summary at the end."""

from __future__ import annotations

from collections import Counter

from plc_runtime.config.cell import QUADRANTS
from plc_runtime.image import SPEED_LEVELS, InputImage, OutputImage
from plc_runtime.scan.stats import ScanStats


def status_line(
    image: OutputImage | None, scans: int, inputs: InputImage | None = None, slider: float = 1.0
) -> str:
    """One line: scan count, zones, fraction, mode; and the robot when a client reports one."""
    if image is None:
        return f"scan {scans:>8}  starting"
    left, right = (z.name.lower() for z in image.zones)
    faults = f"  faults {','.join(image.active_faults)}" if image.active_faults else ""
    robot = ""
    if inputs is not None and inputs.robot.connected and inputs.robot.geometry is not None:
        x, y, z = (float(v) for v in inputs.robot.geometry.points_m[0])
        quadrant = QUADRANTS[image.robot_quadrant] if 0 <= image.robot_quadrant < 2 else "?"
        applied = image.safe_fraction * slider
        robot = f"  tcp ({x:5.2f}, {y:5.2f}, {z:4.2f}) m {quadrant:<5}  applied {applied:4.2f}"
    return (
        f"scan {scans:>8}  t {image.t_s:7.2f} s  left {left:<7}  right {right:<7}  "
        f"fraction {image.safe_fraction:4.2f}  mode {image.safety_mode.name}{robot}{faults}"
    )


def summary_lines(
    stats: ScanStats,
    transitions: Counter[str],
    period_s: float,
    time_at_level_s: dict[str, float] | None = None,
) -> list[str]:
    s = stats.summary()
    lines = [
        f"scans {stats.scans} at {period_s * 1e3:g} ms, overruns {stats.overruns}, "
        f"skipped periods {stats.skipped_periods}, watchdog trips {stats.watchdog_trips}",
        f"lateness  p50 {s['lateness_p50_us']:.0f} us  p99 {s['lateness_p99_us']:.0f} us  "
        f"p99.9 {s['lateness_p99_9_us']:.0f} us  max {s['lateness_max_us']:.0f} us",
        f"execution p50 {s['execution_p50_us']:.0f} us  p99 {s['execution_p99_us']:.0f} us  "
        f"max {s['execution_max_us']:.0f} us",
    ]
    total = sum(transitions.values())
    detail = ", ".join(f"{what} {count}" for what, count in sorted(transitions.items()))
    lines.append(f"transitions {total}" + (f": {detail}" if detail else ""))
    if time_at_level_s is not None:
        levels = ", ".join(f"{name} {time_at_level_s.get(name, 0.0):.1f} s" for name in SPEED_LEVELS)
        lines.append(f"time at each speed level (safe fraction): {levels}")
    return lines
