"""The arm's kinematic model: a pin (Pinocchio) model of the UR5 (CB3) or UR5e from DH parameters.

Owns the arms' published numbers (UR's standard DH table, masses and centres of mass from UR's
"DH parameters for calculations of kinematics and dynamics" table, joint limits of UR's ROS 2
description), the two ways the project builds a model (``addJoint`` from DH in code, or
``buildModelFromXML`` on a URDF string written here; no files, no example-robot-data), and
``ArmModel``: forward kinematics, the TCP Jacobian and the pose as UR reports it.

Frames: everything is in the UR controller's *base* frame (the DH base frame: at q = 0 the
stretched arm points along -x), so ``actual_TCP_pose`` is what a real controller reports:
position (m) and rotation vector (rad). The TCP is the flange (``tool0``) times the configured
TCP offset, as UR's ``set_tcp`` defines it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt
import pinocchio as pin

FloatArray = npt.NDArray[np.float64]
ModelSource = Literal["dh", "urdf"]

JOINT_NAMES = ("shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3")
GRAVITY_MPS2 = 9.81


@dataclass(frozen=True, slots=True)
class ArmParameters:
    """One arm's published numbers. Standard DH: T_i = Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i).

    ``com_m`` is each link's centre of mass in its DH link frame i (UR's table); only gravity
    (masses and centres of mass) is used, for the energy objective of the null space.
    """

    name: str
    d_m: tuple[float, ...]
    a_m: tuple[float, ...]
    alpha_rad: tuple[float, ...]
    masses_kg: tuple[float, ...]
    com_m: tuple[tuple[float, float, float], ...]
    position_limits_rad: tuple[float, ...]
    speed_limits_rad_s: tuple[float, ...]
    effort_limits_nm: tuple[float, ...]


_HALF_PI = math.pi / 2
_TWO_PI = 2 * math.pi
# UR allows +-360 deg on every joint; the elbow is limited to +-180 deg as in UR's ROS
# descriptions, since beyond that the forearm hits the upper arm.
_POSITION_LIMITS = (_TWO_PI, _TWO_PI, math.pi, _TWO_PI, _TWO_PI, _TWO_PI)
_SPEED_LIMITS = (math.pi,) * 6  # 180 deg/s on every joint
_COM_M = (
    (0.0, -0.02561, 0.00193),
    (0.2125, 0.0, 0.11336),
    (0.15, 0.0, 0.0265),
    (0.0, -0.0018, 0.01634),
    (0.0, 0.0018, 0.01634),
    (0.0, 0.0, -0.001159),
)

UR5 = ArmParameters(
    name="ur5",
    d_m=(0.089159, 0.0, 0.0, 0.10915, 0.09465, 0.0823),
    a_m=(0.0, -0.425, -0.39225, 0.0, 0.0, 0.0),
    alpha_rad=(_HALF_PI, 0.0, 0.0, _HALF_PI, -_HALF_PI, 0.0),
    masses_kg=(3.7, 8.393, 2.33, 1.219, 1.219, 0.1879),
    com_m=_COM_M,
    position_limits_rad=_POSITION_LIMITS,
    speed_limits_rad_s=_SPEED_LIMITS,
    effort_limits_nm=(150.0, 150.0, 150.0, 28.0, 28.0, 28.0),
)

UR5E = ArmParameters(
    name="ur5e",
    d_m=(0.1625, 0.0, 0.0, 0.1333, 0.0997, 0.0996),
    a_m=(0.0, -0.425, -0.3922, 0.0, 0.0, 0.0),
    alpha_rad=(_HALF_PI, 0.0, 0.0, _HALF_PI, -_HALF_PI, 0.0),
    masses_kg=(3.761, 8.058, 2.846, 1.37, 1.3, 0.365),
    com_m=_COM_M,
    position_limits_rad=_POSITION_LIMITS,
    speed_limits_rad_s=_SPEED_LIMITS,
    effort_limits_nm=(150.0, 150.0, 150.0, 28.0, 28.0, 28.0),
)

ARMS: dict[str, ArmParameters] = {"ur5": UR5, "ur5e": UR5E}


def dh_link(d_m: float, a_m: float, alpha_rad: float) -> pin.SE3:
    """The fixed part of a standard DH link: Tz(d) Tx(a) Rx(alpha)."""
    c, s = math.cos(alpha_rad), math.sin(alpha_rad)
    rotation = np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
    return pin.SE3(rotation, np.array([a_m, 0.0, d_m]))


def tcp_offset(offset_m: Sequence[float], rotation_rad: Sequence[float]) -> pin.SE3:
    """The TCP in the flange frame, as UR's set_tcp: translation and rotation vector."""
    return pin.SE3(pin.exp3(np.asarray(rotation_rad, dtype=float)), np.asarray(offset_m, dtype=float))


