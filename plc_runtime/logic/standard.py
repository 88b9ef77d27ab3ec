"""IEC 61131-3 standard function blocks: edge triggers, bistables and timers.

Each block is a small class with explicit state, called once per scan; timers count the ``dt``
they are passed and never read a clock (DESIGN 3).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(slots=True)
class RTrig:
    """R_TRIG: Q is TRUE for the one scan in which CLK goes FALSE -> TRUE."""

    _last: bool = False

    def __call__(self, clk: bool) -> bool:
        q = clk and not self._last
        self._last = clk
        return q


@dataclass(slots=True)
class FTrig:
    """F_TRIG: Q is TRUE for the one scan in which CLK goes TRUE -> FALSE."""

    _last: bool = False

    def __call__(self, clk: bool) -> bool:
        q = self._last and not clk
        self._last = clk
        return q


@dataclass(slots=True)
class SR:
    """SR: set-dominant bistable, Q1 = S1 OR (Q1 AND NOT R)."""

    q1: bool = False

    def __call__(self, s1: bool, r: bool) -> bool:
        self.q1 = s1 or (self.q1 and not r)
        return self.q1


@dataclass(slots=True)
class RS:
    """RS: reset-dominant bistable, Q1 = NOT R1 AND (Q1 OR S)."""

    q1: bool = False

    def __call__(self, s: bool, r1: bool) -> bool:
        self.q1 = not r1 and (self.q1 or s)
        return self.q1


@dataclass(slots=True)
class TON:
    """TON: Q goes TRUE once IN has been TRUE for PT; ET counts up to PT; IN FALSE resets."""

    pt_s: float
    et_s: float = 0.0
    q: bool = False

    def __call__(self, in_: bool, dt_s: float) -> bool:
        if in_:
            self.et_s = min(self.pt_s, self.et_s + dt_s)
        else:
            self.et_s = 0.0
        self.q = in_ and self.et_s >= self.pt_s
        return self.q


@dataclass(slots=True)
class TOF:
    """TOF: Q follows IN up, and stays TRUE for PT after IN goes FALSE."""

    pt_s: float
    et_s: float = 0.0
    q: bool = False

    def __call__(self, in_: bool, dt_s: float) -> bool:
        if in_:
            self.et_s = 0.0
            self.q = True
        elif self.q:
            self.et_s = min(self.pt_s, self.et_s + dt_s)
            self.q = self.et_s < self.pt_s
        return self.q


@dataclass(slots=True)
class TP:
    """TP: a rising edge of IN starts a pulse of length PT that cannot be retriggered."""

    pt_s: float
    et_s: float = 0.0
    q: bool = False
    _last_in: bool = False

    def __call__(self, in_: bool, dt_s: float) -> bool:
        if self.q:
            self.et_s = min(self.pt_s, self.et_s + dt_s)
            if self.et_s >= self.pt_s:
                self.q = False
        elif in_ and not self._last_in:
            self.q = True
            self.et_s = 0.0
        elif not in_ and self.et_s >= self.pt_s:
            self.et_s = 0.0
        self._last_in = in_
        return self.q
