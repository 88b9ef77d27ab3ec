"""The arm as capsules: the UR5's and UR5e's link radii and offsets, and the capsules at a pose.

Owns the published dimensions (docs/safety.md "Distances over the whole arm" cites each one) and
the one chain of ten capsules both robot models build, in this order (``CAPSULE_NAMES``): base
(base plate to the shoulder axis), shoulder housing (along the shoulder axis out to the upper
arm), upper arm, elbow housing (along the elbow axis back to the forearm), forearm, wrist 1 (along
its axis out to wrist 2), wrist 2, wrist 3 (to the tool flange), the tool (flange to TCP, at least
``robot.tool_length_m`` long) and the payload (a sphere at the TCP). The lateral offsets matter:
the upper arm runs 136 mm beside the base axis, so a segment between the DH joint origins would
miss it by more than its radius.

Two sources of the chain's points: ``model_segments`` from pin's joint frames (the daemon's
mirror of the robot client), and ``tool_down_segments`` from a TCP alone, for the kinematic
stand-in whose tool points straight down (the same arm solved elbow-up, so the two agree at
every tool-down pose).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import pinocchio as pin

from plc_runtime.config.cell import CellConfig
from plc_runtime.robot import linalg
from plc_runtime.robot.ur5 import ARMS, ArmModel, ArmParameters, FloatArray

CAPSULE_NAMES = (
    "base", "shoulder", "upper_arm", "elbow", "forearm", "wrist_1", "wrist_2", "wrist_3", "tool", "payload",
)  # fmt: skip


@dataclass(frozen=True, slots=True)
class ArmShape:
    """Radii of an arm's housings and tubes, and where its links run beside the DH joint axes.

    ``shoulder_offset_m``: the upper arm's centre line from the base axis, along the shoulder axis;
    ``forearm_offset_m``: the forearm's, along the elbow axis (the rest of DH d4 is wrist 1's).
    """

    base_radius_m: float
    shoulder_radius_m: float
    upper_arm_radius_m: float
    elbow_radius_m: float
    forearm_radius_m: float
    wrist_radius_m: float
    shoulder_offset_m: float
    forearm_offset_m: float


# UR5 (CB3): base footprint diameter 149 mm (UR's technical specifications); housing and tube radii
# and the link offsets from ROS-Industrial's UR5 description (radii "manually measured", offsets
# "measured from model"); 0.10915 (d4) - 0.093 (wrist 1's housing, UR's ROS 2 description) = 0.01615.
UR5_SHAPE = ArmShape(
    base_radius_m=0.0745,
    shoulder_radius_m=0.060,
    upper_arm_radius_m=0.054,
    elbow_radius_m=0.060,
    forearm_radius_m=0.040,
    wrist_radius_m=0.045,
    shoulder_offset_m=0.13585,
    forearm_offset_m=0.01615,
)
# UR5e: the same footprint (149 mm) and radii; offsets from ROS-Industrial's UR5e description
# (shoulder 0.138, elbow 0.007), consistent with UR's ROS 2 description (wrist 1's housing 0.127 of
# d4 = 0.1333, which leaves 0.0063).
UR5E_SHAPE = replace(UR5_SHAPE, shoulder_offset_m=0.138, forearm_offset_m=0.007)
SHAPES: dict[str, ArmShape] = {"ur5": UR5_SHAPE, "ur5e": UR5E_SHAPE}


def radii_m(cfg: CellConfig) -> FloatArray:
    """The (10,) radii of ``CAPSULE_NAMES`` for the cell's arm, tool and payload."""
    shape = SHAPES[cfg.robot.model]
    return np.array(
        [
            shape.base_radius_m,
            shape.shoulder_radius_m,
            shape.upper_arm_radius_m,
            shape.elbow_radius_m,
            shape.forearm_radius_m,
            shape.wrist_radius_m,
            shape.wrist_radius_m,
            shape.wrist_radius_m,
            cfg.robot.tool_radius_m,
            cfg.robot.payload_radius_m,
        ]
    )


def _tool_end(
    flange: FloatArray, tcp: FloatArray, flange_axis: FloatArray, tool_length_m: float
) -> FloatArray:
    """The tool capsule's far end: the TCP, or farther along flange -> TCP if the tool is longer."""
    offset = tcp - flange
    length = linalg.norm(offset)
    if length >= tool_length_m:
        return tcp
    direction = offset / length if length > 1e-9 else flange_axis
    end: FloatArray = flange + direction * tool_length_m
    return end


def _chain(ends: FloatArray, tcp: FloatArray) -> FloatArray:
    """(10, 2, 3) from the (10, 3) chain base .. flange, tool end and the TCP."""
    segments = np.empty((10, 2, 3))
    segments[:9, 0] = ends[:9]
    segments[:9, 1] = ends[1:10]
    segments[9, 0] = segments[9, 1] = tcp
    return segments