def _link_inertia(arm: ArmParameters, index: int, payload_kg: float, tcp: pin.SE3) -> pin.Inertia:
    """Link ``index``'s inertia in its joint frame; the payload sits at the TCP of the last link.

    Rotational inertia is not modelled (only gravity is used), so a small sphere stands in.
    """
    link = dh_link(arm.d_m[index], arm.a_m[index], arm.alpha_rad[index])
    com = link.act(np.asarray(arm.com_m[index]))
    inertia = pin.Inertia.FromSphere(arm.masses_kg[index], 0.02)
    inertia = pin.Inertia(inertia.mass, com, inertia.inertia)
    if index == len(arm.masses_kg) - 1 and payload_kg > 0:
        payload = pin.Inertia.FromSphere(payload_kg, 0.02)
        inertia = inertia + pin.Inertia(payload.mass, (link * tcp).translation, payload.inertia)
    return inertia


def build_from_dh(arm: ArmParameters, tcp: pin.SE3, payload_kg: float = 0.0) -> pin.Model:
    """The model built joint by joint from the DH table, with frames ``tool0`` and ``tcp``."""
    model = pin.Model()
    model.name = arm.name
    model.gravity.linear = np.array([0.0, 0.0, -GRAVITY_MPS2])
    parent = 0
    placement = pin.SE3.Identity()
    for i, name in enumerate(JOINT_NAMES):
        limit = arm.position_limits_rad[i]
        parent = model.addJoint(
            parent,
            pin.JointModelRZ(),
            placement,
            name,
            np.array([arm.effort_limits_nm[i]]),
            np.array([arm.speed_limits_rad_s[i]]),
            np.array([-limit]),
            np.array([limit]),
        )
        model.appendBodyToJoint(parent, _link_inertia(arm, i, payload_kg, tcp), pin.SE3.Identity())
        placement = dh_link(arm.d_m[i], arm.a_m[i], arm.alpha_rad[i])
    _add_tool_frames(model, parent, placement, tcp)
    return model


def _add_tool_frames(model: pin.Model, last_joint: int, flange: pin.SE3, tcp: pin.SE3) -> None:
    model.addFrame(pin.Frame("tool0", last_joint, flange, pin.FrameType.OP_FRAME))
    model.addFrame(pin.Frame("tcp", last_joint, flange * tcp, pin.FrameType.OP_FRAME))


def _origin(placement: pin.SE3) -> str:
    xyz = " ".join(f"{v:.12g}" for v in placement.translation)
    rpy = " ".join(f"{v:.12g}" for v in pin.rpy.matrixToRpy(placement.rotation))
    return f'<origin xyz="{xyz}" rpy="{rpy}"/>'


def urdf_text(arm: ArmParameters, payload_kg: float = 0.0, tcp: pin.SE3 | None = None) -> str:
    """A minimal URDF of the arm in the UR base frame (no meshes: kinematics and gravity only)."""
    tcp = tcp if tcp is not None else pin.SE3.Identity()
    links = ['<link name="base"/>']
    joints = []
    parent, placement = "base", pin.SE3.Identity()
    for i, name in enumerate(JOINT_NAMES):
        child = f"{name}_link"
        inertia = _link_inertia(arm, i, payload_kg, tcp)
        moments = inertia.inertia
        links.append(
            f'<link name="{child}"><inertial>{_origin(pin.SE3(np.eye(3), inertia.lever))}'
            f'<mass value="{inertia.mass:.12g}"/><inertia ixx="{moments[0, 0]:.12g}" ixy="0" ixz="0" '
            f'iyy="{moments[1, 1]:.12g}" iyz="0" izz="{moments[2, 2]:.12g}"/></inertial></link>'
        )
        limit = arm.position_limits_rad[i]
        joints.append(
            f'<joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{child}"/>'
            f'{_origin(placement)}<axis xyz="0 0 1"/><limit lower="{-limit:.12g}" upper="{limit:.12g}" '
            f'effort="{arm.effort_limits_nm[i]:.12g}" velocity="{arm.speed_limits_rad_s[i]:.12g}"/></joint>'
        )
        parent, placement = child, dh_link(arm.d_m[i], arm.a_m[i], arm.alpha_rad[i])
    links.append('<link name="tool0"/>')
    joints.append(
        f'<joint name="flange" type="fixed"><parent link="{parent}"/><child link="tool0"/>'
        f"{_origin(placement)}</joint>"
    )
    return f'<?xml version="1.0"?>\n<robot name="{arm.name}">\n' + "\n".join(links + joints) + "\n</robot>\n"


