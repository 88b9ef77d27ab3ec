"""The scan process's inputs: the robot's geometry the daemon's mirror computed for an input package
reaches the scan with those inputs, the same bits as the scan's own mirror would give."""

from __future__ import annotations

import numpy as np

from plc_runtime.app.scan_process import ScanProcess, _SharedInputs
from plc_runtime.config.load import load_cell
from plc_runtime.faults.link_loss import LinkLossController
from plc_runtime.image import RobotGeometry
from plc_runtime.robot.mirror import RobotMirror, controller_constants
from plc_runtime.rtde.controller import RtdeInputs
from tests.conftest import CONFIGS


def _same(a: RobotGeometry, b: RobotGeometry) -> bool:
    arrays = ("points_m", "segments_m", "radii_m")
    same_arrays = all(np.array_equal(getattr(a, n), getattr(b, n)) for n in arrays)
    return same_arrays and a.tcp_speed_mps == b.tcp_speed_mps


def test_the_scan_takes_the_daemons_geometry_for_its_inputs_and_its_own_for_a_lost_links_copy() -> None:
    cfg = load_cell(CONFIGS / "cell_ur5e.yaml")
    daemon_side = ScanProcess(
        cfg, None, LinkLossController(controller_constants(cfg)), RobotMirror(cfg), None
    )
    scan_mirror = RobotMirror(cfg)  # what the scan process would compute itself
    calls = []
    own = scan_mirror.geometry
    scan_mirror.geometry = lambda inputs, t_s: calls.append(inputs) or own(inputs, t_s)  # type: ignore[method-assign]
    scan_side = _SharedInputs(daemon_side.inputs_channel, controller_constants(cfg), scan_mirror)
    reference = RobotMirror(cfg)
    for k in range(5):
        q = tuple(a + 0.1 * k for a in cfg.robot.home_q_rad)
        inputs = RtdeInputs(heartbeat=k, heartbeat_changes=k + 1, q_rad=q, qd_rad_s=(0.2,) * 6)
        daemon_side.write_inputs(inputs)
        seen = scan_side.scan_inputs
        assert seen == inputs
        geometry = scan_side.geometry(seen, 0.0)
        assert _same(geometry, reference.geometry(inputs, 0.0))
    assert calls == []  # every geometry came with its inputs
    scan_side.set_link_lost(True)  # the scan reads a copy with the heartbeat frozen: its own mirror
    copy = scan_side.scan_inputs
    assert copy is not seen and copy.q_rad == seen.q_rad
    assert _same(scan_side.geometry(copy, 0.0), reference.geometry(inputs, 0.0))
    assert calls == [copy]
