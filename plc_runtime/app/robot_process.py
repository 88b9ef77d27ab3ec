"""The robot client as a child process of the daemon (``plc-runtime run CELL --robot``).

``make demo`` shows the whole cell from one command: the daemon starts ``plc-runtime robot``
against its own RTDE address once it serves, keeps the client's summary lines, and stops it
(SIGTERM: the client holds the arm, prints its summary and exits) before it closes RTDE, so the
client never reports a lost link on an orderly shutdown. The client's protective stops and link
losses are shown on stderr as they happen. Its status line comes once a second for as long as the
daemon runs, so only a bounded tail of its output is kept (``LINES_KEPT``, and the last
``LINK_LINES_KEPT`` lines about the link): enough for its summary, never a list that grows with
the run (docs/PERFORMANCE.md, "Memory: soak").
"""

from __future__ import annotations

import signal
import subprocess
import sys
import threading
from collections import deque
from collections.abc import Sequence

RELAYED = ("protective stop", "link lost", "link restored")  # client lines shown at once
LINES_KEPT = 64  # the client's last lines (its summary is the last few)
LINK_LINES_KEPT = 16  # its last "link lost" lines, reported when it printed no summary


class RobotProcess:
    """``plc-runtime robot CELL --host H --port P`` in a child process; its stdout is collected."""

    def __init__(self, cell: str, overrides: Sequence[str] = ()):
        self.cell = cell
        self.overrides = list(overrides)
        self.lines: deque[str] = deque(maxlen=LINES_KEPT)
        self.link_lines: deque[str] = deque(maxlen=LINK_LINES_KEPT)
        self._proc: subprocess.Popen[str] | None = None
        self.token_file: str | None = None  # the daemon's --token-file, if it has one
        self._reader: threading.Thread | None = None

    def start(self, host: str, port: int) -> None:
        command = [
            sys.executable,
            "-m",
            "plc_runtime.app.cli",
            "robot",
            self.cell,
            "--host",
            host,
            "--port",
            str(port),
        ]
        for item in self.overrides:
            command += ["--set", item]
        if self.token_file is not None:
            command += ["--token-file", self.token_file]
        self._proc = subprocess.Popen(command, stdout=subprocess.PIPE, text=True, bufsize=1)
        self._reader = threading.Thread(target=self._read, name="robot-client-output", daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self._proc is not None and self._proc.stdout is not None
        for line in self._proc.stdout:
            self.lines.append(line.rstrip("\n"))
            if "link lost" in line:
                self.link_lines.append(line.rstrip("\n"))
            if line.startswith(RELAYED):  # what an operator must see while it happens
                sys.stderr.write(f"robot client: {line}")
                sys.stderr.flush()

    @property
    def returncode(self) -> int | None:
        return None if self._proc is None else self._proc.poll()

    def stop(self, timeout_s: float = 5.0) -> int | None:
        """SIGTERM, wait, then kill if it must; returns the exit code."""
        proc = self._proc
        if proc is None:
            return None
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        if self._reader is not None:
            self._reader.join(timeout_s)
        return proc.returncode

    def summary_lines(self) -> list[str]:
        """The client's own summary (parts sorted, time at each speed level, Lyapunov), as printed."""
        lines = list(self.lines)
        start = next((i for i, line in enumerate(lines) if line.startswith("robot steps")), None)
        return lines[start:] if start is not None else list(self.link_lines)
