"""ur_rtde 1.6.5, unmodified, against the daemon (a child process): receive, IO, many clients."""

from __future__ import annotations

import asyncio
import itertools
import json
import re
import time
from typing import Any

import pytest

rtde_receive = pytest.importorskip("rtde_receive")
rtde_io = pytest.importorskip("rtde_io")

from plc_runtime.config.load import load_cell  # noqa: E402
from plc_runtime.rtde.client import RtdeClient  # noqa: E402
from plc_runtime.rtde.controller import CONSTANTS  # noqa: E402
from tests.conftest import CONFIGS, poll  # noqa: E402

NORMAL = 1


def _log_events(stderr: str, event: str) -> list[dict[str, Any]]:
    lines = [json.loads(line) for line in stderr.splitlines() if line.startswith("{")]
    return [line for line in lines if line.get("event") == event]


def _timestamp_steps(receive: Any, duration_s: float) -> list[float]:
    """Differences between the distinct timestamps ur_rtde shows while polled for ``duration_s``."""
    seen = [receive.getTimestamp()]
    end = time.monotonic() + duration_s
    while time.monotonic() < end:
        stamp = receive.getTimestamp()
        if stamp != seen[-1]:
            seen.append(stamp)
        time.sleep(0.0005)
    return [b - a for a, b in itertools.pairwise(seen)]


async def _read_back(host: str, names: list[str]) -> dict[str, Any]:
    client = RtdeClient(host)
    await client.connect()
    try:
        await client.negotiate()
        await client.setup_outputs(names, 125.0)
        await client.start()
        return await client.receive()
    finally:
        await client.close()


@pytest.mark.parametrize(
    ("cell", "version", "count", "rate_hz"),
    [
        ("cell.yaml", None, 57, 125.0),
        ("cell_ur5e.yaml", None, 58, 500.0),
        ("cell_ur5e.yaml", "[5,23,0,0]", 59, 500.0),
    ],
)
def test_ur_rtde_default_recipe_decodes_for_each_controller_version(
    daemon_factory: Any, cell: str, version: str | None, count: int, rate_hz: float
) -> None:
    extra = ("--set", f"rtde.controller_version={version}") if version else ()
    daemon = daemon_factory(str(CONFIGS / cell), *extra)
    receive = rtde_receive.RTDEReceiveInterface(daemon.host)
    upper = rtde_receive.RTDEReceiveInterface(daemon.host, -1.0, [], False, True)
    try:
        assert receive.isConnected() and upper.isConnected()
        assert receive.getTimestamp() > 40.0
        assert receive.getRobotMode() == 7 and receive.getSafetyMode() == NORMAL
        assert receive.getSafetyStatusBits() == 1 and receive.getRobotStatus() == 1
        assert receive.getSpeedScaling() == 1.0 and receive.getTargetSpeedFraction() == 1.0
        # no robot client yet: the daemon reports the arm at the cell's home pose
        assert receive.getActualQ() == pytest.approx(load_cell(CONFIGS / cell).robot.home_q_rad)
        assert receive.getJointTemperatures() == list(CONSTANTS["joint_temperatures"])
        assert receive.getActualMainVoltage() == 48.0
        assert receive.getPayload() == 1.0 and receive.getPayloadCog() == [0.0, 0.0, 0.05]
        assert receive.getPayloadInertia() == list(CONSTANTS["payload_inertia"])
        # The registers are the last fields: any misparsed field before them would shift these.
        assert [receive.getOutputDoubleRegister(i) for i in range(12, 20)] == [0.0] * 8
        assert upper.getOutputDoubleRegister(36) == 1.0  # the safe fraction
        assert upper.getOutputIntRegister(38) == -1  # stop category: running
        period_s = 1.0 / rate_hz
        steps = _timestamp_steps(receive, 0.6)
        assert steps and min(steps) == pytest.approx(period_s, abs=1e-6)
        assert all(abs(step / period_s - round(step / period_s)) < 1e-3 for step in steps)
    finally:
        receive.disconnect()
        upper.disconnect()
    code, _, err = daemon.stop()
    assert code == 0
    started = _log_events(err, "streaming started")
    assert [(s["variables"], s["rate_hz"]) for s in started] == [(count, rate_hz), (count, rate_hz)]


def test_ur_rtde_user_variables_at_10_hz_get_about_20_packages_in_2_s(daemon_factory: Any) -> None:
    daemon = daemon_factory(str(CONFIGS / "cell_ur5e.yaml"))
    receive = rtde_receive.RTDEReceiveInterface(
        daemon.host, 10.0, ["timestamp", "speed_scaling", "safety_mode"]
    )
    try:
        steps = _timestamp_steps(receive, 2.0)
        assert 17 <= len(steps) <= 22
        # every 50th cycle of the 500 Hz base rate: 0.1 s, or a whole number of periods where a host
        # stall made the scan skip the period of a due cycle (then its summary counts skipped periods)
        periods = [step / 0.1 for step in steps[1:-1]]
        assert all(abs(n - round(n)) < 1e-5 for n in periods), steps
        assert receive.getSpeedScaling() == 1.0 and receive.getSafetyMode() == NORMAL
    finally:
        receive.disconnect()
    code, out, err = daemon.stop()
    assert code == 0
    if any(round(n) > 1 for n in periods):
        skipped = re.search(r"skipped periods (\d+)", out)
        assert skipped is not None and int(skipped.group(1)) > 0, (steps, out)
    assert [(s["variables"], s["rate_hz"]) for s in _log_events(err, "streaming started")] == [(3, 10.0)]


