"""SF_SafetyRequest: request an actuator's safe state and watch that it confirms it in time.

Here the actuator is the robot: S_OpMode FALSE = a stop is commanded, S_Acknowledge = the robot
client reports standstill (input int register 26, bit 1). S_SafetyRequest (FALSE = safe state
requested) goes to the actuator; S_SafetyActive is TRUE once the actuator confirms the safe
state. A request not confirmed within MonitoringTime, or a confirmation lost while the request
holds, is an error that needs a Reset edge.

Transitions (v2.01 codes of reference/safety.md 4.3; the transitions are this module's reading of
them; R_TRIG on Reset first, Activate FALSE -> 0000 anywhere):
  0000 -> 8401 on Activate
  8401 Init: S_StartReset or Reset edge -> 8802 if S_OpMode else 8804 (timer starts);
             Reset AND NOT edge -> C001
  C001: NOT Reset -> 8401
  8802 operation, no safe state requested: NOT S_OpMode -> 8804 (timer starts)
  8804 safe state requested, waiting for the confirmation: S_OpMode -> 8802;
       S_Acknowledge -> 8000; MonitoringTime elapsed -> C020
  8000 safe state confirmed: S_OpMode -> 8802; NOT S_Acknowledge -> C010
  C010 confirmation lost: Reset edge -> 8004; Reset AND NOT edge -> C014 (C014: NOT Reset -> C010)
  C020 not confirmed in time: Reset edge -> 8004; Reset AND NOT edge -> C011 (C011: NOT Reset -> C020)
  8004 error reset, waiting: S_OpMode -> 8802; S_Acknowledge -> 8000
The code 8002 of the v2.01 list (waiting for the drive after init) is not reached: after init
the block goes straight to 8802 or 8804, so the monitoring timer also runs then.
"""

from __future__ import annotations

from enum import IntEnum

from plc_runtime.logic.plcopen.safety_block import ENABLED, IDLE, SafetyBlock
from plc_runtime.logic.standard import TIME_EPSILON_S


class SafetyRequestDiag(IntEnum):
    IDLE = 0x0000
    INIT = 0x8401
    OPERATION = 0x8802
    WAIT_FOR_CONFIRMATION = 0x8804
    SAFE_STATE_CONFIRMED = 0x8000
    ERROR_RESET = 0x8004
    ACKNOWLEDGE_LOST = 0xC010
    NOT_CONFIRMED_IN_TIME = 0xC020
    STATIC_RESET_INIT = 0xC001
    STATIC_RESET_ACKNOWLEDGE_LOST = 0xC014
    STATIC_RESET_NOT_CONFIRMED = 0xC011


_INIT = 0x8401
_OPERATION = 0x8802
_WAIT = 0x8804
_ERROR_RESET = 0x8004
_ACK_LOST = 0xC010
_TIMEOUT = 0xC020
_STATIC_INIT = 0xC001
_STATIC_ACK_LOST = 0xC014
_STATIC_TIMEOUT = 0xC011


class SafetyRequest(SafetyBlock):
    """SF_SafetyRequest: ``output`` is S_SafetyActive (safe state confirmed)."""

    TYPE_NAME = "SF_SafetyRequest"
    __slots__ = ("monitoring_s", "waited_s")

    def __init__(self, monitoring_s: float):
        super().__init__()
        self.monitoring_s = monitoring_s
        self.waited_s = 0.0

    @property
    def safety_request(self) -> bool:
        """S_SafetyRequest: FALSE = the safe state is requested from the actuator."""
        return self.state == _OPERATION

    def _enter_requested(self, op_mode: bool) -> None:
        if op_mode:
            self.state = _OPERATION
        else:
            self.state = _WAIT
            self.waited_s = 0.0

    def __call__(
        self, activate: bool, op_mode: bool, acknowledge: bool, start_reset: bool, reset: bool, dt_s: float
    ) -> bool:
        edge = self._reset_edge(reset)
        state = self.state
        if not activate:
            self.state = IDLE
        elif state == _OPERATION:
            if not op_mode:
                self.state = _WAIT
                self.waited_s = 0.0
        elif state == _WAIT:
            self.waited_s += dt_s
            if op_mode:
                self.state = _OPERATION
            elif acknowledge:
                self.state = ENABLED
            elif self.waited_s >= self.monitoring_s - TIME_EPSILON_S:
                self.state = _TIMEOUT
        elif state == ENABLED:
            if op_mode:
                self.state = _OPERATION
            elif not acknowledge:
                self.state = _ACK_LOST
        elif state == IDLE:
            self.state = _INIT
        elif state == _INIT:
            if start_reset or edge:
                self._enter_requested(op_mode)
            elif reset:
                self.state = _STATIC_INIT
        elif state in (_ACK_LOST, _TIMEOUT):
            if edge:
                self.state = _ERROR_RESET
            elif reset:
                self.state = _STATIC_ACK_LOST if state == _ACK_LOST else _STATIC_TIMEOUT
        elif state == _ERROR_RESET:
            if op_mode:
                self.state = _OPERATION
            elif acknowledge:
                self.state = ENABLED
        elif state == _STATIC_INIT:
            if not reset:
                self.state = _INIT
        elif state == _STATIC_ACK_LOST:
            if not reset:
                self.state = _ACK_LOST
        elif state == _STATIC_TIMEOUT and not reset:
            self.state = _TIMEOUT
        return self.state == ENABLED