def build_from_urdf(text: str, tcp: pin.SE3) -> pin.Model:
    """The model parsed by pin from a URDF string (``urdf_text``), with a ``tcp`` frame added."""
    model = pin.buildModelFromXML(text)
    model.gravity.linear = np.array([0.0, 0.0, -GRAVITY_MPS2])
    tool0 = model.getFrameId("tool0")
    frame = model.frames[tool0]
    model.addFrame(pin.Frame("tcp", frame.parentJoint, frame.placement * tcp, pin.FrameType.OP_FRAME))
    return model


class ArmModel:
    """One pin model and its data: TCP pose, TCP Jacobian, the points the camera distance uses.

    Not thread-safe (one ``pin.Data``); every user (client, mirror) builds its own.
    """

    def __init__(
        self,
        arm: ArmParameters,
        tcp_offset_m: Sequence[float] = (0.0, 0.0, 0.0),
        tcp_rotation_rad: Sequence[float] = (0.0, 0.0, 0.0),
        payload_kg: float = 0.0,
        source: ModelSource = "dh",
    ):
        self.arm = arm
        tcp = tcp_offset(tcp_offset_m, tcp_rotation_rad)
        if source == "dh":
            self.model = build_from_dh(arm, tcp, payload_kg)
        else:
            self.model = build_from_urdf(urdf_text(arm, payload_kg, tcp), tcp)
        self.data = self.model.createData()
        self.tcp_frame = self.model.getFrameId("tcp")
        self.elbow_joint = self.model.getJointId("elbow")
        self.wrist_joint = self.model.getJointId("wrist_2")
        self.lower_rad: FloatArray = np.array(self.model.lowerPositionLimit, dtype=float)
        self.upper_rad: FloatArray = np.array(self.model.upperPositionLimit, dtype=float)
        self.speed_limits_rad_s: FloatArray = np.array(self.model.velocityLimit, dtype=float)
        self.effort_limits_nm: FloatArray = np.array(self.model.effortLimit, dtype=float)

    def tcp(self, q: FloatArray) -> pin.SE3:
        """The TCP placement in the base frame."""
        pin.forwardKinematics(self.model, self.data, q)
        return pin.updateFramePlacement(self.model, self.data, self.tcp_frame)

    def tcp_jacobian(self, q: FloatArray) -> tuple[pin.SE3, FloatArray]:
        """TCP placement and its 6x6 Jacobian (linear over angular, at the TCP, base-aligned axes)."""
        jacobian = pin.computeFrameJacobian(self.model, self.data, q, self.tcp_frame, pin.LOCAL_WORLD_ALIGNED)
        return self.data.oMf[self.tcp_frame], jacobian

    def points_m(self, q: FloatArray) -> FloatArray:
        """TCP, wrist (wrist 2 joint) and elbow in the base frame, rows in that order."""
        return self.points_of_frames(self.tcp(q))

    def points_of_frames(self, tcp: pin.SE3) -> FloatArray:
        """``points_m`` from the joint frames ``data`` holds (forward kinematics has run) and the TCP."""
        joints = self.data.oMi
        return np.array(
            [
                tcp.translation,
                joints[self.wrist_joint].translation,
                joints[self.elbow_joint].translation,
            ]
        )

    def tcp_twist(self, q: FloatArray, qd: FloatArray) -> FloatArray:
        """TCP linear and angular velocity in the base frame (what UR reports as actual_TCP_speed)."""
        _, jacobian = self.tcp_jacobian(q)
        return jacobian @ qd

    def gravity_nm(self, q: FloatArray) -> FloatArray:
        torques: FloatArray = pin.computeGeneralizedGravity(self.model, self.data, q)
        return torques

    def gravity_derivative(self, q: FloatArray) -> FloatArray:
        """d(gravity torque)/dq, 6x6."""
        derivative: FloatArray = pin.computeGeneralizedGravityDerivatives(self.model, self.data, q)
        return derivative


def ur_pose(placement: pin.SE3) -> tuple[float, float, float, float, float, float]:
    """Position and rotation vector (angle in [0, pi]), as UR reports ``actual_TCP_pose``."""
    x, y, z = placement.translation
    rx, ry, rz = pin.log3(placement.rotation)
    return (float(x), float(y), float(z), float(rx), float(ry), float(rz))
