"""SF_Equivalent and SF_Antivalent: two channels that must agree within a discrepancy time.

No Reset and no restart interlock (PLCopen: never use them alone; chain them into SF_ESPE or
SF_EmergencyStop). The output is TRUE only while both channels are active; it drops at once
when either drops. After leaving the enabled state both channels must return to inactive
(Init) before the output can come back, and an error clears the same way.

Transitions (reference/safety.md 4.3, v1.0 order of evaluation, v2.01 codes):
  8801 Init:    A AND NOT B -> 8802; B AND NOT A -> 8804; A AND B -> 8000
  8802 wait B:  elapsed -> C010; NOT A -> 8801; B -> 8000
  8804 wait A:  elapsed -> C020; NOT B -> 8801; A -> 8000
  8000:         NOT A AND NOT B -> 8801; A <> B -> 8806
  8806:         NOT A AND NOT B -> 8801; elapsed -> C030
  C010/20/30:   NOT A AND NOT B -> 8801
The discrepancy timer starts at 0 in the scan that enters 8802, 8804 or 8806 and counts the
``dt`` of later scans (logic/standard.py's timer convention).
"""

from __future__ import annotations

from enum import IntEnum

from plc_runtime.logic.plcopen.safety_block import ENABLED, IDLE, SafetyBlock
from plc_runtime.logic.standard import TIME_EPSILON_S


class EquivalentDiag(IntEnum):
    IDLE = 0x0000
    INIT = 0x8801
    WAIT_FOR_B = 0x8802
    WAIT_FOR_A = 0x8804
    ENABLED = 0x8000
    FROM_ACTIVE_WAIT = 0x8806
    DISCREPANCY_WAITING_FOR_B = 0xC010
    DISCREPANCY_WAITING_FOR_A = 0xC020
    DISCREPANCY_FROM_ACTIVE = 0xC030


_INIT = 0x8801
_WAIT_B = 0x8802
_WAIT_A = 0x8804
_FROM_ACTIVE = 0x8806
_ERROR_B = 0xC010
_ERROR_A = 0xC020
_ERROR_ACTIVE = 0xC030


class Equivalent(SafetyBlock):
    """SF_Equivalent: S_ChannelA and S_ChannelB both TRUE = active (e.g. an OSSD pair)."""

    TYPE_NAME = "SF_Equivalent"
    __slots__ = ("discrepancy_s", "waited_s")

    def __init__(self, discrepancy_s: float):
        super().__init__()
        self.discrepancy_s = discrepancy_s
        self.waited_s = 0.0

    def __call__(self, activate: bool, channel_a: bool, channel_b: bool, dt_s: float) -> bool:
        state = self.state
        if not activate:
            self.state = IDLE
            return False
        if state == IDLE:
            self.state = _INIT
            return False
        if state == ENABLED:
            if not channel_a and not channel_b:
                self.state = _INIT
            elif channel_a != channel_b:
                self.state = _FROM_ACTIVE
                self.waited_s = 0.0
            return self.state == ENABLED
        if state == _INIT:
            if channel_a and channel_b:
                self.state = ENABLED
            elif channel_a:
                self.state = _WAIT_B
                self.waited_s = 0.0
            elif channel_b:
                self.state = _WAIT_A
                self.waited_s = 0.0
            return self.state == ENABLED
        if state in (_WAIT_B, _WAIT_A, _FROM_ACTIVE):
            self.waited_s += dt_s
            elapsed = self.waited_s >= self.discrepancy_s - TIME_EPSILON_S
            if state == _FROM_ACTIVE:
                if not channel_a and not channel_b:
                    self.state = _INIT
                elif elapsed:
                    self.state = _ERROR_ACTIVE
            elif state == _WAIT_B:
                if elapsed:
                    self.state = _ERROR_B
                elif not channel_a:
                    self.state = _INIT
                elif channel_b:
                    self.state = ENABLED
            else:
                if elapsed:
                    self.state = _ERROR_A
                elif not channel_b:
                    self.state = _INIT
                elif channel_a:
                    self.state = ENABLED
            return self.state == ENABLED
        # an error state: cleared only by both channels returning to inactive
        if not channel_a and not channel_b:
            self.state = _INIT
        return False


class Antivalent(Equivalent):
    """SF_Antivalent: S_ChannelNC TRUE and S_ChannelNO FALSE = active (one NC plus one NO contact).

    The same state machine as SF_Equivalent with channel A = NC and channel B = NOT NO, so
    8802 waits for NO to drop and 8804 for NC to rise.
    """

    TYPE_NAME = "SF_Antivalent"
    __slots__ = ()

    def __call__(self, activate: bool, channel_nc: bool, channel_no: bool, dt_s: float) -> bool:
        return Equivalent.__call__(self, activate, channel_nc, not channel_no, dt_s)
