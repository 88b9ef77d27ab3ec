"""What every PLCopen safety block shares: the DiagCode as state and the outputs read off it.

v2.01 DiagCode bit pattern (reference/safety.md 4.2): 16#0000 idle; 16#8000 output enabled;
16#80xx active without demand; 16#84xx waiting for a Reset (ResetRequest); 16#88xx a safety
demand is active (SafetyDemand); 16#C0xx error; 16#C4xx error whose cause is gone, waiting for
a Reset.
"""

from __future__ import annotations

IDLE = 0x0000
ENABLED = 0x8000
_RESET_REQUEST_BIT = 0x0400
_SAFETY_DEMAND_BIT = 0x0800
_ERROR_PATTERN = 0xC000


def is_error(code: int) -> bool:
    return code & _ERROR_PATTERN == _ERROR_PATTERN


def is_static_reset_error(code: int) -> bool:
    """The codes PLCopen blocks use for a Reset held TRUE where an edge was needed."""
    return code in STATIC_RESET_ERRORS


# C001 / C011 in SF_EmergencyStop, SF_ESPE, SF_OutControl; C001 / C011 / C014 in SF_SafetyRequest.
STATIC_RESET_ERRORS = frozenset({0xC001, 0xC011, 0xC014})


class SafetyBlock:
    """Base of the PLCopen blocks: ``state`` is the DiagCode (an int, for speed in the scan)."""

    TYPE_NAME = "SF_?"
    __slots__ = ("_last_reset", "state")

    def __init__(self) -> None:
        self.state = IDLE
        self._last_reset = False

    def _reset_edge(self, reset: bool) -> bool:
        """R_TRIG on Reset, evaluated first in every call (PLCopen: Reset acts on its rising edge)."""
        edge = reset and not self._last_reset
        self._last_reset = reset
        return edge

    @property
    def diag(self) -> int:
        return self.state

    @property
    def ready(self) -> bool:
        return self.state != IDLE

    @property
    def error(self) -> bool:
        return is_error(self.state)

    @property
    def safety_demand(self) -> bool:
        return not is_error(self.state) and bool(self.state & _SAFETY_DEMAND_BIT)

    @property
    def reset_request(self) -> bool:
        return bool(self.state & _RESET_REQUEST_BIT)

    @property
    def output(self) -> bool:
        """The block's safety output (S_EquivalentOut, S_ESPE_Out, S_OutControl, ...)."""
        return self.state == ENABLED
