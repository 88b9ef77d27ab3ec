"""The human body: a 32-joint skeleton from floor pose, height and posture, and its cut by a scan plane.

Joint order is the Azure Kinect body-tracking order (``JOINTS``; docs/devices.md lists it), the
order of ``SkeletonFrame.joints_m``. Segment lengths and joint heights are fractions of the
height H after Drillis & Contini (1966) as tabulated by Winter, *Biomechanics and Motor Control
of Human Movement*, fig. 4.1: shoulder 0.818 H, elbow 0.630 H, wrist 0.485 H, fingertip 0.377 H,
hip 0.530 H, knee 0.285 H, ankle 0.039 H; shoulder width 0.259 H, hip width 0.191 H; upper arm
0.186 H, forearm 0.146 H, hand 0.108 H, foot 0.152 H. Limb radii (for what a scan plane cuts)
are round figures of the same order as adult circumference data (docs/devices.md).

Body frame: origin on the floor between the feet, x forward (the heading), y to the person's
left, z up. ``skeleton`` returns cell-frame coordinates.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

import numpy as np

from plc_runtime.image import FloatArray

JOINTS: tuple[str, ...] = (
    "PELVIS", "SPINE_NAVEL", "SPINE_CHEST", "NECK",
    "CLAVICLE_LEFT", "SHOULDER_LEFT", "ELBOW_LEFT", "WRIST_LEFT",
    "HAND_LEFT", "HANDTIP_LEFT", "THUMB_LEFT",
    "CLAVICLE_RIGHT", "SHOULDER_RIGHT", "ELBOW_RIGHT", "WRIST_RIGHT",
    "HAND_RIGHT", "HANDTIP_RIGHT", "THUMB_RIGHT",
    "HIP_LEFT", "KNEE_LEFT", "ANKLE_LEFT", "FOOT_LEFT",
    "HIP_RIGHT", "KNEE_RIGHT", "ANKLE_RIGHT", "FOOT_RIGHT",
    "HEAD", "NOSE", "EYE_LEFT", "EAR_LEFT", "EYE_RIGHT", "EAR_RIGHT",
)  # fmt: skip
J = {name: i for i, name in enumerate(JOINTS)}

# Drillis & Contini fractions of H (see the module docstring).
SHOULDER_Z, HIP_Z, KNEE_Z, ANKLE_Z = 0.818, 0.530, 0.285, 0.039
SHOULDER_HALF_WIDTH = 0.259 / 2
HIP_HALF_WIDTH = 0.191 / 4  # hip joint centres lie about half-way to the trochanters
UPPER_ARM, FOREARM, HAND = 0.186, 0.146, 0.108
THIGH, SHANK, FOOT = HIP_Z - KNEE_Z, KNEE_Z - ANKLE_Z, 0.152
ARM_TO_HAND = UPPER_ARM + FOREARM + HAND / 2  # shoulder to the HAND joint (palm), arm straight
MAX_LEAN_RAD = 0.6  # how far the trunk bends forward to reach further


def _standing_template() -> FloatArray:
    """Joint positions of an upright person with hanging arms, as fractions of H, body frame."""
    t = np.zeros((32, 3))
    t[J["PELVIS"]] = (0.0, 0.0, HIP_Z)
    t[J["SPINE_NAVEL"]] = (0.0, 0.0, 0.600)
    t[J["SPINE_CHEST"]] = (0.0, 0.0, 0.720)
    t[J["NECK"]] = (0.0, 0.0, 0.845)
    t[J["HEAD"]] = (0.01, 0.0, 0.930)
    t[J["NOSE"]] = (0.06, 0.0, 0.920)
    for side, sign in (("LEFT", 1.0), ("RIGHT", -1.0)):
        y = sign * SHOULDER_HALF_WIDTH
        t[J[f"CLAVICLE_{side}"]] = (0.0, sign * 0.04, 0.820)
        t[J[f"SHOULDER_{side}"]] = (0.0, y, SHOULDER_Z)
        t[J[f"ELBOW_{side}"]] = (0.0, y, SHOULDER_Z - UPPER_ARM)
        wrist_z = SHOULDER_Z - UPPER_ARM - FOREARM
        t[J[f"WRIST_{side}"]] = (0.0, y, wrist_z)
        t[J[f"HAND_{side}"]] = (0.0, y, wrist_z - HAND / 2)
        t[J[f"HANDTIP_{side}"]] = (0.0, y, wrist_z - HAND)
        t[J[f"THUMB_{side}"]] = (0.02, y, wrist_z - 0.04)
        hip_y = sign * HIP_HALF_WIDTH
        t[J[f"HIP_{side}"]] = (0.0, hip_y, HIP_Z)
        t[J[f"KNEE_{side}"]] = (0.0, hip_y, KNEE_Z)
        t[J[f"ANKLE_{side}"]] = (0.0, hip_y, ANKLE_Z)
        t[J[f"FOOT_{side}"]] = (0.10, hip_y, 0.01)
        t[J[f"EYE_{side}"]] = (0.05, sign * 0.018, 0.936)
        t[J[f"EAR_{side}"]] = (0.0, sign * 0.040, 0.930)
    return t


TEMPLATE = _standing_template()
UPPER_BODY = np.array([J[n] for n in JOINTS if not n.startswith(("HIP", "KNEE", "ANKLE", "FOOT", "PELVIS"))])

# Capsules (proximal joint, distal joint, radius at each end as a fraction of H) for plane cuts.
CAPSULES: tuple[tuple[int, int, float, float], ...] = (
    (J["HIP_LEFT"], J["KNEE_LEFT"], 0.050, 0.032),
    (J["KNEE_LEFT"], J["ANKLE_LEFT"], 0.032, 0.020),
    (J["HIP_RIGHT"], J["KNEE_RIGHT"], 0.050, 0.032),
    (J["KNEE_RIGHT"], J["ANKLE_RIGHT"], 0.032, 0.020),
    (J["PELVIS"], J["NECK"], 0.090, 0.090),
    (J["SHOULDER_LEFT"], J["ELBOW_LEFT"], 0.025, 0.020),
    (J["ELBOW_LEFT"], J["WRIST_LEFT"], 0.020, 0.015),
    (J["SHOULDER_RIGHT"], J["ELBOW_RIGHT"], 0.025, 0.020),
    (J["ELBOW_RIGHT"], J["WRIST_RIGHT"], 0.020, 0.015),
)


class Posture(Enum):
    STANDING = "standing"
    WALKING = "walking"
    REACHING = "reaching"
    LEAVING = "leaving"


@dataclass(frozen=True, slots=True)
class BodyPose:
    """Everything the skeleton follows from, at one instant.

    ``gait_phase_rad`` advances with the distance walked; ``step_m`` is the step length.
    ``reach_to_m`` (cell frame) and ``extension`` (0 arm down .. 1 fully towards the point) describe
    a reach with ``arm`` ("left" / "right").
    """

    x_m: float
    y_m: float
    heading_rad: float
    height_m: float
    posture: Posture
    gait_phase_rad: float = 0.0
    step_m: float = 0.0
    reach_to_m: tuple[float, float, float] | None = None
    extension: float = 0.0
    arm: str = "right"


def _two_link(root: FloatArray, goal: FloatArray, upper: float, lower: float, bend: FloatArray) -> FloatArray:
    """The middle joint of a two-segment limb from ``root`` to ``goal``, bent towards ``bend``.

    Plain float arithmetic: this runs for every limb of every skeleton, and numpy's per-call
    overhead on 3-vectors would dominate.
    """
    rx, ry, rz = float(root[0]), float(root[1]), float(root[2])
    ox, oy, oz = float(goal[0]) - rx, float(goal[1]) - ry, float(goal[2]) - rz
    bx, by, bz = float(bend[0]), float(bend[1]), float(bend[2])
    distance = math.sqrt(ox * ox + oy * oy + oz * oz)
    if distance < 1e-9:
        return np.array([rx + bx * upper, ry + by * upper, rz + bz * upper])
    ax, ay, az = ox / distance, oy / distance, oz / distance
    distance = min(distance, upper + lower - 1e-9)
    along = (upper * upper - lower * lower + distance * distance) / (2.0 * distance)
    across = math.sqrt(max(0.0, upper * upper - along * along))
    dot = bx * ax + by * ay + bz * az
    sx, sy, sz = bx - ax * dot, by - ay * dot, bz - az * dot
    norm = math.sqrt(sx * sx + sy * sy + sz * sz)
    if norm > 1e-9:
        sx, sy, sz = sx / norm, sy / norm, sz / norm
    else:
        sx, sy, sz = 0.0, 0.0, -1.0
    return np.array(
        [rx + ax * along + sx * across, ry + ay * along + sy * across, rz + az * along + sz * across]
    )


def _knee(
    hip_x: float, hip_z: float, ankle_x: float, ankle_z: float, thigh: float, shank: float
) -> tuple[float, float]:
    """Knee in the sagittal plane (x, z) between hip and ankle, bent forward (+x)."""
    ox, oz = ankle_x - hip_x, ankle_z - hip_z
    distance = math.hypot(ox, oz)
    ax, az = ox / distance, oz / distance
    distance = min(distance, thigh + shank - 1e-9)
    along = (thigh * thigh - shank * shank + distance * distance) / (2.0 * distance)
    across = math.sqrt(max(0.0, thigh * thigh - along * along))
    # the perpendicular to the hip-ankle line that points forward
    px, pz = (-az, ax) if -az >= 0.0 else (az, -ax)
    return hip_x + ax * along + px * across, hip_z + az * along + pz * across


LEGS = tuple(
    (J[f"KNEE_{side}"], J[f"ANKLE_{side}"], J[f"FOOT_{side}"], sign)
    for side, sign in (("LEFT", 1.0), ("RIGHT", -1.0))
)
ARM_CHAIN = {
    side: np.array([J[f"{name}_{side}"] for name in ("ELBOW", "WRIST", "HAND", "HANDTIP", "THUMB")])
    for side in ("LEFT", "RIGHT")
}
# the hanging arm's joints relative to its shoulder (x, z), as fractions of H
_HANGING_ARM = TEMPLATE[ARM_CHAIN["LEFT"]] - TEMPLATE[J["SHOULDER_LEFT"]]
ARM_OFFSETS_X, ARM_OFFSETS_Z = _HANGING_ARM[:, 0].copy(), _HANGING_ARM[:, 2].copy()


def _walk_legs(joints: FloatArray, h: float, phase: float, step_m: float) -> None:
    """Feet apart along x by the gait, knees bent forward, the swing foot lifted; arms swing opposite."""
    swing, cycle = math.sin(phase), math.cos(phase)
    hip_z = HIP_Z * h
    for knee, ankle, foot, sign in LEGS:
        lift = 0.04 * h * abs(cycle) if sign * cycle > 0.0 else 0.0  # the swing foot is off the ground
        ankle_x, ankle_z = sign * swing * step_m / 2.0, ANKLE_Z * h + lift
        # a foot ahead of or behind the hip rises (heel off, toe off) as far as the leg is short
        leg = 0.999 * (THIGH + SHANK) * h
        ankle_z = max(ankle_z, hip_z - math.sqrt(max(0.0, leg * leg - ankle_x * ankle_x)))
        knee_x, knee_z = _knee(0.0, hip_z, ankle_x, ankle_z, THIGH * h, SHANK * h)
        joints[knee, 0], joints[knee, 2] = knee_x, knee_z
        joints[ankle, 0], joints[ankle, 2] = ankle_x, ankle_z
        joints[foot, 0], joints[foot, 2] = ankle_x + 0.10 * h, ankle_z - 0.029 * h
    for side, sign in (("LEFT", 1.0), ("RIGHT", -1.0)):
        _rotate_arm(joints, side, -sign * swing * 0.35, h)  # each arm swings against the leg on its side


def _rotate_arm(joints: FloatArray, side: str, pitch: float, h: float) -> None:
    """The hanging arm swung forward (pitch > 0) about the shoulder's y axis."""
    shoulder = J[f"SHOULDER_{side}"]
    sx, sz = joints[shoulder, 0], joints[shoulder, 2]
    c, s = math.cos(pitch), math.sin(pitch)
    chain = ARM_CHAIN[side]
    joints[chain, 0] = sx + h * (c * ARM_OFFSETS_X - s * ARM_OFFSETS_Z)
    joints[chain, 2] = sz + h * (s * ARM_OFFSETS_X + c * ARM_OFFSETS_Z)


