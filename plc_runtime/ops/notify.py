"""The systemd notify protocol, written directly on ``$NOTIFY_SOCKET`` (docs/service.md).

READY=1 once the first scan is published and RTDE listens; WATCHDOG=1 from the asyncio side only
while the published image is younger than the scan's watchdog (``scan.watchdog_s``), so a
stalled scan stops the pings and systemd restarts the service; STOPPING=1 on shutdown.
Without ``NOTIFY_SOCKET`` (not run by systemd) nothing is sent.
"""

from __future__ import annotations

import asyncio
import os
import socket

from plc_runtime.ops.published import Published

DEFAULT_PING_S = 1.0  # without WATCHDOG_USEC (systemd sets it from WatchdogSec=)


class Notifier:
    """One datagram socket to the service manager; ``send`` never raises (a notify is best effort)."""

    def __init__(self, address: str | None = None):
        address = address if address is not None else os.environ.get("NOTIFY_SOCKET", "")
        self.address = "\0" + address[1:] if address.startswith("@") else address  # abstract namespace
        self.sent: dict[str, int] = {}
        self.errors = 0
        self._socket: socket.socket | None = None
        if self.address:
            self._socket = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM | socket.SOCK_CLOEXEC)
            self._socket.setblocking(False)

    @property
    def enabled(self) -> bool:
        return self._socket is not None

    def send(self, *states: str) -> None:
        if self._socket is None:
            return
        try:
            self._socket.sendto("\n".join(states).encode(), self.address)
        except OSError:
            self.errors += 1
            return
        for state in states:
            key = state.split("=", 1)[0]
            self.sent[key] = self.sent.get(key, 0) + 1

    def close(self) -> None:
        if self._socket is not None:
            self._socket.close()
            self._socket = None


def ping_interval_s() -> float:
    """Half of systemd's WATCHDOG_USEC when it is set for this process, else ``DEFAULT_PING_S``."""
    usec = os.environ.get("WATCHDOG_USEC", "")
    pid = os.environ.get("WATCHDOG_PID", "")
    if usec.isdigit() and int(usec) > 0 and (not pid or pid == str(os.getpid())):
        return int(usec) / 2e6
    return DEFAULT_PING_S


async def watchdog_loop(notifier: Notifier, published: Published, interval_s: float) -> None:
    """WATCHDOG=1 every ``interval_s`` while the scan's image is younger than ``scan.watchdog_s``."""
    limit_s = published.cfg.scan.watchdog_s
    while True:
        if published.image_age_s() < limit_s:
            notifier.send("WATCHDOG=1")
        await asyncio.sleep(interval_s)
