"""SF_OutControl: a safe output = the standard program's ProcessControl AND the safety chain.

The safety chain (S_SafeControl, from the upstream safety blocks) can always switch the output
off; ProcessControl (the task's run command, a plain BOOL) can only switch it on while the chain
allows it. The start-up inhibit (no S_StartReset) and the restart inhibit (no S_AutoReset) wait
for a Reset edge; a Reset edge in the same scan as a rising ProcessControl is an error (it is how
a standard program that "auto-resets" by wiring its start to Reset is caught).

``TRANSITIONS`` holds the v2.01 codes; the transitions between them are this module's reading of
them. It is evaluated by the rule of ``safety_block.py``: the R_TRIGs on Reset and ProcessControl
first, Activate FALSE -> 0000 from any state, then the first row of the current state whose
condition holds fires. StaticControl is the block's constant parameter: TRUE = ProcessControl
TRUE is enough to enable, FALSE = it needs a rising edge (a static TRUE is the error C010).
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
    RESET_STATIC,
    Condition,
    SafetyBlock,
    StateTable,
    Transition,
)


class OutControlDiag(IntEnum):
    IDLE = common.IDLE
    INIT = 0x8401
    SAFETY_TRIGGERED = 0x8802
    RESTART_INHIBIT = 0x8404
    PROCESS_INACTIVE = 0x8006
    ENABLED = common.ENABLED
    STATIC_RESET_INIT = 0xC001
    STATIC_RESET_LOCK = 0xC011
    STATIC_PROCESS_CONTROL = 0xC010
    RESET_WITH_PROCESS_INIT = 0xC020
    RESET_WITH_PROCESS_LOCK = 0xC030


C = OutControlDiag

NOT_SAFE_CONTROL: Final[Condition[OutControl]] = Condition("NOT S_SafeControl", lambda b: not b.safe_control)
NOT_PROCESS_CONTROL: Final[Condition[OutControl]] = Condition(
    "NOT ProcessControl", lambda b: not b.process_control
)
START_RESET_AND_SAFE: Final[Condition[OutControl]] = Condition(
    "S_StartReset AND S_SafeControl", lambda b: b.start_reset and b.safe_control
)
START_RESET_AND_NOT_SAFE: Final[Condition[OutControl]] = Condition(
    "S_StartReset AND NOT S_SafeControl", lambda b: b.start_reset and not b.safe_control
)
SAFE_AND_AUTO_RESET: Final[Condition[OutControl]] = Condition(
    "S_SafeControl AND S_AutoReset", lambda b: b.safe_control and b.auto_reset
)
SAFE_AND_NOT_AUTO_RESET: Final[Condition[OutControl]] = Condition(
    "S_SafeControl AND NOT S_AutoReset", lambda b: b.safe_control and not b.auto_reset
)
RESET_EDGE_WITH_PROCESS_EDGE: Final[Condition[OutControl]] = Condition(
    "R_TRIG(Reset) AND R_TRIG(ProcessControl)", lambda b: b.reset_edge and b.process_edge
)
RESET_EDGE_AND_SAFE: Final[Condition[OutControl]] = Condition(
    "R_TRIG(Reset) AND S_SafeControl", lambda b: b.reset_edge and b.safe_control
)
RESET_EDGE: Final[Condition[OutControl]] = Condition("R_TRIG(Reset)", lambda b: b.reset_edge)
STATIC_CONTROL_AND_PROCESS: Final[Condition[OutControl]] = Condition(
    "StaticControl AND ProcessControl", lambda b: b.static_control and b.process_control
)
DYNAMIC_AND_PROCESS_EDGE: Final[Condition[OutControl]] = Condition(
    "NOT StaticControl AND R_TRIG(ProcessControl)", lambda b: not b.static_control and b.process_edge
)
DYNAMIC_AND_PROCESS_STATIC: Final[Condition[OutControl]] = Condition(
    "NOT StaticControl AND ProcessControl AND NOT R_TRIG(ProcessControl)",
    lambda b: not b.static_control and b.process_control and not b.process_edge,
)
NOT_RESET_AND_NOT_PROCESS: Final[Condition[OutControl]] = Condition(
    "NOT Reset AND NOT ProcessControl", lambda b: not b.reset and not b.process_control
)

TRANSITIONS: Final[tuple[Transition[OutControl], ...]] = (
    Transition(ANY, NOT_ACTIVATE, C.IDLE),
    Transition(C.IDLE, ACTIVATE, C.INIT),
    # Init, the start-up inhibit
    Transition(C.INIT, START_RESET_AND_SAFE, C.PROCESS_INACTIVE),
    Transition(C.INIT, START_RESET_AND_NOT_SAFE, C.SAFETY_TRIGGERED),
    Transition(C.INIT, RESET_STATIC, C.STATIC_RESET_INIT),
    Transition(C.INIT, RESET_EDGE_WITH_PROCESS_EDGE, C.RESET_WITH_PROCESS_INIT),
    Transition(C.INIT, RESET_EDGE_AND_SAFE, C.PROCESS_INACTIVE),
    Transition(C.STATIC_RESET_INIT, NOT_RESET, C.INIT),
    Transition(C.RESET_WITH_PROCESS_INIT, NOT_RESET_AND_NOT_PROCESS, C.INIT),
    # safety function triggered, then the restart inhibit
    Transition(C.SAFETY_TRIGGERED, SAFE_AND_AUTO_RESET, C.PROCESS_INACTIVE),
    Transition(C.SAFETY_TRIGGERED, SAFE_AND_NOT_AUTO_RESET, C.RESTART_INHIBIT),
    Transition(C.RESTART_INHIBIT, NOT_SAFE_CONTROL, C.SAFETY_TRIGGERED),
    Transition(C.RESTART_INHIBIT, RESET_STATIC, C.STATIC_RESET_LOCK),
    Transition(C.RESTART_INHIBIT, RESET_EDGE_WITH_PROCESS_EDGE, C.RESET_WITH_PROCESS_LOCK),
    Transition(C.RESTART_INHIBIT, RESET_EDGE, C.PROCESS_INACTIVE),
    Transition(C.STATIC_RESET_LOCK, NOT_RESET, C.RESTART_INHIBIT),
    Transition(C.RESET_WITH_PROCESS_LOCK, NOT_RESET_AND_NOT_PROCESS, C.RESTART_INHIBIT),
    # process control inactive, enabled
    Transition(C.PROCESS_INACTIVE, NOT_SAFE_CONTROL, C.SAFETY_TRIGGERED),
    Transition(C.PROCESS_INACTIVE, STATIC_CONTROL_AND_PROCESS, C.ENABLED),
    Transition(C.PROCESS_INACTIVE, DYNAMIC_AND_PROCESS_EDGE, C.ENABLED),
    Transition(C.PROCESS_INACTIVE, DYNAMIC_AND_PROCESS_STATIC, C.STATIC_PROCESS_CONTROL),
    Transition(C.STATIC_PROCESS_CONTROL, NOT_PROCESS_CONTROL, C.PROCESS_INACTIVE),
    Transition(C.ENABLED, NOT_SAFE_CONTROL, C.SAFETY_TRIGGERED),
    Transition(C.ENABLED, NOT_PROCESS_CONTROL, C.PROCESS_INACTIVE),
)


class OutControl(SafetyBlock):
    """SF_OutControl: S_OutControl TRUE = the actuator (the robot's motion) is enabled."""

    TYPE_NAME = "SF_OutControl"
    TABLE: ClassVar[StateTable[OutControl]] = StateTable(OutControlDiag, TRANSITIONS)
    __slots__ = (
        "_last_process",
        "auto_reset",
        "process_control",
        "process_edge",
        "safe_control",
        "start_reset",
        "static_control",
    )

    def __init__(self, static_control: bool):
        super().__init__()
        self.static_control: bool = static_control
        self.safe_control: bool = False
        self.process_control: bool = False
        self.process_edge: bool = False
        self.start_reset: bool = False
        self.auto_reset: bool = False
        self._last_process: bool = False

    def __call__(
        self,
        activate: bool,
        safe_control: bool,
        process_control: bool,
        start_reset: bool,
        auto_reset: bool,
        reset: bool,
    ) -> bool:
        self._store_reset(reset)
        self.process_edge = process_control and not self._last_process
        self._last_process = process_control
        self.activate = activate
        self.safe_control = safe_control
        self.process_control = process_control
        self.start_reset = start_reset
        self.auto_reset = auto_reset
        self.TABLE.step(self)
        return self.state == ENABLED
