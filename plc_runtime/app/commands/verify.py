"""``plc-runtime verify CELL [--depth N] [--json]``: explore every input sequence of the cell
program's abstraction and prove its invariants, or write the shortest counterexample.

The search is ``logic/verify/``; this module adds the process pool (one worker per core, each
with its own program), the progress bar and the output files. Exit codes: 0 PASS, 1 FAIL, 2
invalid input (``commands/common.py``).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import yaml

from plc_runtime.app.commands.common import EXIT_FAILED, EXIT_INVALID, EXIT_OK, add_cell_argument, load
from plc_runtime.config.cell import CellConfig
from plc_runtime.logic.program import CellProgram
from plc_runtime.logic.verify import search
from plc_runtime.logic.verify.plan import DEFAULT_DEPTH, DEFAULT_MAX_STATES, Part, verify
from plc_runtime.logic.verify.report import scenario, trace_lines
from plc_runtime.logic.verify.search import Expansion, Explorer, MapFunction, State
from plc_runtime.sim.progress import ProgressLine
from plc_runtime.wiring import cell_program

CHUNK = 64  # states per task sent to a worker


def register(commands: Any) -> None:
    parser: argparse.ArgumentParser = commands.add_parser(
        "verify",
        help="explore every input sequence of the safety program's abstraction; prove its invariants",
    )
    add_cell_argument(parser)
    parser.add_argument(
        "--depth",
        type=int,
        default=DEFAULT_DEPTH,
        help=f"scans of the whole product (default {DEFAULT_DEPTH})",
    )
    parser.add_argument("--json", action="store_true", help="print the result as one JSON object")
    parser.add_argument(
        "--max-states", type=int, default=DEFAULT_MAX_STATES, help="state budget per part of the search"
    )
    parser.add_argument(
        "--workers", type=int, default=os.cpu_count() or 1, help="processes (default: every core)"
    )
    parser.add_argument("--out", default="out/verify", help="where a counterexample's scenario and trace go")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    parser.set_defaults(handler=run)


# -- the worker side ----------------------------------------------------------------------------
_EXPLORERS: dict[frozenset[str] | None, Explorer] = {}
_CFG: CellConfig | None = None


def _init(cfg: CellConfig) -> None:
    global _CFG
    _CFG = cfg


def _program(cfg: CellConfig) -> CellProgram:
    """The program as the daemon and simulate build it: with the robot's measured stopping rows
    (the class looked up at the call in the search's module, where a test may replace it)."""
    program_class: type[CellProgram] = getattr(search, "CellProgram")  # noqa: B009
    return cell_program(cfg, program_class)


def _expand(task: tuple[frozenset[str] | None, list[tuple[State, bool]]]) -> list[Expansion]:
    vary, items = task
    explorer = _EXPLORERS.get(vary)
    if explorer is None:
        assert _CFG is not None
        explorer = _EXPLORERS[vary] = Explorer(_CFG, _program, vary=vary)
    return [explorer.expand(state, more) for state, more in items]


def _pooled(pool: ProcessPoolExecutor, vary: frozenset[str] | None) -> MapFunction:
    def mapper(items: Sequence[tuple[State, bool]]) -> Iterable[Expansion]:
        chunks = [(vary, list(items[i : i + CHUNK])) for i in range(0, len(items), CHUNK)]
        for result in pool.map(_expand, chunks):
            yield from result

    return mapper


# -- the command --------------------------------------------------------------------------------
def run(args: argparse.Namespace) -> int:
    cfg = load(args)
    if args.depth < 0 or args.max_states < 1 or args.workers < 1:
        print("verify: --depth must be >= 0, --max-states and --workers >= 1", file=sys.stderr)
        return EXIT_INVALID
    try:
        Explorer(cfg, _program)  # refuses what the abstraction does not cover, before any worker starts
    except (ValueError, TypeError) as exc:
        print(f"{args.cell}: {exc}", file=sys.stderr)
        return EXIT_INVALID
    line = ProgressLine(sys.stderr, enabled=not args.no_progress and not args.json)
    started = time.monotonic()

    def progress(part: Part, level: int, depth: int, states: int, transitions: int) -> None:
        share = level / max(depth, 1)
        filled = int(20 * min(share, 1.0))
        line.show(
            share,
            lambda: (
                f"verify {part.name:<24} [{'#' * filled}{'.' * (20 - filled)}] depth {level}/{depth} "
                f"states {states} transitions {transitions} {time.monotonic() - started:.0f} s"
            ),
            time.monotonic(),
        )

    if args.workers > 1:
        with ProcessPoolExecutor(args.workers, initializer=_init, initargs=(cfg,)) as pool:
            result = verify(
                cfg,
                args.depth,
                max_states=args.max_states,
                factory=_program,
                map_for=lambda p: _pooled(pool, p.vary),
                progress=progress,
            )
    else:
        result = verify(cfg, args.depth, max_states=args.max_states, factory=_program, progress=progress)
    elapsed_s = time.monotonic() - started
    line.end(f"verify: {result.states} states, {result.transitions} transitions in {elapsed_s:.1f} s")

    shortest = result.shortest()
    if shortest is not None:
        part, counterexample = shortest
        explorer = Explorer(cfg, vary=part.vary)
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        cell_path = str(Path(args.cell).resolve())
        document = scenario(explorer, counterexample, cell_path, f"verify_{counterexample.invariant}")
        not_played = document.pop("not_played")
        header = [f"# plc-runtime verify: shortest counterexample of {counterexample.invariant}", "#"]
        header += [f"# {line_}" for line_ in trace_lines(explorer, counterexample)]
        if not_played:
            header += ["#", "# inputs no fault kind plays (the robot side, a person, an operator command):"]
            header += [f"#   {item}" for item in not_played]
        scenario_path = out / f"{counterexample.invariant}.yaml"
        scenario_path.write_text("\n".join(header) + "\n" + yaml.safe_dump(document, sort_keys=False))
        trace_path = out / f"{counterexample.invariant}.trace.txt"
        trace_path.write_text("\n".join(trace_lines(explorer, counterexample)) + "\n")
    if args.json:
        print(json.dumps(result.as_json()))
    else:
        for part_result in result.results:
            r = part_result.result
            print(
                f"{part_result.part.name:<24} {r.verdict}  states {r.states}  transitions {r.transitions}  "
                f"depth {r.depth}  fixpoint {'yes' if r.fixpoint else 'no'}"
                + ("  (state budget reached)" if r.budget_hit else "")
            )
        for name, verdict in result.verdicts.items():
            print(f"  {name:<26} {verdict}")
        print(
            f"{result.verdict}: {result.states} states, {result.transitions} transitions, "
            f"depth {result.depth}, "
            f"fixpoint {'reached' if result.fixpoint else 'not reached'} ({elapsed_s:.1f} s)"
        )
        if shortest is not None:
            print(
                f"counterexample: {scenario_path} (replay: plc-runtime simulate {scenario_path}), "
                f"trace {trace_path}"
            )
            for text in trace_lines(explorer, counterexample):
                print("  " + text)
    return EXIT_FAILED if result.verdict == "FAIL" else EXIT_OK
