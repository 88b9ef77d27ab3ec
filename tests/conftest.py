"""Shared test helpers: paths, a free loopback address per daemon, a running daemon process."""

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

ROOT = Path(__file__).resolve().parent.parent
CONFIGS = ROOT / "configs"
DATA = Path(__file__).resolve().parent / "data"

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