class ModelCapsules:
    """The capsules of an ``ArmModel`` at a joint position, in its base frame, from pin's joint frames."""

    def __init__(self, model: ArmModel, cfg: CellConfig):
        self.model = model
        self.shape = SHAPES[cfg.robot.model]
        self.tool_length_m = cfg.robot.tool_length_m
        pin_model = model.model
        self._joints = [
            pin_model.getJointId(name) for name in ("shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3")
        ]
        self._flange = pin_model.getFrameId("tool0")
        along = np.array([0.0, 0.0, 1.0])  # a joint's axis in its own frame
        self._shoulder_offset = along * self.shape.shoulder_offset_m
        self._forearm_offset = along * self.shape.forearm_offset_m

    def segments_of_frames(self, tcp_m: FloatArray) -> FloatArray:
        """(10, 2, 3) in the base frame from the joint frames ``model.data`` holds (forward kinematics
        of the joints wanted has run) and the TCP there."""
        model = self.model
        data = model.data
        flange = pin.updateFramePlacement(model.model, data, self._flange)
        frames = data.oMi
        shoulder, elbow, wrist_1, wrist_2, wrist_3 = (frames[j] for j in self._joints)
        ends = np.empty((10, 3))
        ends[0] = frames[1].translation  # base plate centre, on the base axis
        ends[1] = shoulder.translation
        ends[2] = shoulder.act(self._shoulder_offset)
        ends[3] = elbow.act(self._shoulder_offset)
        ends[4] = elbow.act(self._forearm_offset)
        ends[5] = wrist_1.act(self._forearm_offset)
        ends[6] = wrist_2.translation
        ends[7] = wrist_3.translation
        ends[8] = flange.translation
        ends[9] = _tool_end(ends[8], tcp_m, flange.rotation[:, 2], self.tool_length_m)
        return _chain(ends, tcp_m)


def _elbow_up(shoulder: FloatArray, wrist: FloatArray, upper_m: float, fore_m: float) -> FloatArray:
    """Elbow-up solution of the planar two-link arm from the shoulder to the wrist (a vertical plane)."""
    offset = wrist - shoulder
    distance = float(np.linalg.norm(offset))
    if distance < 1e-9:
        above: FloatArray = shoulder + np.array([0.0, 0.0, upper_m])
        return above
    reach = min(distance, upper_m + fore_m - 1e-9)
    along = (upper_m**2 - fore_m**2 + reach**2) / (2.0 * reach)
    across = math.sqrt(max(0.0, upper_m**2 - along**2))
    axis = offset / distance
    up = np.array([0.0, 0.0, 1.0]) - axis * axis[2]  # vertical minus its part along the arm
    norm = float(np.linalg.norm(up))
    up = up / norm if norm > 1e-9 else np.array([1.0, 0.0, 0.0])
    elbow: FloatArray = shoulder + axis * along + up * across
    return elbow


def tool_down_points(
    arm: ArmParameters,
    shape: ArmShape,
    base_m: FloatArray,
    yaw_rad: float,
    tcp_m: FloatArray,
    flange_to_tcp_m: float,
) -> tuple[list[FloatArray], FloatArray, FloatArray]:
    """(the chain base .. flange, the wrist 2 joint, the elbow joint) of the arm holding its tool
    straight down with the TCP at ``tcp_m`` (cell frame), elbow up, the wrist outboard.

    Wrist 3 stands d6 above the flange, wrist 2 d5 inboard of it (radially), wrist 1 d4 beside wrist 2
    (the links' plane lies beside the base axis); shoulder and elbow solve the two-link arm a2, a3
    in that plane."""
    d1, d4, d5, d6 = arm.d_m[0], arm.d_m[3], arm.d_m[4], arm.d_m[5]
    upper_m, fore_m = abs(arm.a_m[1]), abs(arm.a_m[2])
    z = np.array([0.0, 0.0, 1.0])
    flange = tcp_m + z * flange_to_tcp_m
    wrist_3 = flange + z * d6
    horizontal = wrist_3[:2] - base_m[:2]
    length2 = float(horizontal @ horizontal)
    if length2 < 1e-12:
        radial = np.array([math.cos(yaw_rad), math.sin(yaw_rad)])
        outward = 0.0
    else:
        outward = math.sqrt(max(0.0, length2 - d4 * d4))  # distance out along the links' plane
        left = np.array([-horizontal[1], horizontal[0]])
        radial = (outward * horizontal - d4 * left) / length2
        radial /= float(np.linalg.norm(radial))
    u = np.array([radial[0], radial[1], 0.0])
    n = np.array([-radial[1], radial[0], 0.0])  # the links' plane lies this way beside the base axis
    wrist_2 = wrist_3 - u * d5
    wrist_1_axis = wrist_2 - n * d4  # on the base axis' side of the links' plane
    shoulder = base_m + z * d1
    elbow = _elbow_up(shoulder, wrist_1_axis, upper_m, fore_m)
    s, f = shape.shoulder_offset_m, shape.forearm_offset_m
    points = [
        base_m,
        shoulder,
        shoulder + n * s,
        elbow + n * s,
        elbow + n * f,
        wrist_1_axis + n * f,
        wrist_2,
        wrist_3,
        flange,
    ]
    return points, wrist_2, elbow


def tool_down_segments(cfg: CellConfig, tcp_m: FloatArray) -> tuple[FloatArray, FloatArray]:
    """((10, 2, 3) capsules, (3, 3) TCP / wrist / elbow) of the cell's arm, tool down, TCP at ``tcp_m``."""
    robot = cfg.robot
    base = np.array([robot.base.x_m, robot.base.y_m, robot.base.z_m])
    flange_to_tcp_m = float(np.linalg.norm(np.asarray(robot.tcp_offset_m, dtype=float)))
    points, wrist, elbow = tool_down_points(
        ARMS[robot.model], SHAPES[robot.model], base, robot.base.yaw_rad, tcp_m, flange_to_tcp_m
    )
    points.append(_tool_end(points[-1], tcp_m, np.array([0.0, 0.0, -1.0]), robot.tool_length_m))
    return _chain(np.array(points), tcp_m), np.array([tcp_m, wrist, elbow])
