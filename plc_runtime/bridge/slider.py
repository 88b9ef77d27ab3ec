"""What the bridge writes to the controller's speed slider, and when (docs/bridge.md).

Pure: ``SliderWriter.due(fraction, now_s)`` says whether a write is due and of which value. A
write is due when the value changes and at least once every ``refresh_s`` (1 s), so a controller
that restarted or a slider someone moved on the pendant gets the scan's value back.

Zero is the case users trip over (URCL issue #58: a protective stop on the next slider write
after 0.0; ur_robot_driver issue #737 and PR #738: pausing with 0.0). Policies:

- ``floor`` (default): the slider never goes below ``floor`` (0.01, at most 0.01): while the
  scan's fraction is 0 the arm crawls at 1 % of its programmed speed instead of pausing, and the
  next write is an ordinary change. Stopping is the hardware path's job (OSSDs -> safety PLC ->
  robot safety inputs), never this layer's.
- ``zero``: write 0.0 while the fraction is 0 (the controller pauses and holds), accepting the
  behaviour the references describe on the next write.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

POLICIES = ("floor", "zero")
DEFAULT_FLOOR = 0.01


@dataclass(frozen=True, slots=True)
class SliderPolicy:
    name: str = "floor"
    floor: float = DEFAULT_FLOOR

    def __post_init__(self) -> None:
        if self.name not in POLICIES:
            raise ValueError(f"slider policy {self.name!r}: must be one of {', '.join(POLICIES)}")
        if not 0.0 < self.floor <= DEFAULT_FLOOR:
            raise ValueError(f"slider floor {self.floor!r}: must be in (0, {DEFAULT_FLOOR}]")

    def value(self, fraction: float) -> float:
        """The slider value for the scan's safe fraction (NaN or out of range: the safe end)."""
        if not math.isfinite(fraction) or fraction <= 0.0:
            fraction = 0.0
        fraction = min(fraction, 1.0)
        if self.name == "floor":
            return max(fraction, self.floor)
        return fraction


class SliderWriter:
    """Decides the writes: on every change of the value, and at least once per ``refresh_s``."""

    def __init__(self, policy: SliderPolicy, refresh_s: float = 1.0):
        self.policy = policy
        self.refresh_s = refresh_s
        self.last_value: float | None = None
        self.last_write_s = -math.inf
        self.writes = 0

    def due(self, fraction: float, now_s: float) -> float | None:
        """The value to write now, or None."""
        value = self.policy.value(fraction)
        if value != self.last_value or now_s - self.last_write_s >= self.refresh_s:
            return value
        return None

    def written(self, value: float, now_s: float) -> None:
        self.last_value = value
        self.last_write_s = now_s
        self.writes += 1

    def forget(self) -> None:
        """A new connection: the next check writes whatever the value."""
        self.last_value = None
        self.last_write_s = -math.inf
