"""Shared test helpers: paths, a free loopback address per daemon, a running daemon process, the
watchdog margins of a daemon on a shared machine; and which tests run on virtual time only
(``make test`` runs those on every core beside the rest, which run one at a time)."""

from __future__ import annotations

import itertools
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from hypothesis import settings

ROOT = Path(__file__).resolve().parent.parent
CONFIGS = ROOT / "configs"
DATA = Path(__file__).resolve().parent / "data"

# Modules (or folders, ending in "/") whose tests need no wall clock: no daemon, no real-time
# socket, no deadline shorter than a whole command. ``make test`` (tests/run_suite.py) runs them on
# pytest-xdist workers at the lowest CPU priority, beside one process that runs every other test
# one at a time: daemons started side by side take SCHED_FIFO and starve each other's clients on
# two cores (docs/PERFORMANCE.md, "Suite"). A module not listed runs with the wall-clock tests.
VIRTUAL_TIME = (
    "app/test_reference_docs.py",
    "app/test_status.py",
    "bridge/",
    "config/test_config.py",
    "faults/",
    "io/psenscan/test_codec.py",
    "io/psenscan/test_device.py",
    "io/test_",  # io/test_*.py; io/psenscan/test_transport.py talks UDP on the wall clock
    "logic/",
    "ops/test_foxglove.py",
    "robot/",
    "rtde/test_controller.py",
    "rtde/test_fuzz.py",
    "rtde/test_fuzz_captured.py",
    "scan/test_device_problems.py",
    "scan/test_scan.py",
    "sim/",
    "study/",
    "test_geometry.py",
    "test_layout.py",
)
# exceptions inside a listed folder; Dask's workers time out their connections when starved
WALL_CLOCK = ("robot/test_client_socket.py", "study/test_cluster.py")

# The virtual-time tests run at the lowest CPU priority beside the daemons' tests: an example
# may wait seconds for a core, so no property test has a deadline (their properties have no
# timing in them; the timing targets are benchmarks).
settings.register_profile("suite", deadline=None)
settings.load_profile("suite")


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line(
        "markers", "virtual_time: needs no wall clock (VIRTUAL_TIME); make test runs it beside the rest"
    )


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    tests = Path(__file__).resolve().parent
    for item in items:
        name = item.path.resolve().relative_to(tests).as_posix()
        if name.startswith(VIRTUAL_TIME) and not name.startswith(WALL_CLOCK):
            item.add_marker(pytest.mark.virtual_time)


def patient_watchdog(watchdog_s: float = 1.0) -> tuple[str, ...]:
    """``--set`` flags for a daemon on the suite's shared 2 cores: a slow scan or a run of overruns
    must not latch a watchdog stop; only a scan older than ``watchdog_s`` does."""
    return ("--set", f"scan.watchdog_s={watchdog_s}", "--set", "scan.watchdog_sensitivity=100000")


_hosts = itertools.count(10 + (os.getpid() % 50) * 4)


def free_loopback_host() -> str:
    """A loopback address of its own for each daemon: ur_rtde always connects to port 30004."""
    while True:
        n = next(_hosts)
        host = f"127.0.{n // 250}.{n % 250 + 2}"
        with socket.socket() as probe:
            try:
                probe.bind((host, 30004))
            except OSError:
                continue
            return host


def wait_for_port(host: str, port: int, timeout_s: float = 20.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        with socket.socket() as s:
            s.settimeout(0.2)
            if s.connect_ex((host, port)) == 0:
                return
        time.sleep(0.05)
    raise TimeoutError(f"nothing listens on {host}:{port} after {timeout_s} s")


def poll(predicate, timeout_s: float, interval_s: float = 0.01, what: str = "condition"):  # type: ignore[no-untyped-def]
    """Poll ``predicate`` until it returns a truthy value; fail after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"{what} not reached within {timeout_s} s")
        time.sleep(interval_s)


def role_claim(host: str, role: str, port: int = 30004) -> str:
    """The role claim a client of the daemon at ``host:port`` presents (from its token file)."""
    from plc_runtime.rtde import roles

    path = roles.default_token_path(host, port)
    token = poll(lambda: roles.read_token(path, role), 10.0, what=f"the {role} token in {path}")  # type: ignore[arg-type]
    return roles.claim_message(role, token)  # type: ignore[arg-type]


class DaemonProcess:
    """``plc-runtime run`` as a child process bound to its own loopback address."""

    def __init__(self, tmp_path: Path, cell: str, *extra: str, host: str | None = None, wait_s: float = 40.0):
        self.host = host or free_loopback_host()
        self.journal = tmp_path / "journal.jsonl"
        self.cmd = [
            sys.executable,
            "-m",
            "plc_runtime.app.cli",
            "run",
            cell,
            "--set",
            f"rtde.host={self.host}",
            "--journal",
            str(self.journal),
            *extra,
        ]
        self.proc = subprocess.Popen(
            self.cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path
        )
        try:
            wait_for_port(self.host, 30004, wait_s)
        except TimeoutError:
            # a daemon that did not start in time must not outlive the test: nobody else knows it
            # (its scan process dies with it), and a leaked one loads every test after it
            self.proc.kill()
            _, err = self.proc.communicate()
            raise TimeoutError(f"{' '.join(self.cmd)} did not listen in {wait_s} s: {err[-2000:]}") from None

    def stop(self, sig: int = signal.SIGTERM, timeout_s: float = 15.0) -> tuple[int, str, str]:
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
        out, err = self.proc.communicate(timeout=timeout_s)
        return self.proc.returncode, out, err


@pytest.fixture
def daemon_factory(tmp_path: Path) -> Iterator:  # type: ignore[type-arg]
    started: list[DaemonProcess] = []

    def start(cell: str = str(CONFIGS / "cell.yaml"), *extra: str) -> DaemonProcess:
        daemon = DaemonProcess(tmp_path, cell, *extra)
        started.append(daemon)
        return daemon

    yield start
    for daemon in started:
        if daemon.proc.poll() is None:
            daemon.proc.kill()
            daemon.proc.communicate()
