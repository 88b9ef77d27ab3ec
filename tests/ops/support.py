"""Helpers of the plant-interface tests: a daemon with interfaces on, free ports, the journal's lines."""

from __future__ import annotations

import json
import socket
from pathlib import Path
from typing import Any

from tests.conftest import DATA, DaemonProcess, free_loopback_host, patient_watchdog, wait_for_port

HMI_WALK = str(DATA / "hmi_walk.yaml")
# the suite shares 2 cores with other processes: a slow scan must not latch a watchdog stop here
PATIENT = patient_watchdog()


def free_port(host: str) -> int:
    with socket.socket() as probe:
        probe.bind((host, 0))
        return int(probe.getsockname()[1])


def journal(path: Path) -> list[dict[str, Any]]:
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text(encoding="utf-8").splitlines() if line.strip()]


def start_daemon(
    tmp_path: Path, cell: str, *extra: str, wait: tuple[str, int] | None = None
) -> DaemonProcess:
    """``plc-runtime run`` with ``extra`` flags; ``wait`` = the interface's (host, port) to wait for."""
    host = free_loopback_host()
    daemon = DaemonProcess(tmp_path, cell, *extra, host=host)
    if wait is not None:
        wait_for_port(*wait)
    return daemon
