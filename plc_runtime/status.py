"""What the daemon shows a person: the live status line and the summary at the end."""

from __future__ import annotations

from collections import Counter

from plc_runtime.image import OutputImage
from plc_runtime.scan import ScanStats


def status_line(image: OutputImage | None, scans: int) -> str:
    if image is None:
        return f"scan {scans:>8}  starting"
    left, right = (z.name.lower() for z in image.zones)
    faults = f"  faults {','.join(image.active_faults)}" if image.active_faults else ""
    return (
        f"scan {scans:>8}  t {image.t_s:7.2f} s  left {left:<7}  right {right:<7}  "
        f"fraction {image.safe_fraction:4.2f}  mode {image.safety_mode.name}{faults}"
    )


def summary_lines(stats: ScanStats, transitions: Counter[str], period_s: float) -> list[str]:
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
    return lines