def _lean(joints: FloatArray, angle: float) -> None:
    """Bend the trunk forward by ``angle`` about the pelvis (hips and legs stay)."""
    pelvis = joints[J["PELVIS"]].copy()
    c, s = math.cos(angle), math.sin(angle)
    upper = joints[UPPER_BODY]
    dx, dz = upper[:, 0] - pelvis[0], upper[:, 2] - pelvis[2]
    upper[:, 0] = pelvis[0] + c * dx + s * dz
    upper[:, 2] = pelvis[2] - s * dx + c * dz
    joints[UPPER_BODY] = upper


def _lean_needed(pelvis: FloatArray, shoulder: FloatArray, target: FloatArray, reach_m: float) -> float:
    """The smallest forward lean (about the pelvis, up to MAX_LEAN_RAD) that brings the shoulder
    within ``reach_m`` of the target. With d = target - pelvis and r = shoulder - pelvis, the
    shoulder after a lean L is within reach when A cos L + B sin L >= M (see below)."""
    dx, dy, dz = (float(v) for v in target - pelvis)
    rx, ry, rz = (float(v) for v in shoulder - pelvis)
    a, b = dx * rx + dz * rz, dx * rz - dz * rx
    m = (dx * dx + dy * dy + dz * dz + rx * rx + ry * ry + rz * rz - reach_m * reach_m) / 2.0 - dy * ry
    radius = math.hypot(a, b)
    if m <= a:  # already within reach upright
        return 0.0
    if radius < 1e-12 or m > radius:  # out of reach however far the trunk bends
        return MAX_LEAN_RAD
    lean = math.atan2(b, a) - math.acos(m / radius)
    if lean < 0.0:
        lean += 2.0 * math.pi
    return min(lean, MAX_LEAN_RAD)


