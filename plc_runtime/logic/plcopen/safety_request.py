"""SF_SafetyRequest: request an actuator's safe state and watch that it confirms it in time.

Here the actuator is the robot: S_OpMode FALSE = a stop is commanded, S_Acknowledge = the robot
client reports standstill (input int register 26, bit 1). S_SafetyRequest (FALSE = safe state
requested) goes to the actuator; S_SafetyActive is TRUE once the actuator confirms the safe
state. A request not confirmed within MonitoringTime, or a confirmation lost while the request
holds, is an error that needs a Reset edge.

``TRANSITIONS`` holds the v2.01 codes; the transitions between them are this module's reading of
them. It is evaluated by the rule of ``safety_block.py``: the R_TRIG on Reset first, Activate
FALSE -> 0000 from any state, then the first row of the current state whose condition holds
fires. The wait for the confirmation is the one timer state: the monitoring timer starts at 0 in
the scan that enters it and counts the ``dt`` of later scans; "MonitoringTime elapsed" is that
timer reaching MonitoringTime. The code 8002 of the v2.01 list (waiting for the drive after
init) is not reached: after init the block goes straight to operation or to the wait for the
confirmation, so the monitoring timer also runs then.
"""

from __future__ import annotations

from enum import IntEnum
from typing import ClassVar, Final

from plc_runtime.logic.plcopen import safety_block as common
from plc_runtime.logic.plcopen.safety_block import (
    ACTIVATE,
    ANY,
    ENABLED,
    NOT_ACTIVATE,
    NOT_RESET,
    RESET_EDGE,
    RESET_STATIC,
    Condition,
    SafetyBlock,
    StateTable,
    Transition,
)
from plc_runtime.logic.standard import TIME_EPSILON_S


class SafetyRequestDiag(IntEnum):
    IDLE = common.IDLE
    INIT = 0x8401
    OPERATION = 0x8802
    WAIT_FOR_CONFIRMATION = 0x8804
    SAFE_STATE_CONFIRMED = common.ENABLED
    ERROR_RESET = 0x8004
    ACKNOWLEDGE_LOST = 0xC010
    NOT_CONFIRMED_IN_TIME = 0xC020
    STATIC_RESET_INIT = 0xC001
    STATIC_RESET_ACKNOWLEDGE_LOST = 0xC014
    STATIC_RESET_NOT_CONFIRMED = 0xC011


R = SafetyRequestDiag

OP_MODE: Final[Condition[SafetyRequest]] = Condition("S_OpMode", lambda b: b.op_mode)
NOT_OP_MODE: Final[Condition[SafetyRequest]] = Condition("NOT S_OpMode", lambda b: not b.op_mode)
ACKNOWLEDGE: Final[Condition[SafetyRequest]] = Condition("S_Acknowledge", lambda b: b.acknowledge)
NOT_ACKNOWLEDGE: Final[Condition[SafetyRequest]] = Condition("NOT S_Acknowledge", lambda b: not b.acknowledge)
STARTED_IN_OP_MODE: Final[Condition[SafetyRequest]] = Condition(
    "(S_StartReset OR R_TRIG(Reset)) AND S_OpMode",
    lambda b: (b.start_reset or b.reset_edge) and b.op_mode,
)
STARTED_WITH_REQUEST: Final[Condition[SafetyRequest]] = Condition(
    "(S_StartReset OR R_TRIG(Reset)) AND NOT S_OpMode",
    lambda b: (b.start_reset or b.reset_edge) and not b.op_mode,
)
MONITORING_ELAPSED: Final[Condition[SafetyRequest]] = Condition(
    "MonitoringTime elapsed", lambda b: b.waited_s >= b.monitoring_s - TIME_EPSILON_S
)

TRANSITIONS: Final[tuple[Transition[SafetyRequest], ...]] = (
    Transition(ANY, NOT_ACTIVATE, R.IDLE),
    Transition(R.IDLE, ACTIVATE, R.INIT),
    Transition(R.INIT, STARTED_IN_OP_MODE, R.OPERATION),
    Transition(R.INIT, STARTED_WITH_REQUEST, R.WAIT_FOR_CONFIRMATION),
    Transition(R.INIT, RESET_STATIC, R.STATIC_RESET_INIT),
    Transition(R.STATIC_RESET_INIT, NOT_RESET, R.INIT),
    Transition(R.OPERATION, NOT_OP_MODE, R.WAIT_FOR_CONFIRMATION),
    Transition(R.WAIT_FOR_CONFIRMATION, OP_MODE, R.OPERATION),
    Transition(R.WAIT_FOR_CONFIRMATION, ACKNOWLEDGE, R.SAFE_STATE_CONFIRMED),
    Transition(R.WAIT_FOR_CONFIRMATION, MONITORING_ELAPSED, R.NOT_CONFIRMED_IN_TIME),
    Transition(R.SAFE_STATE_CONFIRMED, OP_MODE, R.OPERATION),
    Transition(R.SAFE_STATE_CONFIRMED, NOT_ACKNOWLEDGE, R.ACKNOWLEDGE_LOST),
    Transition(R.ACKNOWLEDGE_LOST, RESET_EDGE, R.ERROR_RESET),
    Transition(R.ACKNOWLEDGE_LOST, RESET_STATIC, R.STATIC_RESET_ACKNOWLEDGE_LOST),
    Transition(R.STATIC_RESET_ACKNOWLEDGE_LOST, NOT_RESET, R.ACKNOWLEDGE_LOST),
    Transition(R.NOT_CONFIRMED_IN_TIME, RESET_EDGE, R.ERROR_RESET),
    Transition(R.NOT_CONFIRMED_IN_TIME, RESET_STATIC, R.STATIC_RESET_NOT_CONFIRMED),
    Transition(R.STATIC_RESET_NOT_CONFIRMED, NOT_RESET, R.NOT_CONFIRMED_IN_TIME),
    Transition(R.ERROR_RESET, OP_MODE, R.OPERATION),
    Transition(R.ERROR_RESET, ACKNOWLEDGE, R.SAFE_STATE_CONFIRMED),
)
TIMER_STATES: Final = frozenset({R.WAIT_FOR_CONFIRMATION})


class SafetyRequest(SafetyBlock):
    """SF_SafetyRequest: ``output`` is S_SafetyActive (safe state confirmed)."""

    TYPE_NAME = "SF_SafetyRequest"
    TABLE: ClassVar[StateTable[SafetyRequest]] = StateTable(SafetyRequestDiag, TRANSITIONS, TIMER_STATES)
    __slots__ = ("acknowledge", "monitoring_s", "op_mode", "start_reset")

    def __init__(self, monitoring_s: float):
        super().__init__()
        self.monitoring_s: float = monitoring_s
        self.op_mode: bool = False
        self.acknowledge: bool = False
        self.start_reset: bool = False

    @property
    def safety_request(self) -> bool:
        """S_SafetyRequest: FALSE = the safe state is requested from the actuator."""
        return self.state == R.OPERATION

    def __call__(
        self, activate: bool, op_mode: bool, acknowledge: bool, start_reset: bool, reset: bool, dt_s: float
    ) -> bool:
        self._store_reset(reset)
        self.activate = activate
        self.op_mode = op_mode
        self.acknowledge = acknowledge
        self.start_reset = start_reset
        self.TABLE.step(self, dt_s)
        return self.state == ENABLED
