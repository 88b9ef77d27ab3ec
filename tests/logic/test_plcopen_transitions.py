"""Every row of every PLCopen block's ``TRANSITIONS`` is exercised, and the diagram prints the tables.

``StateTable.step`` is wrapped to record which row fired. Two drivers: the specification rows of
test_plcopen_tables.py (written from PLCopen, independent of the code's tables), and a search of
every configuration a block can reach from power-up under every combination of its inputs (a
superset of the random scan sequences the hypothesis tests draw), with timers short enough that
they elapse within a few scans. A row that neither fires is dead or untested.
"""

from __future__ import annotations

import copy
import itertools
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any

import pytest

from plc_runtime.logic.diagram import (
    cell_diagram,
    diagram_lines,
    row_text,
    state_table_markdown,
    state_tables,
)
from plc_runtime.logic.plcopen import (
    Antivalent,
    EmergencyStop,
    Equivalent,
    EquivalentDiag,
    Espe,
    OutControl,
    SafetyRequest,
)
from plc_runtime.logic.plcopen.safety_block import ANY, Condition, SafetyBlock, StateTable, Transition
from tests.logic import test_plcopen_tables as spec
from tests.logic.bench import cell

DT = 0.002
BLOCK_TYPES: tuple[type[SafetyBlock], ...] = (
    Equivalent,
    Antivalent,
    EmergencyStop,
    Espe,
    OutControl,
    SafetyRequest,
)
TABLES = {id(cls.TABLE): cls.TABLE for cls in BLOCK_TYPES}  # one per module: Antivalent and SF_ESPE share

Fired = set[tuple[int, int]]  # (id of the table, index of the row)


@contextmanager
def recording(monkeypatch: pytest.MonkeyPatch) -> Iterator[Fired]:
    """Records (table, row index) of every row that fires while the context is open."""
    fired: Fired = set()
    step = StateTable.step

    def recording_step(table: StateTable[Any], block: Any, dt_s: float = 0.0) -> int | None:
        index = step(table, block, dt_s)
        if index is not None:
            fired.add((id(table), index))
        return index

    with monkeypatch.context() as patch:
        patch.setattr(StateTable, "step", recording_step)
        yield fired


def unfired(fired: Fired) -> list[str]:
    return [
        f"{table.states.__name__} [{index}] {row_text(table, row)}"
        for table in TABLES.values()
        for index, row in enumerate(table.rows)
        if (id(table), index) not in fired
    ]


# -- the specification rows --------------------------------------------------------------------

SPECIFICATION: list[tuple[Callable[..., None], Sequence[Sequence[Any]]]] = [
    (spec.test_sf_equivalent_state_table, spec.EQUIVALENT_ROWS),
    (spec.test_sf_equivalent_activate_false_goes_idle_from_any_state, [(s,) for s in spec.E]),
    (spec.test_sf_antivalent_is_equivalent_with_the_no_channel_inverted, spec.ANTIVALENT_ROWS),
    *(
        (spec.test_sf_emergency_stop_and_sf_espe_state_table, [(block_type, *row) for row in spec.ESTOP_ROWS])
        for block_type in (EmergencyStop, Espe)
    ),
    (spec.test_sf_emergency_stop_activate_false_goes_idle_from_any_state, [(s,) for s in spec.S]),
    (spec.test_sf_out_control_state_table, spec.OUT_CONTROL_ROWS),
    (spec.test_sf_out_control_activate_false_goes_idle_from_any_state, [(s,) for s in spec.C]),
    (spec.test_sf_safety_request_state_table, spec.SAFETY_REQUEST_ROWS),
    (spec.test_sf_safety_request_activate_false_goes_idle_from_any_state, [(s,) for s in spec.R]),
]


def test_the_specification_rows_fire_every_row_of_every_table(monkeypatch: pytest.MonkeyPatch) -> None:
    with recording(monkeypatch) as fired:
        for check, rows in SPECIFICATION:
            for row in rows:
                check(*row)
    assert unfired(fired) == []


# -- every configuration reachable from power-up -------------------------------------------------

Key = tuple[object, ...]


def _key(block: SafetyBlock) -> Key:
    """What a block carries into its next scan: the inputs it stores are overwritten every call."""
    return (
        block.state,
        block._last_reset,
        getattr(block, "_last_process", None),
        getattr(block, "static_control", None),
        round(block.waited_s / DT, 6),
    )


Call = Callable[[Any, tuple[bool, ...]], None]  # one scan of a block with an input vector


