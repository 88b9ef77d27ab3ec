"""DeviceSet.prepare: the frames a scan reads, made ahead in the slack before it, are the frames the
scan would have made itself (the devices are pure functions of time), and the scan then makes none."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from plc_runtime.config.scenario import load_with_cell
from plc_runtime.io.devices import DeviceFrames, DeviceSet
from tests.conftest import CONFIGS

PERIOD_S = 0.002


def _counted(target: Any, name: str, counter: list[int]) -> None:
    method: Callable[..., Any] = getattr(target, name)

    def counting(*args: Any, **kwargs: Any) -> Any:
        counter[0] += 1
        return method(*args, **kwargs)

    setattr(target, name, counting)


def _counter(devices: DeviceSet) -> list[int]:
    """One count of every frame the set's scanners and camera compute (not the held ones)."""
    counter = [0]
    for scanner in devices.scanners:
        _counted(scanner, "_compute", counter)
    _counted(devices.camera, "build", counter)
    return counter


def _same(a: DeviceFrames, b: DeviceFrames) -> bool:
    if a.scanners != b.scanners or a.estop != b.estop:
        return False
    if a.skeleton is None or b.skeleton is None:
        return a.skeleton is b.skeleton
    return (
        (a.skeleton.frame, a.skeleton.capture_t_s) == (b.skeleton.frame, b.skeleton.capture_t_s)
        and np.array_equal(a.skeleton.joints_m, b.skeleton.joints_m, equal_nan=True)
        and np.array_equal(a.skeleton.valid, b.skeleton.valid)
    )


@pytest.mark.parametrize("scenario", ["walk_through.yaml", "fault_catalogue.yaml"])
def test_frames_made_ahead_are_the_scans_own_and_the_scan_makes_none(scenario: str) -> None:
    loaded, cfg = load_with_cell(CONFIGS / "scenarios" / scenario, ["duration_s=20"])
    plain, ahead = DeviceSet.for_scenario(cfg, loaded), DeviceSet.for_scenario(cfg, loaded)
    made_plain, made_ahead = _counter(plain), _counter(ahead)
    scans_with_new_frames = 0
    for k in range(round(loaded.length_s / PERIOD_S)):
        t_s = k * PERIOD_S
        before = made_plain[0]
        expected = plain.sample(t_s)
        ahead.prepare(t_s)
        prepared = made_ahead[0]
        got = ahead.sample(t_s)
        assert _same(got, expected), f"scan {k} at {t_s:.3f} s"
        assert made_ahead[0] == prepared, f"scan {k}: the scan made a frame prepare had made"
        scans_with_new_frames += made_plain[0] > before
    assert made_ahead[0] == made_plain[0]  # no frame made twice, none left out
    assert scans_with_new_frames > 500  # the people move and the faults come and go: frames change
