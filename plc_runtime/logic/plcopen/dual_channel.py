"""SF_Equivalent and SF_Antivalent: two channels that must agree within a discrepancy time.

No Reset and no restart interlock (PLCopen: never use them alone; chain them into SF_ESPE or
SF_EmergencyStop). The output is TRUE only while both channels are active; it drops at once
when either drops. After leaving the enabled state both channels must return to inactive
(Init) before the output can come back, and an error clears the same way.

The state machine is ``TRANSITIONS`` (PLCopen v1.0 order of evaluation, v2.01 codes), evaluated
by the rule of ``safety_block.py``: the first row of the current state whose condition holds
fires. ``TIMER_STATES`` (the two waits for the second channel and the wait after leaving the
enabled state) run the discrepancy timer: it starts at 0 in the scan that enters one of them and
counts the ``dt`` of later scans (logic/standard.py's timer convention); "DiscrepancyTime
elapsed" is that timer reaching DiscrepancyTime.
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
    Condition,
    SafetyBlock,
    StateTable,
    Transition,
)
from plc_runtime.logic.standard import TIME_EPSILON_S


class EquivalentDiag(IntEnum):
    IDLE = common.IDLE
    INIT = 0x8801
    WAIT_FOR_B = 0x8802
    WAIT_FOR_A = 0x8804
    ENABLED = common.ENABLED
    FROM_ACTIVE_WAIT = 0x8806
    DISCREPANCY_WAITING_FOR_B = 0xC010
    DISCREPANCY_WAITING_FOR_A = 0xC020
    DISCREPANCY_FROM_ACTIVE = 0xC030


E = EquivalentDiag

CHANNEL_A: Final[Condition[Equivalent]] = Condition("S_ChannelA", lambda b: b.channel_a)
CHANNEL_B: Final[Condition[Equivalent]] = Condition("S_ChannelB", lambda b: b.channel_b)
NOT_CHANNEL_A: Final[Condition[Equivalent]] = Condition("NOT S_ChannelA", lambda b: not b.channel_a)
NOT_CHANNEL_B: Final[Condition[Equivalent]] = Condition("NOT S_ChannelB", lambda b: not b.channel_b)
BOTH_ACTIVE: Final[Condition[Equivalent]] = Condition(
    "S_ChannelA AND S_ChannelB", lambda b: b.channel_a and b.channel_b
)
BOTH_INACTIVE: Final[Condition[Equivalent]] = Condition(
    "NOT S_ChannelA AND NOT S_ChannelB", lambda b: not b.channel_a and not b.channel_b
)
ONLY_A: Final[Condition[Equivalent]] = Condition(
    "S_ChannelA AND NOT S_ChannelB", lambda b: b.channel_a and not b.channel_b
)
ONLY_B: Final[Condition[Equivalent]] = Condition(
    "S_ChannelB AND NOT S_ChannelA", lambda b: b.channel_b and not b.channel_a
)
CHANNELS_DIFFER: Final[Condition[Equivalent]] = Condition(
    "S_ChannelA <> S_ChannelB", lambda b: b.channel_a != b.channel_b
)
DISCREPANCY_ELAPSED: Final[Condition[Equivalent]] = Condition(
    "DiscrepancyTime elapsed", lambda b: b.waited_s >= b.discrepancy_s - TIME_EPSILON_S
)

TRANSITIONS: Final[tuple[Transition[Equivalent], ...]] = (
    Transition(ANY, NOT_ACTIVATE, E.IDLE),
    Transition(E.IDLE, ACTIVATE, E.INIT),
    Transition(E.INIT, BOTH_ACTIVE, E.ENABLED),
    Transition(E.INIT, ONLY_A, E.WAIT_FOR_B),
    Transition(E.INIT, ONLY_B, E.WAIT_FOR_A),
    Transition(E.WAIT_FOR_B, DISCREPANCY_ELAPSED, E.DISCREPANCY_WAITING_FOR_B),
    Transition(E.WAIT_FOR_B, NOT_CHANNEL_A, E.INIT),
    Transition(E.WAIT_FOR_B, CHANNEL_B, E.ENABLED),
    Transition(E.WAIT_FOR_A, DISCREPANCY_ELAPSED, E.DISCREPANCY_WAITING_FOR_A),
    Transition(E.WAIT_FOR_A, NOT_CHANNEL_B, E.INIT),
    Transition(E.WAIT_FOR_A, CHANNEL_A, E.ENABLED),
    Transition(E.ENABLED, BOTH_INACTIVE, E.INIT),
    Transition(E.ENABLED, CHANNELS_DIFFER, E.FROM_ACTIVE_WAIT),
    Transition(E.FROM_ACTIVE_WAIT, BOTH_INACTIVE, E.INIT),
    Transition(E.FROM_ACTIVE_WAIT, DISCREPANCY_ELAPSED, E.DISCREPANCY_FROM_ACTIVE),
    Transition(E.DISCREPANCY_WAITING_FOR_B, BOTH_INACTIVE, E.INIT),
    Transition(E.DISCREPANCY_WAITING_FOR_A, BOTH_INACTIVE, E.INIT),
    Transition(E.DISCREPANCY_FROM_ACTIVE, BOTH_INACTIVE, E.INIT),
)
TIMER_STATES: Final = frozenset({E.WAIT_FOR_B, E.WAIT_FOR_A, E.FROM_ACTIVE_WAIT})


class Equivalent(SafetyBlock):
    """SF_Equivalent: S_ChannelA and S_ChannelB both TRUE = active (e.g. an OSSD pair)."""

    TYPE_NAME = "SF_Equivalent"
    TABLE: ClassVar[StateTable[Equivalent]] = StateTable(EquivalentDiag, TRANSITIONS, TIMER_STATES)
    __slots__ = ("channel_a", "channel_b", "discrepancy_s")

    def __init__(self, discrepancy_s: float):
        super().__init__()
        self.discrepancy_s: float = discrepancy_s
        self.channel_a: bool = False
        self.channel_b: bool = False

    def __call__(self, activate: bool, channel_a: bool, channel_b: bool, dt_s: float) -> bool:
        self.activate = activate
        self.channel_a = channel_a
        self.channel_b = channel_b
        self.TABLE.step(self, dt_s)
        return self.state == ENABLED


class Antivalent(Equivalent):
    """SF_Antivalent: S_ChannelNC TRUE and S_ChannelNO FALSE = active (one NC plus one NO contact).

    The same state table as SF_Equivalent with channel A = NC and channel B = NOT NO, so
    8802 waits for NO to drop and 8804 for NC to rise.
    """

    TYPE_NAME = "SF_Antivalent"
    __slots__ = ()

    def __call__(self, activate: bool, channel_nc: bool, channel_no: bool, dt_s: float) -> bool:
        return Equivalent.__call__(self, activate, channel_nc, not channel_no, dt_s)