def _reach(joints: FloatArray, h: float, target_body: FloatArray, extension: float, side: str) -> None:
    """Lean as far as needed (up to MAX_LEAN_RAD) and put the hand on the way to the target."""
    arm = ARM_TO_HAND * h
    shoulder_index = J[f"SHOULDER_{side}"]
    lean = _lean_needed(joints[J["PELVIS"]], joints[shoulder_index], target_body, 0.95 * arm)
    if lean > 0.0:
        _lean(joints, lean * extension)
    shoulder = joints[shoulder_index]
    hanging_hand = joints[J[f"HAND_{side}"]].copy()
    offset = target_body - shoulder
    distance = math.sqrt(float(offset @ offset))
    direction = offset / distance if distance > 1e-9 else np.array([1.0, 0.0, 0.0])
    reached = shoulder + direction * min(distance, 0.98 * arm)
    hand = hanging_hand + (reached - hanging_hand) * extension
    outward = np.array([0.0, 1.0 if side == "LEFT" else -1.0, -1.0])
    elbow = _two_link(shoulder, hand, UPPER_ARM * h, (FOREARM + HAND / 2) * h, outward)
    forearm = hand - elbow
    length = math.sqrt(float(forearm @ forearm))
    unit = forearm / length if length > 1e-9 else direction
    wrist = elbow + unit * (FOREARM * h)
    chain = ARM_CHAIN[side]  # elbow, wrist, hand, handtip, thumb
    joints[chain] = np.stack(
        [
            elbow,
            wrist,
            hand,
            hand + unit * (HAND / 2 * h),
            wrist + unit * (0.03 * h) + np.array([0.0, 0.0, 0.02 * h]),
        ]
    )


