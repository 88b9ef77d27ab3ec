"""SF_EmergencyStop and SF_ESPE: a safety input with start-up and restart interlocks.

PLCopen (and CODESYS) state that the two blocks behave identically; SF_ESPE evaluates an
electro-sensitive protective device (here a scanner's OSSD pair after SF_Equivalent), and
SF_EmergencyStop an e-stop. Both run the one ``TRANSITIONS`` table, in which ``S_In`` is the
safety input (S_EStopIn, S_ESPE_In); S_In FALSE is the demand.

``TRANSITIONS`` (v2.01 codes) is evaluated by the rule of ``safety_block.py``: the R_TRIG on Reset
first, Activate FALSE -> 0000 from any state, then the first row of the current state whose
condition holds fires. In 8404 NOT S_In goes back to 8804, the demand; a public ST model sends it
to C011, which is wrong.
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


class EStopDiag(IntEnum):
    IDLE = common.IDLE
    INIT = 0x8001
    START_INHIBIT = 0x8802
    WAIT_FOR_RESET_1 = 0x8402
    DEMAND = 0x8804
    WAIT_FOR_RESET_2 = 0x8404
    ENABLED = common.ENABLED
    STATIC_RESET_1 = 0xC001
    STATIC_RESET_2 = 0xC011


S = EStopDiag

SAFE_IN: Final[Condition[EmergencyStop]] = Condition("S_In", lambda b: b.safe_in)
NOT_SAFE_IN: Final[Condition[EmergencyStop]] = Condition("NOT S_In", lambda b: not b.safe_in)
NOT_START_RESET: Final[Condition[EmergencyStop]] = Condition("NOT S_StartReset", lambda b: not b.start_reset)
START_RESET_AND_IN: Final[Condition[EmergencyStop]] = Condition(
    "S_StartReset AND S_In", lambda b: b.start_reset and b.safe_in
)
START_RESET_AND_NOT_IN: Final[Condition[EmergencyStop]] = Condition(
    "S_StartReset AND NOT S_In", lambda b: b.start_reset and not b.safe_in
)
IN_AND_AUTO_RESET: Final[Condition[EmergencyStop]] = Condition(
    "S_In AND S_AutoReset", lambda b: b.safe_in and b.auto_reset
)
IN_AND_NOT_AUTO_RESET: Final[Condition[EmergencyStop]] = Condition(
    "S_In AND NOT S_AutoReset", lambda b: b.safe_in and not b.auto_reset
)
RESET_EDGE_OR_AUTO_RESET: Final[Condition[EmergencyStop]] = Condition(
    "R_TRIG(Reset) OR S_AutoReset", lambda b: b.reset_edge or b.auto_reset
)

TRANSITIONS: Final[tuple[Transition[EmergencyStop], ...]] = (
    Transition(ANY, NOT_ACTIVATE, S.IDLE),
    Transition(S.IDLE, ACTIVATE, S.INIT),
    Transition(S.INIT, NOT_START_RESET, S.START_INHIBIT),
    Transition(S.INIT, START_RESET_AND_IN, S.ENABLED),
    Transition(S.INIT, START_RESET_AND_NOT_IN, S.DEMAND),
    Transition(S.START_INHIBIT, SAFE_IN, S.WAIT_FOR_RESET_1),
    Transition(S.WAIT_FOR_RESET_1, RESET_STATIC, S.STATIC_RESET_1),
    Transition(S.WAIT_FOR_RESET_1, NOT_SAFE_IN, S.START_INHIBIT),
    Transition(S.WAIT_FOR_RESET_1, RESET_EDGE, S.ENABLED),
    Transition(S.STATIC_RESET_1, NOT_RESET, S.WAIT_FOR_RESET_1),
    Transition(S.ENABLED, NOT_SAFE_IN, S.DEMAND),
    Transition(S.DEMAND, IN_AND_AUTO_RESET, S.ENABLED),
    Transition(S.DEMAND, IN_AND_NOT_AUTO_RESET, S.WAIT_FOR_RESET_2),
    Transition(S.WAIT_FOR_RESET_2, RESET_STATIC, S.STATIC_RESET_2),
    Transition(S.WAIT_FOR_RESET_2, NOT_SAFE_IN, S.DEMAND),
    Transition(S.WAIT_FOR_RESET_2, RESET_EDGE_OR_AUTO_RESET, S.ENABLED),
    Transition(S.STATIC_RESET_2, NOT_RESET, S.WAIT_FOR_RESET_2),
)


class EmergencyStop(SafetyBlock):
    """SF_EmergencyStop: S_EStopIn FALSE = e-stop pressed; S_EStopOut TRUE = may run."""

    TYPE_NAME = "SF_EmergencyStop"
    TABLE: ClassVar[StateTable[EmergencyStop]] = StateTable(
        EStopDiag, TRANSITIONS, legend="S_In = S_EStopIn of SF_EmergencyStop, S_ESPE_In of SF_ESPE"
    )
    __slots__ = ("auto_reset", "safe_in", "start_reset")

    def __init__(self) -> None:
        super().__init__()
        self.safe_in: bool = False
        self.start_reset: bool = False
        self.auto_reset: bool = False

    def __call__(
        self, activate: bool, safe_in: bool, start_reset: bool, auto_reset: bool, reset: bool
    ) -> bool:
        self._store_reset(reset)
        self.activate = activate
        self.safe_in = safe_in
        self.start_reset = start_reset
        self.auto_reset = auto_reset
        self.TABLE.step(self)
        return self.state == ENABLED


class Espe(EmergencyStop):
    """SF_ESPE: S_ESPE_In FALSE = protective field occupied; S_ESPE_Out TRUE = may run.

    The DiagCodes are those of SF_EmergencyStop (the v2.01 FBS_ESPE values were not read;
    PLCopen and CODESYS state the two blocks are identical).
    """

    TYPE_NAME = "SF_ESPE"
    __slots__ = ()
