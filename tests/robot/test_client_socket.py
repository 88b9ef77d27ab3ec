"""The robot client over real sockets: the daemon and the client as child processes, ur_rtde watching."""

from __future__ import annotations

import asyncio
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from plc_runtime.config.load import load_cell
from plc_runtime.robot.step import arm_model
from plc_runtime.robot.ur5 import ur_pose
from plc_runtime.rtde.client import RtdeClient
from tests.conftest import CONFIGS, DaemonProcess, patient_watchdog, poll

rtde_receive = pytest.importorskip("rtde_receive")

CELL = CONFIGS / "cell.yaml"
HOME_Q = load_cell(CELL).robot.home_q_rad
# Wide margin: on a busy 2-core machine the daemon can stall past the default 100 ms watchdog.
WATCHDOG_S = 0.5
# ...and its scan can overrun often enough to trip the scan watchdog, which latches a stop until a
# Reset; these tests are about the client, so the daemons get a tolerant scan watchdog.
TOLERANT = patient_watchdog()


def start_robot(host: str, *extra: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "plc_runtime.app.cli", "robot", str(CELL), "--host", host,
         "--set", f"robot.client_watchdog_s={WATCHDOG_S}", *extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def wait_until_moving(host: str, timeout_s: float) -> float:
    """Poll ur_rtde until the arm the daemon reports has left home and moves; returns the wait."""
    started = time.monotonic()
    receive = rtde_receive.RTDEReceiveInterface(host)
    try:
        poll(
            lambda: (
                np.linalg.norm(receive.getActualTCPSpeed()[:3]) > 0.05
                and np.abs(np.array(receive.getActualQ()) - HOME_Q).max() > 1e-3
            ),
            timeout_s,
            what="ur_rtde sees the arm move",
        )
        assert receive.getRuntimeState() == 2  # PLAYING while the client runs
    finally:
        receive.disconnect()
    return time.monotonic() - started


def stop(proc: subprocess.Popen[str]) -> tuple[int, str]:
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
    out, _ = proc.communicate(timeout=15)
    return proc.returncode, out


def test_the_arm_moves_within_two_seconds_and_every_package_is_one_consistent_arm(daemon_factory) -> None:  # type: ignore[no-untyped-def]
    daemon = daemon_factory(str(CELL), *TOLERANT)
    robot = start_robot(daemon.host)
    try:
        assert robot.stdout is not None
        assert robot.stdout.readline().startswith("connected to")
        assert wait_until_moving(daemon.host, 6.0) < 2.0 + 1.0  # 2 s, plus a margin for ur_rtde's own start
        model = arm_model(load_cell(CELL))

        async def read_packages() -> list[dict[str, object]]:
            client = RtdeClient(daemon.host, 30004)
            await client.connect()
            await client.negotiate()
            await client.setup_outputs(
                ["actual_q", "actual_qd", "target_q", "actual_TCP_pose", "actual_TCP_speed"], 125.0
            )
            await client.start()
            packages = [await client.receive(1.0) for _ in range(30)]
            await client.close()
            return packages

        for package in asyncio.run(read_packages()):
            q, qd = np.array(package["actual_q"]), np.array(package["actual_qd"])
            assert package["target_q"] == package["actual_q"]
            assert np.allclose(package["actual_TCP_pose"], ur_pose(model.tcp(q)), atol=1e-9)
            assert np.allclose(package["actual_TCP_speed"], model.tcp_jacobian(q)[1] @ qd, atol=1e-9)
    finally:
        code, out = stop(robot)
    assert code == 0 and "parts sorted" in out and "time at each speed level" in out


def test_sigkill_of_the_daemon_stops_the_client_with_link_lost_and_exit_3(daemon_factory) -> None:  # type: ignore[no-untyped-def]
    daemon = daemon_factory(str(CELL), *TOLERANT)
    robot = start_robot(daemon.host)
    try:
        wait_until_moving(daemon.host, 8.0)
        killed_at = time.monotonic()
        daemon.proc.send_signal(signal.SIGKILL)
        robot.wait(timeout=10)
        elapsed = time.monotonic() - killed_at
    finally:
        code, out = stop(robot)
    assert code == 3
    assert "link lost" in out and "arm stopped (category 1) and held" in out
    assert elapsed <= WATCHDOG_S + 0.5


def test_with_reconnect_the_client_holds_and_resumes_on_a_new_daemon(tmp_path: Path) -> None:
    (tmp_path / "a").mkdir()
    first = DaemonProcess(tmp_path / "a", str(CELL), *TOLERANT)
    robot = start_robot(first.host, "--reconnect")
    second: DaemonProcess | None = None
    try:
        wait_until_moving(first.host, 8.0)
        first.proc.send_signal(signal.SIGKILL)
        first.proc.communicate()
        assert robot.poll() is None  # without a controller it holds the arm and keeps trying
        (tmp_path / "b").mkdir()
        second = DaemonProcess(tmp_path / "b", str(CELL), *TOLERANT, host=first.host)
        try:
            wait_until_moving(second.host, 10.0)
        except AssertionError as exc:  # say what the client and the new daemon saw
            robot.send_signal(signal.SIGTERM)
            robot_out, _ = robot.communicate(timeout=15)
            _, _, daemon_log = second.stop()
            raise AssertionError(f"{exc}\nrobot client:\n{robot_out}\ndaemon log:\n{daemon_log}") from exc
    finally:
        code, out = stop(robot)
        for daemon in (first, second):
            if daemon is not None and daemon.proc.poll() is None:
                daemon.proc.kill()
                daemon.proc.communicate()
    assert "link lost" in out and "reconnecting" in out and "link restored" in out
    assert code == 0