def skeleton(pose: BodyPose) -> FloatArray:
    """The 32 joints (cell frame, m) of a person in ``pose``."""
    h = pose.height_m
    joints: FloatArray = TEMPLATE * h
    if pose.posture in (Posture.WALKING, Posture.LEAVING) and pose.step_m > 0.0:
        _walk_legs(joints, h, pose.gait_phase_rad, pose.step_m)
    c, s = math.cos(pose.heading_rad), math.sin(pose.heading_rad)
    if pose.reach_to_m is not None and pose.extension > 0.0:
        dx, dy = pose.reach_to_m[0] - pose.x_m, pose.reach_to_m[1] - pose.y_m
        target_body = np.array([c * dx + s * dy, -s * dx + c * dy, pose.reach_to_m[2]])
        _reach(joints, h, target_body, pose.extension, pose.arm.upper())
    world = np.empty_like(joints)
    world[:, 0] = c * joints[:, 0] - s * joints[:, 1] + pose.x_m
    world[:, 1] = s * joints[:, 0] + c * joints[:, 1] + pose.y_m
    world[:, 2] = joints[:, 2]
    return world


def plane_cuts(joints_m: FloatArray, height_m: float, plane_z_m: float) -> list[tuple[float, float, float]]:
    """Where the body's limbs cross the horizontal plane at ``plane_z_m``: (x, y, radius) circles.

    A limb is a capsule between two joints; its cross-section is taken as a circle whose radius
    is interpolated between the two ends (exact for an upright limb, close for a walking one).
    """
    cuts: list[tuple[float, float, float]] = []
    for a, b, radius_a, radius_b in CAPSULES:
        za, zb = joints_m[a, 2], joints_m[b, 2]
        if za == zb or not min(za, zb) <= plane_z_m <= max(za, zb):
            continue
        u = (plane_z_m - za) / (zb - za)
        x = joints_m[a, 0] + u * (joints_m[b, 0] - joints_m[a, 0])
        y = joints_m[a, 1] + u * (joints_m[b, 1] - joints_m[a, 1])
        cuts.append((float(x), float(y), (radius_a + u * (radius_b - radius_a)) * height_m))
    return cuts
