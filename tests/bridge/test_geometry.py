"""The bridge's geometry: the pin model's FK of the controller's joints, unknown while the link is down."""

from __future__ import annotations

from plc_runtime.bridge.bridge import Bridge
from plc_runtime.bridge.link import RobotLink
from plc_runtime.bridge.slider import SliderPolicy
from plc_runtime.config.load import load_cell
from plc_runtime.rtde.controller import RtdeInputs
from tests.conftest import CONFIGS


def test_geometry_is_the_fk_of_the_joints_and_none_while_the_link_is_down() -> None:
    cfg = load_cell(CONFIGS / "cell.yaml")
    bridge = Bridge(cfg, "127.0.16.61")
    link = RobotLink(cfg, "127.0.16.61", bridge.controller, lambda: None, SliderPolicy())
    bridge.link = link
    inputs = RtdeInputs(heartbeat_changes=1, q_rad=tuple(cfg.robot.home_q_rad), qd_rad_s=(0.0,) * 6)
    assert bridge.geometry(inputs, 0.0) is None  # not connected yet: unknown, both quadrants
    link.up = True
    geometry = bridge.geometry(inputs, 0.0)
    assert geometry is not None and geometry.points_m.shape == (3, 3)
    link.up = False
    assert bridge.geometry(inputs, 0.0) is None


def test_a_data_package_becomes_the_robot_registers_of_the_bridges_controller() -> None:
    cfg = load_cell(CONFIGS / "cell.yaml")
    bridge = Bridge(cfg, "127.0.16.62")
    link = RobotLink(cfg, "127.0.16.62", bridge.controller, lambda: None, SliderPolicy())
    q = tuple(cfg.robot.home_q_rad)
    values = {"actual_q": q, "actual_qd": (0.0,) * 6, "safety_mode": 1, "target_speed_fraction": 1.0}
    link._apply(values)
    inputs = bridge.controller.scan_inputs
    assert inputs.q_rad == q and inputs.heartbeat_changes == 1
    assert inputs.robot_status & 0b10  # every joint still: standstill
    assert inputs.target_quadrant in (0, 1)
    moving = {**values, "actual_qd": (0.5,) + (0.0,) * 5}
    link._apply(moving)
    assert not bridge.controller.scan_inputs.robot_status & 0b10
