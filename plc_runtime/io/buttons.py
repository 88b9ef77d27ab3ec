"""The e-stop button (two NC channels) and the Reset button, scripted by the fault plan.

``estop`` presses the e-stop: channel a opens at the start and closes at the end, channel b
does both ``skew_s`` later (the two contacts of a real mushroom button never switch at the same
instant). ``reset_edge`` presses Reset for ``duration_s`` (a rising edge at its start);
``reset_static`` holds it TRUE for ``duration_s``. Pure functions of time.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence

from plc_runtime.config.faults import FaultWindow
from plc_runtime.image import EStopFrame
from plc_runtime.io.held import Held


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
        self._held = Held(EStopFrame())

    def _compute(self, t_s: float) -> EStopFrame:
        channel_a = not any(w.start_s <= t_s < w.end_s for w in self.estop)
        channel_b = not any(
            w.start_s + w.config.skew_s <= t_s < w.end_s + w.config.skew_s for w in self.estop
        )
        pressed = any(w.active(t_s) for w in self.reset)
        return EStopFrame(channel_a=channel_a, channel_b=channel_b, reset_button=pressed)

    def frame(self, t_s: float) -> EStopFrame:
        if self._held.covers(t_s):
            return self._held.value
        frame = self._compute(t_s)
        if frame == self._held.value:
            frame = self._held.value  # keep one object while nothing changes
        i = bisect.bisect_right(self._edges, t_s)
        return self._held.hold(frame, t_s, self._edges[i] if i < len(self._edges) else math.inf)
