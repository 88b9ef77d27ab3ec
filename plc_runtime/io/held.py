"""A device's last frame and the interval of time in which it cannot change.

Devices compute a frame at a sample time and know when the next thing that could change it
happens (a frame instant, a test pulse, a delivery, a fault boundary); until then they hand out
the same object. Sampling an earlier time than the one computed falls outside the interval, so
the frame is computed again: the cache never changes what a device reports.
"""

from __future__ import annotations

import math
from typing import Generic, TypeVar

T = TypeVar("T")


class Held(Generic[T]):
    def __init__(self, value: T):
        self.value = value
        self._from = math.inf
        self._until = -math.inf

    def covers(self, t_s: float) -> bool:
        return self._from <= t_s < self._until

    def hold(self, value: T, from_s: float, until_s: float) -> T:
        self.value, self._from, self._until = value, from_s, until_s
        return value

    def forget(self) -> None:
        self._until = -math.inf
