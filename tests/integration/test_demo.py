"""What `make demo` runs: the daemon, the UR5 client as its child and the walk-through person."""

from __future__ import annotations

import re

from tests.conftest import CONFIGS, patient_watchdog, poll


def test_run_with_robot_shows_all_three_speed_levels_and_the_robots_summary(daemon_factory) -> None:  # type: ignore[no-untyped-def]
    daemon = daemon_factory(
        str(CONFIGS / "cell.yaml"),
        "--scenario",
        str(CONFIGS / "scenarios" / "walk_through.yaml"),
        "--robot",
        "--duration",
        "12",
        "--set",
        "task.avoid_occupied_quadrants=false",
        # the suite may share the 2 cores with other processes: a slow scan must not latch a stop here
        *patient_watchdog(),
    )
    poll(lambda: daemon.proc.poll() is not None, 40.0, what="the daemon ends after its duration")
    code, out, err = daemon.stop()
    assert code == 0, err
    assert re.search(r"tcp \( ?-?\d\.\d\d, +-?\d\.\d\d, +\d\.\d\d\) m left +applied 1\.00", out), out[-2000:]
    levels = re.search(
        r"time at each speed level \(safe fraction\): full ([\d.]+) s, reduced ([\d.]+) s, "
        r"stopped ([\d.]+) s",
        out,
    )
    assert levels is not None, out[-2000:]
    full, reduced, stopped = (float(v) for v in levels.groups())
    assert full > 2.0 and reduced > 1.0 and stopped > 2.0  # warning from ~4.7 s, protective from ~7 s
    assert "robot client: robot steps" in out and "parts sorted" in out
    assert "robot client: time at each speed level" in out
    assert "link lost" not in out  # the daemon stops its client before it closes RTDE
