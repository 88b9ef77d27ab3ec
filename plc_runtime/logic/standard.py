"""IEC 61131-3 standard function blocks: edge triggers, bistables and timers.

Each block is a small class with explicit state, called once per scan; timers count the ``dt``
they are passed and never read a clock (docs/architecture.md).

Timer convention (the same as an IEC timer that reads the clock at each call): ET is 0 in the
scan where the timer starts and grows by each later scan's ``dt``; Q switches in the first scan
whose ET reaches PT. So with a 2 ms scan a TON with PT = 10 ms sees IN TRUE for five scans
before Q goes TRUE, at exactly 10 ms after IN was first seen.
"""

from __future__ import annotations

from dataclasses import dataclass

# Sums of float periods drift by a few ulps (50 x 0.002 != 0.1); a timer compares with this slack.
TIME_EPSILON_S = 1e-9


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
    """TON: Q goes TRUE once IN has been TRUE for PT; ET counts up to PT; IN FALSE resets both."""

    pt_s: float
    et_s: float = 0.0
    q: bool = False
    _last_in: bool = False

    def __call__(self, in_: bool, dt_s: float) -> bool:
        if not in_:
            self.et_s = 0.0
        elif self._last_in:
            self.et_s = min(self.pt_s, self.et_s + dt_s)
        else:
            self.et_s = 0.0
        self._last_in = in_
        self.q = in_ and self.et_s >= self.pt_s - TIME_EPSILON_S
        return self.q


@dataclass(slots=True)
class TOF:
    """TOF: Q follows IN up, and stays TRUE for PT after IN goes FALSE."""

    pt_s: float
    et_s: float = 0.0
    q: bool = False
    _last_in: bool = False

    def __call__(self, in_: bool, dt_s: float) -> bool:
        if in_:
            self.et_s = 0.0
            self.q = True
        elif self._last_in:
            self.et_s = 0.0  # the falling edge: the off-delay starts now
            self.q = self.pt_s > TIME_EPSILON_S
        elif self.q:
            self.et_s = min(self.pt_s, self.et_s + dt_s)
            self.q = self.et_s < self.pt_s - TIME_EPSILON_S
        self._last_in = in_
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
            self.q = self.et_s < self.pt_s - TIME_EPSILON_S
        elif in_ and not self._last_in:
            self.et_s = 0.0
            self.q = self.pt_s > TIME_EPSILON_S
        elif not in_:
            self.et_s = 0.0  # IEC: ET returns to 0 once the pulse is over and IN is FALSE
        self._last_in = in_
        return self.q