def _reachable(blocks: Sequence[SafetyBlock], call: Call, inputs: int) -> int:
    """Breadth-first over every configuration reachable from ``blocks`` with every input vector."""
    seen = {_key(b) for b in blocks}
    frontier = list(blocks)
    while frontier:
        successors = []
        for block in frontier:
            for vector in itertools.product((False, True), repeat=inputs):
                successor = copy.copy(block)
                call(successor, vector)
                if _key(successor) not in seen:
                    seen.add(_key(successor))
                    successors.append(successor)
        frontier = successors
    return len(seen)


TIMER_S = 3 * DT  # DiscrepancyTime and MonitoringTime: elapsed in the third scan of a timer state

# block type: (fresh instances, one scan, number of BOOL inputs)
EXPLORATIONS: dict[str, tuple[Callable[[], list[SafetyBlock]], Call, int]] = {
    "SF_Equivalent": (lambda: [Equivalent(TIMER_S)], lambda b, v: b(*v, DT), 3),
    "SF_Antivalent": (lambda: [Antivalent(TIMER_S)], lambda b, v: b(*v, DT), 3),
    "SF_EmergencyStop": (lambda: [EmergencyStop()], lambda b, v: b(*v), 5),
    "SF_ESPE": (lambda: [Espe()], lambda b, v: b(*v), 5),
    "SF_OutControl": (lambda: [OutControl(True), OutControl(False)], lambda b, v: b(*v), 6),
    "SF_SafetyRequest": (lambda: [SafetyRequest(TIMER_S)], lambda b, v: b(*v, DT), 5),
}


def test_every_row_of_every_table_fires_from_power_up(monkeypatch: pytest.MonkeyPatch) -> None:
    with recording(monkeypatch) as fired:
        for fresh, call, inputs in EXPLORATIONS.values():
            assert _reachable(fresh(), call, inputs) > 1
    assert unfired(fired) == []


@pytest.mark.parametrize("name", sorted(EXPLORATIONS))
def test_every_state_of_a_block_is_reachable_from_power_up(name: str) -> None:
    fresh, call, inputs = EXPLORATIONS[name]
    states: set[int] = set()

    def visit(block: Any, vector: tuple[bool, ...]) -> None:
        call(block, vector)
        states.add(block.state)

    _reachable(fresh(), visit, inputs)
    assert states == {int(s) for s in fresh()[0].TABLE.states}


# -- the table machinery and its rendering ------------------------------------------------------


def test_a_row_must_use_the_states_of_its_table() -> None:
    never: Condition[SafetyBlock] = Condition("never", lambda b: False)
    other = spec.S.INIT
    with pytest.raises(ValueError, match="not a state of EquivalentDiag"):
        StateTable(EquivalentDiag, [Transition(EquivalentDiag.IDLE, never, other)])
    table = StateTable(EquivalentDiag, [Transition(ANY, never, EquivalentDiag.IDLE)])
    assert table.step(Equivalent(1.0)) is None  # no row holds: the state holds


def test_check_program_prints_every_state_and_row_of_the_programs_block_types() -> None:
    cfg = cell()
    text = "\n".join(diagram_lines(cfg))
    tables = state_tables(cell_diagram(cfg))
    assert [t.type_names for t in tables] == [
        ("SF_Equivalent",),
        ("SF_ESPE", "SF_EmergencyStop"),
        ("SF_SafetyRequest",),
        ("SF_OutControl",),
    ]
    for entry in tables:
        assert f"TRANSITIONS in {entry.module}" in text
        for state in entry.table.states:
            assert f"  {state.name}" in text and f"16#{state.value:04X}" in text
        for index, row in enumerate(entry.table.rows):
            assert f"[{index:>2}] {row_text(entry.table, row)}" in text


def test_the_markdown_section_holds_one_table_per_type_with_every_state_and_row_once() -> None:
    blocks = cell_diagram(cell())
    sections = "\n".join(state_table_markdown(blocks)).split("\n### ")[1:]
    tables = state_tables(blocks)
    assert [section.splitlines()[0] for section in sections] == [", ".join(t.type_names) for t in tables]
    for section, entry in zip(sections, tables, strict=True):
        for state in entry.table.states:
            assert section.count(f"| {state.name}") == 1 and f"| 16#{state.value:04X} |" in section
        for index, row in enumerate(entry.table.rows):
            assert section.count(f"[{index}] {row_text(entry.table, row)}") == 1
