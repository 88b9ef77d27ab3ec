"""SF_EmergencyStop and SF_ESPE: a safety input with start-up and restart interlocks.

PLCopen (and CODESYS) state that the two blocks behave identically; SF_ESPE evaluates an
electro-sensitive protective device (here a scanner's OSSD pair after SF_Equivalent), and
SF_EmergencyStop an e-stop. S_*In FALSE is the demand.

Transitions (reference/safety.md 4.3; R_TRIG on Reset first, Activate FALSE -> 0000 anywhere):
  0000 -> 8001 on Activate
  8001 Init:          NOT S_StartReset -> 8802; S_StartReset AND NOT In -> 8804; S_StartReset AND In -> 8000
  8802 start inhibit: In -> 8402
  8402 wait Reset 1:  Reset AND NOT edge -> C001; NOT In -> 8802; edge -> 8000
  C001:               NOT Reset -> 8402
  8804 demand:        In AND NOT S_AutoReset -> 8404; In AND S_AutoReset -> 8000
  8404 wait Reset 2:  Reset AND NOT edge -> C011; NOT In -> 8804; edge OR S_AutoReset -> 8000
  C011:               NOT Reset -> 8404
  8000 enabled:       NOT In -> 8804
(8404: NOT In goes back to 8804, the demand; a public ST model sends it to C011, which is wrong.)
"""

from __future__ import annotations

from enum import IntEnum

from plc_runtime.logic.plcopen.safety_block import ENABLED, IDLE, SafetyBlock


class EStopDiag(IntEnum):
    IDLE = 0x0000
    INIT = 0x8001
    START_INHIBIT = 0x8802
    WAIT_FOR_RESET_1 = 0x8402
    DEMAND = 0x8804
    WAIT_FOR_RESET_2 = 0x8404
    ENABLED = 0x8000
    STATIC_RESET_1 = 0xC001
    STATIC_RESET_2 = 0xC011


_INIT = 0x8001
_START_INHIBIT = 0x8802
_WAIT_RESET_1 = 0x8402
_DEMAND = 0x8804
_WAIT_RESET_2 = 0x8404
_STATIC_RESET_1 = 0xC001
_STATIC_RESET_2 = 0xC011


class EmergencyStop(SafetyBlock):
    """SF_EmergencyStop: S_EStopIn FALSE = e-stop pressed; S_EStopOut TRUE = may run."""

    TYPE_NAME = "SF_EmergencyStop"
    __slots__ = ()

    def __call__(
        self, activate: bool, safe_in: bool, start_reset: bool, auto_reset: bool, reset: bool
    ) -> bool:
        edge = self._reset_edge(reset)
        state = self.state
        if not activate:
            self.state = IDLE
        elif state == ENABLED:
            if not safe_in:
                self.state = _DEMAND
        elif state == _DEMAND:
            if safe_in:
                self.state = ENABLED if auto_reset else _WAIT_RESET_2
        elif state == _WAIT_RESET_2:
            if reset and not edge:
                self.state = _STATIC_RESET_2
            elif not safe_in:
                self.state = _DEMAND
            elif edge or auto_reset:
                self.state = ENABLED
        elif state == IDLE:
            self.state = _INIT
        elif state == _INIT:
            if not start_reset:
                self.state = _START_INHIBIT
            else:
                self.state = ENABLED if safe_in else _DEMAND
        elif state == _START_INHIBIT:
            if safe_in:
                self.state = _WAIT_RESET_1
        elif state == _WAIT_RESET_1:
            if reset and not edge:
                self.state = _STATIC_RESET_1
            elif not safe_in:
                self.state = _START_INHIBIT
            elif edge:
                self.state = ENABLED
        elif state == _STATIC_RESET_1:
            if not reset:
                self.state = _WAIT_RESET_1
        elif state == _STATIC_RESET_2 and not reset:
            self.state = _WAIT_RESET_2
        return self.state == ENABLED


class Espe(EmergencyStop):
    """SF_ESPE: S_ESPE_In FALSE = protective field occupied; S_ESPE_Out TRUE = may run.

    The DiagCodes are those of SF_EmergencyStop (the v2.01 FBS_ESPE values were not read;
    PLCopen and CODESYS state the two blocks are identical).
    """

    TYPE_NAME = "SF_ESPE"
    __slots__ = ()
