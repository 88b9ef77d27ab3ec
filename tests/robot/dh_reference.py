"""An independent forward kinematics for the cross-checks: standard DH in plain numpy, no pin.

T_i = Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i), written out element by element from the textbook
matrix, and the geometric Jacobian from the z axes and origins of the frames.
"""

from __future__ import annotations

import numpy as np

from plc_runtime.robot.ur5 import ArmParameters


def dh_matrix(theta: float, d: float, a: float, alpha: float) -> np.ndarray:
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    return np.array(
        [
            [ct, -st * ca, st * sa, a * ct],
            [st, ct * ca, -ct * sa, a * st],
            [0.0, sa, ca, d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def frames(arm: ArmParameters, q: np.ndarray, tool: np.ndarray) -> list[np.ndarray]:
    """Base, frames 1..6 and the TCP (``tool`` = 4x4 TCP in the flange frame)."""
    out = [np.eye(4)]
    for i in range(6):
        out.append(out[-1] @ dh_matrix(q[i], arm.d_m[i], arm.a_m[i], arm.alpha_rad[i]))
    out.append(out[-1] @ tool)
    return out


def tcp(arm: ArmParameters, q: np.ndarray, tool: np.ndarray) -> np.ndarray:
    return frames(arm, q, tool)[-1]


def geometric_jacobian(arm: ArmParameters, q: np.ndarray, tool: np.ndarray) -> np.ndarray:
    chain = frames(arm, q, tool)
    p_end = chain[-1][:3, 3]
    columns = []
    for i in range(6):
        z, p = chain[i][:3, 2], chain[i][:3, 3]
        columns.append(np.concatenate((np.cross(z, p_end - p), z)))
    return np.array(columns).T


def translation(x: float, y: float, z: float) -> np.ndarray:
    tool = np.eye(4)
    tool[:3, 3] = (x, y, z)
    return tool
