"""The progress bar of ``plc-runtime simulate`` on stderr (never in the output files).

On a terminal one line is redrawn at most every 0.2 s: percentage, a bar, simulated time and the
speed as a multiple of real time. Elsewhere (a log, CI) a plain line every 10 %.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import TextIO

WIDTH = 30


class ProgressLine:
    """Where a progress line goes: on a terminal one line redrawn at most every 0.2 s; elsewhere
    (a log, CI) a plain line each time the share passes a further 10 %."""

    def __init__(self, stream: TextIO, enabled: bool):
        self.stream = stream
        self.enabled = enabled
        self.tty = enabled and stream.isatty()
        self._last_draw = -1.0
        self._last_decile = -1

    def show(self, share: float, line: Callable[[], str], now: float) -> None:
        if not self.enabled:
            return
        if self.tty:
            if now - self._last_draw >= 0.2:
                self._last_draw = now
                self.stream.write("\r" + line() + "\033[K")
                self.stream.flush()
            return
        decile = int(10 * share)
        if decile > self._last_decile:
            self._last_decile = decile
            self.stream.write(line() + "\n")
            self.stream.flush()

    @property
    def complete_shown(self) -> bool:
        """A plain log already has its 100 % line."""
        return not self.tty and self._last_decile >= 10

    def end(self, line: str) -> None:
        if not self.enabled:
            return
        self.stream.write(("\r" + line + "\033[K\n") if self.tty else line + "\n")
        self.stream.flush()


class Progress:
    def __init__(self, total_s: float, stream: TextIO, enabled: bool = True):
        self.total_s = max(total_s, 1e-9)
        self.enabled = enabled
        self.out = ProgressLine(stream, enabled)
        self._start = time.monotonic()
        self._calls = 0

    def update(self, t_s: float) -> None:
        """Called every scan; looks at the wall clock only every 64 calls."""
        if not self.enabled:
            return
        self._calls += 1
        if self._calls % 64:
            return
        now = time.monotonic()
        self.out.show(t_s / self.total_s, lambda: self.line(t_s, now), now)

    def line(self, t_s: float, now: float) -> str:
        share = min(1.0, t_s / self.total_s)
        filled = int(WIDTH * share)
        elapsed = max(now - self._start, 1e-9)
        return (
            f"{100 * share:3.0f}% |{'#' * filled}{'-' * (WIDTH - filled)}| "
            f"t {t_s:7.1f} / {self.total_s:.1f} s  x{t_s / elapsed:.1f} real time"
        )

    def close(self, t_s: float) -> None:
        self.out.end(self.line(t_s, time.monotonic()))
