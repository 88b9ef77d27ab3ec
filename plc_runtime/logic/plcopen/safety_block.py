"""What every PLCopen safety block shares: the DiagCode as state, the state table that moves it, and
the outputs read off it.

v2.01 DiagCode bit pattern (docs/safety.md, section 1): 16#0000 idle; 16#8000 output enabled;
16#80xx active without demand; 16#84xx waiting for a Reset (ResetRequest); 16#88xx a safety
demand is active (SafetyDemand); 16#C0xx error; 16#C4xx error whose cause is gone, waiting for
a Reset.

State tables. Each block module keeps its state machine as data: ``TRANSITIONS``, a tuple of
``Transition`` rows (from-state, condition, to-state), the states being the members of the
module's DiagCode enum (the one place each code is written) and the conditions small named
predicates (``Condition``) over the block instance, which holds the inputs of the current call,
the Reset / ProcessControl edges, the constant parameters and the timer. ``StateTable`` indexes
the rows once at import and evaluates them; a block's ``__call__`` stores its inputs on the
instance and calls ``TABLE.step``.

Evaluation rule of ``StateTable.step``, one call per scan:
  1. the block has already stored its inputs and its R_TRIG edges (Reset, ProcessControl);
  2. the rows whose from-state is ``ANY`` are tried, in table order;
  3. if none fired and the current state is one of the table's timer states, the timer
     (``waited_s``) counts the scan's ``dt``;
  4. the current state's rows are tried in table order;
  the first row whose condition holds fires: the state becomes its to-state, and a row into a
  timer state restarts the timer at 0; at most one row fires per scan; when none holds, the state
  holds (and so does the timer, apart from step 3). A condition may therefore rely on the earlier
  rows of its state not holding, as the priorities of the PLCopen tables do.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from enum import IntEnum
from typing import Any, ClassVar, Final, Generic, TypeVar

IDLE: Final = 0x0000
ENABLED: Final = 0x8000
_RESET_REQUEST_BIT = 0x0400
_SAFETY_DEMAND_BIT = 0x0800
_ERROR_PATTERN = 0xC000

ANY: Final = None  # the from-state of a row tried in every state (Activate FALSE)

# Contravariant: a condition (row, table) over any SafetyBlock also applies to every block type.
B = TypeVar("B", bound="SafetyBlock", contravariant=True)


def is_error(code: int) -> bool:
    return code & _ERROR_PATTERN == _ERROR_PATTERN


def is_static_reset_error(code: int) -> bool:
    """The codes PLCopen blocks use for a Reset held TRUE where an edge was needed."""
    return code in STATIC_RESET_ERRORS


# C001 / C011 in SF_EmergencyStop, SF_ESPE, SF_OutControl; C001 / C011 / C014 in SF_SafetyRequest.
STATIC_RESET_ERRORS = frozenset({0xC001, 0xC011, 0xC014})


@dataclass(frozen=True, slots=True)
class Condition(Generic[B]):
    """A named predicate over a block instance: its inputs of this scan, edges, parameters, timer."""

    name: str
    holds: Callable[[B], bool]

    def __call__(self, block: B) -> bool:
        return self.holds(block)


@dataclass(frozen=True, slots=True)
class Transition(Generic[B]):
    """One row of a state table: in ``source`` (``ANY`` = every state), ``condition`` -> ``target``."""

    source: IntEnum | None
    condition: Condition[B]
    target: IntEnum


_Entry = tuple[int, Callable[[B], bool], int]  # (row index, condition, to-state) of one row
_Plan = tuple[tuple[_Entry[B], ...], bool, tuple[_Entry[B], ...]]


class StateTable(Generic[B]):
    """A block's ``TRANSITIONS`` indexed by from-state, with the states that run the block's timer.

    ``step`` applies the evaluation rule of this module's docstring and returns the index in
    ``rows`` of the row that fired (None: no row held, the state holds).
    """

    __slots__ = ("_plan", "_unknown", "legend", "rows", "states", "timer_states")

    def __init__(
        self,
        states: type[IntEnum],
        rows: Iterable[Transition[B]],
        timer_states: Iterable[IntEnum] = (),
        legend: str = "",
    ) -> None:
        self.states = states
        self.rows = tuple(rows)
        self.timer_states = frozenset(int(code) for code in timer_states)
        self.legend = legend  # what the condition names stand for, where a name is not a formal input
        for index, row in enumerate(self.rows):
            for code in (row.source, row.target):
                if code is not None and not isinstance(code, states):
                    raise ValueError(f"row {index}: {code!r} is not a state of {states.__name__}")
        # per state: the rows tried before the timer counts, whether it counts, the rows after it
        # (in a state without a timer, the ANY rows and the state's own rows are one sequence)
        any_rows = self._entries(ANY)
        self._unknown: _Plan[B] = (any_rows, False, ())
        self._plan: dict[int, _Plan[B]] = {}
        for state in states:
            own = self._entries(state)
            timed = int(state) in self.timer_states
            self._plan[int(state)] = (any_rows, True, own) if timed else (any_rows + own, False, ())

    def _entries(self, state: IntEnum | None) -> tuple[_Entry[B], ...]:
        return tuple((index, row.condition.holds, int(row.target)) for index, row in self.rows_of(state))

    def rows_of(self, state: IntEnum | None) -> list[tuple[int, Transition[B]]]:
        """The rows (with their index) leaving ``state`` (``ANY``: the rows tried in every state)."""
        return [(index, row) for index, row in enumerate(self.rows) if row.source == state]

    def step(self, block: B, dt_s: float = 0.0) -> int | None:
        before, timed, after = self._plan.get(block.state, self._unknown)
        for index, holds, target in before:
            if holds(block):
                return self._fire(block, index, target)
        if timed:
            block.waited_s += dt_s
            for index, holds, target in after:
                if holds(block):
                    return self._fire(block, index, target)
        return None

    def _fire(self, block: B, index: int, target: int) -> int:
        block.state = target
        if target in self.timer_states:
            block.waited_s = 0.0
        return index


class SafetyBlock:
    """Base of the PLCopen blocks: ``state`` is the DiagCode (an int, for speed in the scan).

    The instance holds its inputs of the current call (``activate``, ``reset`` and the block's
    own), the R_TRIG of Reset and the timer ``waited_s`` (counted only in its table's timer
    states; it stays 0 in a block without any), which is what the conditions of its table read.
    """

    TYPE_NAME: ClassVar[str] = "SF_?"
    TABLE: ClassVar[StateTable[Any]]  # the block type's state table (its module's TRANSITIONS)
    __slots__ = ("_last_reset", "activate", "reset", "reset_edge", "state", "waited_s")

    def __init__(self) -> None:
        self.state: int = IDLE
        self.waited_s: float = 0.0
        self.activate: bool = False
        self.reset: bool = False
        self.reset_edge: bool = False
        self._last_reset: bool = False

    def _store_reset(self, reset: bool) -> None:
        """Reset and its R_TRIG, stored first in every call (PLCopen: Reset acts on its rising edge)."""
        self.reset = reset
        self.reset_edge = reset and not self._last_reset
        self._last_reset = reset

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


# Conditions every block with Activate and Reset shares.
NOT_ACTIVATE: Final[Condition[SafetyBlock]] = Condition("NOT Activate", lambda b: not b.activate)
ACTIVATE: Final[Condition[SafetyBlock]] = Condition("Activate", lambda b: b.activate)
RESET_EDGE: Final[Condition[SafetyBlock]] = Condition("R_TRIG(Reset)", lambda b: b.reset_edge)
RESET_STATIC: Final[Condition[SafetyBlock]] = Condition(
    "Reset AND NOT R_TRIG(Reset)", lambda b: b.reset and not b.reset_edge
)
NOT_RESET: Final[Condition[SafetyBlock]] = Condition("NOT Reset", lambda b: not b.reset)
