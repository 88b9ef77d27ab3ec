"""The daemon's view of the arm: forward kinematics of the joints the robot client writes.

One pin model (the client's: ``step.arm_model``) gives both things the daemon needs:

- ``sample(inputs)`` -> ``RobotSample`` for the RTDE server: ``actual_q``, ``actual_qd``,
  ``target_q``, ``actual_TCP_pose`` (UR base frame, rotation vector) and ``actual_TCP_speed``,
  all from the same input registers, so ur_rtde sees one consistent arm; until a client has
  written a heartbeat the arm stands at ``robot.home_q_rad``;
- ``geometry(inputs, t_s)`` -> ``RobotGeometry`` for the scan: TCP, wrist and elbow, and the
  arm's capsules from all its joint frames (``robot/capsules.py``), in the cell frame
  (``robot.base``), and the TCP speed;
- ``controller_constants(cfg)``: the outputs the robot config fixes (``tcp_offset``, ``payload``).

Each has its own ``pin.Data``: the RTDE thread calls the first; the second is called by the scan
thread, or, with the scan in a process of its own, by the daemon's RTDE thread when an input
package arrives (the geometry goes to the scan with the inputs, where its mirror ``adopt``s it,
app/scan_process.py). Results are
cached per ``RtdeInputs`` object (replaced whole on each input package), and the geometry while the
joints keep their values, so forward kinematics runs only for new joints.
"""

from __future__ import annotations

import math

import numpy as np

from plc_runtime.config.cell import CellConfig
from plc_runtime.image import RobotGeometry
from plc_runtime.robot import linalg
from plc_runtime.robot.capsules import ModelCapsules, radii_m
from plc_runtime.robot.step import arm_model
from plc_runtime.robot.task import Placement
from plc_runtime.robot.ur5 import ArmModel, ur_pose
from plc_runtime.rtde.controller import RobotSample, RtdeInputs

_RUNNING_CYCLES_S = 0.1  # no new heartbeat for this long: runtime_state is no longer PLAYING


def controller_constants(cfg: CellConfig) -> dict[str, object]:
    """The RTDE outputs the cell's robot config fixes: the TCP offset (pose of the TCP in tool0,
    position + rotation vector, which ``actual_TCP_pose`` includes) and the payload mass."""
    return {
        "tcp_offset": (*map(float, cfg.robot.tcp_offset_m), *map(float, cfg.robot.tcp_rotation_rad)),
        "payload": float(cfg.robot.payload_kg),
    }


def _finite_joints(values: tuple[float, ...]) -> bool:
    return len(values) == 6 and all(math.isfinite(v) for v in values)


class RobotMirror:
    """Forward kinematics of the robot client's joints, for the RTDE server and for the scan."""

    def __init__(self, cfg: CellConfig):
        self.home_q = tuple(float(v) for v in cfg.robot.home_q_rad)
        self.placement = Placement.of(cfg.robot.base)
        self._rtde_model = arm_model(cfg)
        self._scan_model = ArmModel(
            self._rtde_model.arm, cfg.robot.tcp_offset_m, cfg.robot.tcp_rotation_rad, cfg.robot.payload_kg
        )
        self._capsules = ModelCapsules(self._scan_model, cfg)
        self._radii_m = radii_m(cfg)
        self._running_cycles = max(3, math.ceil(_RUNNING_CYCLES_S * cfg.rtde.base_rate_hz))
        self._sample_for: RtdeInputs | None = None
        self._sample = self._sample_of(self.home_q, (0.0,) * 6, running=False)
        self._geometry_for: RtdeInputs | None = None
        home = (self.home_q, (0.0,) * 6)
        self._geometry_joints: tuple[tuple[float, ...], tuple[float, ...]] | None = home
        self._geometry = self._geometry_of(*home)
        self._heartbeat_changes = 0
        self._cycles_since_heartbeat = self._running_cycles
        self.rejected = 0  # input packages whose joints were not finite

    def _joints(self, inputs: RtdeInputs) -> tuple[tuple[float, ...], tuple[float, ...]] | None:
        """The client's joints, home until it writes, None if a value is not finite."""
        if inputs.heartbeat_changes == 0:
            return self.home_q, (0.0,) * 6
        if not (_finite_joints(inputs.q_rad) and _finite_joints(inputs.qd_rad_s)):
            return None
        return inputs.q_rad, inputs.qd_rad_s

    def _sample_of(self, q: tuple[float, ...], qd: tuple[float, ...], running: bool) -> RobotSample:
        model = self._rtde_model
        q_array, qd_array = np.array(q), np.array(qd)
        placement, jacobian = model.tcp_jacobian(q_array)
        twist = jacobian @ qd_array
        return RobotSample(
            q=q, qd=qd, tcp_pose=ur_pose(placement), tcp_speed=tuple(float(v) for v in twist), running=running
        )

    def sample(self, inputs: RtdeInputs) -> RobotSample:
        """Called once per RTDE cycle by the server: the arm as the data packages report it."""
        if inputs.heartbeat_changes != self._heartbeat_changes:
            self._heartbeat_changes = inputs.heartbeat_changes
            self._cycles_since_heartbeat = 0
        else:
            self._cycles_since_heartbeat += 1
        running = inputs.heartbeat_changes > 0 and self._cycles_since_heartbeat < self._running_cycles
        if inputs is not self._sample_for or running != self._sample.running:
            self._sample_for = inputs
            joints = self._joints(inputs)
            if joints is None:  # a bad package: the arm is reported where it was, at rest
                self.rejected += 1
                joints = self._sample.q, (0.0,) * 6
            self._sample = self._sample_of(*joints, running)
        return self._sample

    def _geometry_of(self, q: tuple[float, ...], qd: tuple[float, ...]) -> RobotGeometry:
        model = self._scan_model
        # one forward kinematics pass (the Jacobian's) gives every frame the points and capsules use
        placement, jacobian = model.tcp_jacobian(np.array(q))
        points = model.points_of_frames(placement)
        segments = self._capsules.segments_of_frames(placement.translation)
        to_cell = self.placement.to_cell
        return RobotGeometry(
            points_m=to_cell(points),
            tcp_speed_mps=linalg.norm(jacobian[:3] @ np.array(qd)),
            segments_m=to_cell(segments.reshape(-1, 3)).reshape(segments.shape),
            radii_m=self._radii_m,
        )

    def geometry(self, inputs: RtdeInputs, t_s: float) -> RobotGeometry:
        """Called by every scan: TCP, wrist, elbow and the capsules in the cell frame (quadrant, camera
        distance)."""
        if inputs is not self._geometry_for:
            self._geometry_for = inputs
            joints = self._joints(inputs)
            if joints is not None and joints != self._geometry_joints:  # a package with other registers
                self._geometry_joints = joints
                self._geometry = self._geometry_of(*joints)
        return self._geometry

    def adopt(self, inputs: RtdeInputs, geometry: RobotGeometry) -> None:
        """Take ``geometry`` as this mirror's for ``inputs``: what a copy of this mirror computed for
        them (the daemon's, for the scan process), so this one computes nothing for those joints. For
        joints that are not finite it is that copy's last good geometry, which this one then keeps."""
        self._geometry_for = inputs
        self._geometry_joints = self._joints(inputs)  # None: the next finite joints are computed
        self._geometry = geometry
