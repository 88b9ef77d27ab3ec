"""What a verify run explores: the parts (each a set of input groups varied to a fixpoint, the
others held healthy) and the whole product to a depth, and their results put together.

The parts are derived from the alphabet's own groups, so a cell with more scanners gets more parts.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from plc_runtime.config.cell import CellConfig
from plc_runtime.logic.verify.invariants import INVARIANTS
from plc_runtime.logic.verify.search import (
    Counterexample,
    Explorer,
    MapFunction,
    ProgramFactory,
    Result,
    search,
)

DEFAULT_DEPTH = 3  # the whole product: every sequence of three one-group changes or time steps
PART_DEPTH = 60  # a part's depth limit (the shipped cell's parts reach their fixpoint well before)
DEFAULT_MAX_STATES = 200_000  # per part


@dataclass(frozen=True, slots=True)
class Part:
    name: str
    vary: frozenset[str] | None  # None: every group (the whole product)
    depth: int


def parts(cfg: CellConfig, depth: int = DEFAULT_DEPTH) -> list[Part]:
    """Each scanner with Reset; the e-stop with Reset and the stop request; the camera with the
    robot's position; the robot side with Reset and the stop request; then everything to ``depth``."""
    plan = [
        Part(f"scanner:{s.name}", frozenset({f"scanner:{s.name}", "reset"}), PART_DEPTH) for s in cfg.scanners
    ]
    plan.append(Part("estop", frozenset({"estop", "reset", "stop_request"}), PART_DEPTH))
    if cfg.camera.enabled and cfg.cell.mode != "traditional":
        plan.append(Part("camera", frozenset({"camera", "robot_link", "robot_tcp"}), PART_DEPTH))
    plan.append(
        Part(
            "robot", frozenset({"robot_link", "standstill", "lyapunov", "stop_request", "reset"}), PART_DEPTH
        )
    )
    plan.append(Part("all", None, depth))
    return plan


@dataclass
class PartResult:
    part: Part
    result: Result


@dataclass
class Verification:
    results: list[PartResult]

    @property
    def verdicts(self) -> dict[str, str]:
        return {
            name: "FAIL" if any(r.result.verdicts[name] == "FAIL" for r in self.results) else "PASS"
            for name in INVARIANTS
        }

    @property
    def verdict(self) -> str:
        return "FAIL" if "FAIL" in self.verdicts.values() else "PASS"

    @property
    def states(self) -> int:
        return sum(r.result.states for r in self.results)

    @property
    def transitions(self) -> int:
        return sum(r.result.transitions for r in self.results)

    @property
    def depth(self) -> int:
        """The depth the whole product was explored to."""
        return self.results[-1].result.depth

    @property
    def fixpoint(self) -> bool:
        """Every part, and the whole product, stopped growing."""
        return all(r.result.fixpoint for r in self.results)

    def shortest(self) -> tuple[Part, Counterexample] | None:
        found = [(len(c.steps), r.part, c) for r in self.results for c in r.result.counterexamples]
        if not found:
            return None
        _, part, counterexample = min(found, key=lambda item: item[0])
        return part, counterexample

    def as_json(self) -> dict[str, object]:
        """The ``--json`` document: exactly verdict, invariants, states, transitions, depth, fixpoint."""
        verdicts = self.verdicts
        return {
            "verdict": self.verdict,
            "invariants": [{"name": name, "verdict": verdicts[name]} for name in INVARIANTS],
            "states": self.states,
            "transitions": self.transitions,
            "depth": self.depth,
            "fixpoint": self.fixpoint,
        }


def verify(
    cfg: CellConfig,
    depth: int = DEFAULT_DEPTH,
    factory: ProgramFactory | None = None,
    max_states: int = DEFAULT_MAX_STATES,
    map_for: Callable[[Part], MapFunction | None] | None = None,
    progress: Callable[[Part, int, int, int, int], None] | None = None,
    plan: list[Part] | None = None,
) -> Verification:
    """Every part of the plan, in order; stops after the first part that finds a violation."""
    results: list[PartResult] = []
    for part in plan if plan is not None else parts(cfg, depth):
        explorer = Explorer(cfg, factory, part.vary)
        expand_map = map_for(part) if map_for is not None else None
        report = None if progress is None else (lambda *a, p=part: progress(p, *a))
        result = search(explorer, part.depth, max_states, expand_map, report)
        results.append(PartResult(part, result))
        if result.counterexamples:
            break
    return Verification(results)