def test_ur_rtde_io_setters_land_in_their_read_back_outputs(daemon_factory: Any) -> None:
    daemon = daemon_factory(str(CONFIGS / "cell_ur5e.yaml"))
    receive = rtde_receive.RTDEReceiveInterface(daemon.host)
    io = rtde_io.RTDEIOInterface(daemon.host)
    upper: Any = None
    try:
        assert io.setSpeedSlider(0.25)
        io.setStandardDigitalOut(2, True)
        io.setConfigurableDigitalOut(1, True)
        io.setToolDigitalOut(1, True)
        io.setAnalogOutputVoltage(1, 0.25)  # ur_rtde sends garbage for channel 0: the mask keeps it out
        io.setInputIntRegister(18, -7)
        io.setInputIntRegister(22, 123456)
        io.setInputDoubleRegister(20, 2.5)
        poll(lambda: receive.getTargetSpeedFraction() == 0.25, 3.0, what="slider 0.25 read back")
        poll(lambda: receive.getDigitalOutState(17), 3.0, what="tool output 1 in bit 17")
        assert receive.getDigitalOutState(2) and receive.getDigitalOutState(9)
        assert receive.getActualDigitalOutputBits() == (1 << 2) | (1 << 9) | (1 << 17)
        assert receive.getStandardAnalogOutput1() == 0.25 and receive.getStandardAnalogOutput0() == 0.0
        assert receive.getSpeedScaling() == 1.0  # the slider never changes the scan's fraction
        names = [
            "input_int_register_18",
            "input_int_register_22",
            "input_double_register_20",
            "actual_configurable_digital_output_bits",
            "analog_io_types",
            "input_int_register_23",
        ]
        back = asyncio.run(_read_back(daemon.host, names))
        assert back["input_int_register_18"] == -7 and back["input_int_register_22"] == 123456
        assert back["input_double_register_20"] == 2.5
        assert back["actual_configurable_digital_output_bits"] == 0b10
        assert back["analog_io_types"] == 0b1000  # output 1 in voltage mode
        assert back["input_int_register_23"] != 0  # ur_rtde's command code register
        io.setStandardDigitalOut(2, False)
        io.setAnalogOutputCurrent(1, 0.5)
        poll(lambda: not receive.getDigitalOutState(2), 3.0, what="standard output 2 cleared")
        poll(lambda: receive.getStandardAnalogOutput1() == 0.5, 3.0, what="analog output 1 = 0.5")
        assert asyncio.run(_read_back(daemon.host, ["analog_io_types"]))["analog_io_types"] == 0
        with pytest.raises(RuntimeError, match="already in use"):
            rtde_io.RTDEIOInterface(daemon.host)
        io.disconnect()
        io.reconnect()
        assert io.setSpeedSlider(0.6)
        poll(lambda: receive.getTargetSpeedFraction() == 0.6, 3.0, what="slider after reconnect")
        io.disconnect()
        upper = rtde_io.RTDEIOInterface(daemon.host, False, True)  # the inputs were released
        upper.setInputIntRegister(42, 99)
        upper.setInputDoubleRegister(46, -1.5)
        poll(
            lambda: (
                asyncio.run(_read_back(daemon.host, ["input_int_register_42", "input_double_register_46"]))
                == {"input_int_register_42": 99, "input_double_register_46": -1.5}
            ),
            3.0,
            what="upper-range registers read back",
        )
        assert receive.isConnected()
    finally:
        for interface in (io, upper):
            if interface is not None and interface.isConnected():
                interface.disconnect()
        receive.disconnect()
    code, _, err = daemon.stop()
    assert code == 0
    assert any("IN_USE" in e["detail"] for e in _log_events(err, "package"))


def test_four_receivers_and_one_io_client_keep_flowing_for_10_s(daemon_factory: Any) -> None:
    daemon = daemon_factory(str(CONFIGS / "cell_ur5e.yaml"))
    receivers = [rtde_receive.RTDEReceiveInterface(daemon.host) for _ in range(4)]
    io = rtde_io.RTDEIOInterface(daemon.host)
    try:
        last_stamp = [r.getTimestamp() for r in receivers]
        last_change = [time.monotonic()] * 4
        longest_gap_s = [0.0] * 4
        sliders = [0.2, 0.4, 0.6, 0.8]
        end = time.monotonic() + 10.0
        step = 0
        while time.monotonic() < end:
            if step % 10 == 0:
                io.setSpeedSlider(sliders[(step // 10) % 4])
            now = time.monotonic()
            for i, receiver in enumerate(receivers):
                stamp = receiver.getTimestamp()
                if stamp != last_stamp[i]:
                    longest_gap_s[i] = max(longest_gap_s[i], now - last_change[i])
                    last_stamp[i], last_change[i] = stamp, now
            step += 1
            time.sleep(0.01)
        now = time.monotonic()
        longest_gap_s = [max(g, now - c) for g, c in zip(longest_gap_s, last_change, strict=True)]
        assert max(longest_gap_s) < 0.25, longest_gap_s
        assert all(r.isConnected() for r in receivers) and io.isConnected()
        final = sliders[((step - 1) // 10) % 4]
        poll(
            lambda: all(r.getTargetSpeedFraction() == final for r in receivers), 2.0, what="last slider seen"
        )
    finally:
        io.disconnect()
        for receiver in receivers:
            receiver.disconnect()
    code, _, _ = daemon.stop()
    assert code == 0
