"""The robot client's step is locked to the last bit over a recorded task: 3000 steps (24 s) of the
sorting task on configs/cell.yaml at full and collaborative speed in turns, with category 1 and 2
stops, hash every step's registers and arm state (q, qd, the reference, the report) to the value
recorded before the step was made faster (docs/PERFORMANCE.md), both with the control step's
kernels compiled (robot/kernels.py, the jit extra) and run as Python.

A change meant to alter the control law regenerates it on purpose:
``python tests/robot/test_step_bits.py`` prints it (and says so in its commit)."""

from __future__ import annotations

import hashlib
import struct
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import pytest  # noqa: E402

from plc_runtime.config.load import load_cell  # noqa: E402
from plc_runtime.robot import kernels  # noqa: E402
from plc_runtime.robot.step import RobotStep, clear_cell_package  # noqa: E402
from plc_runtime.rtde import registers as reg  # noqa: E402

# regenerated on purpose when the shipped cell got its guarding (its task's points and transit)
EXPECTED = "e187f4ad334e55fa06b4c02af3fd29392ec23903fbef0870db85080e39c58ee9"
STEPS = 3000
PERIOD_S = 0.008


def package(k: int) -> dict[str, Any]:
    """Full speed, collaborative speed, a category 2 stop, a category 1 stop, in turns of 1.6 s."""
    values = clear_cell_package(42.0 + k * PERIOD_S)
    phase = (k // 200) % 5
    values["speed_scaling"] = (1.0, 0.5, 1.0, 0.0, 0.0)[phase]
    if phase >= 3:
        values[reg.OUT_STOP] = True
        values[reg.OUT_STOP_CATEGORY] = 2 if phase == 3 else 1
    return values


def digest(compiled: bool = True) -> str:
    robot = RobotStep(load_cell(ROOT / "configs" / "cell.yaml"))
    if not compiled:
        robot.arm._update.compiled = robot.arm._task_parts.compiled = None
    h = hashlib.sha256()
    for k in range(STEPS):
        registers = robot.step(package(k))
        arm, report = robot.arm, robot.report
        assert report is not None
        h.update(repr(registers).encode())
        for array in (arm.q, arm.qd, arm.q_ref, arm.qd_ref):
            h.update(array.tobytes())
        h.update(struct.pack("<5d", report.path_rate, report.applied_fraction, report.lyapunov_v,
                             report.lyapunov_v_seed, report.limit_scale))  # fmt: skip
        h.update(bytes((report.violation, report.standstill, report.braked)))
        h.update(struct.pack("<4d", *robot.tcp_cell_m, robot.tcp_speed_mps))
    return h.hexdigest()


def test_robot_step_gives_the_recorded_bits_as_python() -> None:
    assert digest(compiled=False) == EXPECTED


def test_robot_step_gives_the_recorded_bits_compiled() -> None:
    pytest.importorskip("numba")
    compiled, arm = kernels.load(), RobotStep(load_cell(ROOT / "configs" / "cell.yaml")).arm
    assert compiled is not None and arm._update.compiled is compiled.update
    assert digest(compiled=True) == EXPECTED


if __name__ == "__main__":
    print(digest())
