"""A scripted person: where they stand on the floor at any time, from waypoints and speeds.

The person is a pure function of time, so every device that looks at them is too, and a run
is reproducible. They appear at the first waypoint at ``appear_s``, walk in straight lines to
each next waypoint at that waypoint's ``speed_mps`` and wait ``dwell_s`` there.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field

from plc_runtime.schema import rule


@dataclass(frozen=True, slots=True)
class Waypoint:
    x_m: float = field(metadata=rule(doc="Floor position in the cell frame"))
    y_m: float = field(metadata=rule(doc="Floor position in the cell frame"))
    speed_mps: float = field(default=1.0, metadata=rule(gt=0, doc="Walking speed towards this waypoint"))
    dwell_s: float = field(default=0.0, metadata=rule(ge=0, doc="Time spent standing here"))


@dataclass(frozen=True, slots=True)
class PersonConfig:
    name: str = field(metadata=rule(doc="Name in traces"))
    waypoints: tuple[Waypoint, ...] = field(metadata=rule(doc="The path, in order"))
    appear_s: float = field(default=0.0, metadata=rule(ge=0, doc="When the person enters the scene"))
    leave_after_last: bool = field(default=False, metadata=rule(doc="Vanish after the last waypoint's dwell"))


class ScriptedPerson:
    """Floor position (x, y) of one person at time t, or None while they are not in the scene."""

    def __init__(self, cfg: PersonConfig):
        self.name = cfg.name
        self._appear_s = cfg.appear_s
        # Piecewise-linear path: at time knots[i] the person is at points[i].
        knots: list[float] = []
        points: list[tuple[float, float]] = []
        t = cfg.appear_s
        previous: tuple[float, float] | None = None
        for wp in cfg.waypoints:
            here = (wp.x_m, wp.y_m)
            if previous is not None:
                t += math.dist(previous, here) / wp.speed_mps
            knots.append(t)
            points.append(here)
            t += wp.dwell_s
            knots.append(t)
            points.append(here)
            previous = here
        self._knots = knots
        self._points = points
        self._end_s = t if cfg.leave_after_last else math.inf

    @property
    def end_s(self) -> float:
        """Time of the last waypoint's departure (the end of the script)."""
        return self._knots[-1] if self._knots else self._appear_s

    def position(self, t_s: float) -> tuple[float, float] | None:
        if not self._points or t_s < self._appear_s or t_s >= self._end_s:
            return None
        i = bisect.bisect_right(self._knots, t_s)
        if i >= len(self._knots):
            return self._points[-1]
        t0, t1 = self._knots[i - 1], self._knots[i]
        (x0, y0), (x1, y1) = self._points[i - 1], self._points[i]
        a = 0.0 if t1 <= t0 else (t_s - t0) / (t1 - t0)
        return (x0 + a * (x1 - x0), y0 + a * (y1 - y0))
