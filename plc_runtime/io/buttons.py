"""The e-stop button (two NC channels) and the Reset button, scripted by the fault plan.

``estop`` presses the e-stop: channel a opens at the start and closes at the end, channel b
does both ``skew_s`` later (the two contacts of a real mushroom button never switch at the same
instant). ``reset_edge`` presses Reset for ``duration_s`` (a rising edge at its start);
``reset_static`` holds it TRUE for ``duration_s``. Pure functions of time.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from plc_runtime.image import EStopFrame
from plc_runtime.io.faults import FaultWindow


class Buttons:
    """EStopFrame at time t: the e-stop's two channels and the Reset button."""

    def __init__(self, estop: Sequence[FaultWindow] = (), reset: Sequence[FaultWindow] = ()):
        self.estop = list(estop)
        self.reset = list(reset)
        edges = [
            b
            for w in self.estop
            for b in (w.start_s, w.end_s, w.start_s + w.config.skew_s, w.end_s + w.config.skew_s)
        ]
        edges += [b for w in self.reset for b in (w.start_s, w.end_s)]
        self._edges = sorted(e for e in edges if e != math.inf)
        self._cached = EStopFrame()
        self._cached_from = math.inf
        self._cached_until = -math.inf

    def _compute(self, t_s: float) -> EStopFrame:
        channel_a = not any(w.start_s <= t_s < w.end_s for w in self.estop)
        channel_b = not any(
            w.start_s + w.config.skew_s <= t_s < w.end_s + w.config.skew_s for w in self.estop
        )
        pressed = any(w.active(t_s) for w in self.reset)
        return EStopFrame(channel_a=channel_a, channel_b=channel_b, reset_button=pressed)

    def frame(self, t_s: float) -> EStopFrame:
        if self._cached_from <= t_s < self._cached_until:
            return self._cached
        frame = self._compute(t_s)
        if frame == self._cached:
            frame = self._cached  # keep one object while nothing changes
        after = [e for e in self._edges if e > t_s]
        self._cached, self._cached_from, self._cached_until = frame, t_s, min(after, default=math.inf)
        return frame
