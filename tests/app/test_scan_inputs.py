"""The scan process's inputs: the robot's geometry the daemon's mirror computed for an input package
reaches the scan with those inputs (and a lost link's copy of them), the same bits as the scan's own
mirror would give; a package that changes no joint costs no forward kinematics."""

from __future__ import annotations

import math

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


def test_the_scan_takes_the_daemons_geometry_for_its_inputs_and_for_a_lost_links_copy() -> None:
    cfg = load_cell(CONFIGS / "cell_ur5e.yaml")
    controller = LinkLossController(controller_constants(cfg))
    daemon_side = ScanProcess(cfg, None, controller, RobotMirror(cfg), None)
    scan_mirror = RobotMirror(cfg)  # the scan process's own, its geometry source
    calls = []  # the forward kinematics it does itself
    own = scan_mirror._geometry_of
    scan_mirror._geometry_of = lambda q, qd: calls.append(q) or own(q, qd)  # type: ignore[method-assign]
    scan_side = _SharedInputs(daemon_side.inputs_channel, controller_constants(cfg), scan_mirror)
    reference = RobotMirror(cfg)
    for k in range(5):
        q = tuple(a + 0.1 * k for a in cfg.robot.home_q_rad)
        inputs = RtdeInputs(heartbeat=k, heartbeat_changes=k + 1, q_rad=q, qd_rad_s=(0.2,) * 6)
        daemon_side.write_inputs(inputs)
        seen = scan_side.scan_inputs
        assert seen == inputs
        geometry = scan_mirror.geometry(seen, 0.0)
        assert _same(geometry, reference.geometry(inputs, 0.0))
    last_good = geometry
    scan_side.set_link_lost(True)  # the scan reads a copy with the heartbeat frozen: the same joints
    copy = scan_side.scan_inputs
    assert copy is not seen and copy.q_rad == seen.q_rad
    assert scan_mirror.geometry(copy, 0.0) is last_good
    # joints that are not finite while the link is lost: the last good arm, never the start-up pose
    nan = RtdeInputs(heartbeat=9, heartbeat_changes=9, q_rad=(math.nan,) * 6, qd_rad_s=(0.0,) * 6)
    daemon_side.write_inputs(nan)
    assert _same(scan_mirror.geometry(scan_side.scan_inputs, 0.0), last_good)
    assert calls == []  # every geometry came with its inputs


def test_a_package_that_changes_no_joint_reuses_the_geometry() -> None:
    cfg = load_cell(CONFIGS / "cell_ur5e.yaml")
    mirror = RobotMirror(cfg)
    q = tuple(a + 0.2 for a in cfg.robot.home_q_rad)
    first = mirror.geometry(RtdeInputs(heartbeat_changes=1, q_rad=q, qd_rad_s=(0.1,) * 6), 0.0)
    # an operator's Reset, a stop request: another package, the same joints
    again = mirror.geometry(RtdeInputs(heartbeat_changes=1, reset=True, q_rad=q, qd_rad_s=(0.1,) * 6), 0.0)
    assert again is first
    moved = mirror.geometry(RtdeInputs(heartbeat_changes=1, q_rad=q, qd_rad_s=(0.3,) * 6), 0.0)
    assert moved is not first and moved.tcp_speed_mps > first.tcp_speed_mps
    assert _same(
        moved, RobotMirror(cfg).geometry(RtdeInputs(heartbeat_changes=1, q_rad=q, qd_rad_s=(0.3,) * 6), 0.0)
    )
