"""plc-runtime verify on the shipped cell: states and transitions explored per second, and the time
each part of the search takes to its fixpoint, serial and on every core.

Baseline, measured in the same run: ``CellProgram.scan`` back to back on one healthy image (what a
transition cannot be cheaper than). A transition of the search is one snapshot restore, one scan,
the invariants and one snapshot; ``transitions/s / scans/s`` is the search's cost against a bare
scan. Target: the default run (``plc-runtime verify configs/cell.yaml``) under 10 minutes on 2 cores.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from benchmarks.common import machine, table  # noqa: E402
from plc_runtime.app.commands.verify import _init, _pooled  # noqa: E402
from plc_runtime.config.load import load_cell  # noqa: E402
from plc_runtime.logic.verify.plan import DEFAULT_DEPTH, DEFAULT_MAX_STATES, parts  # noqa: E402
from plc_runtime.logic.verify.search import Explorer, search  # noqa: E402


def scans_per_s(cell: str, seconds: float = 2.0) -> float:
    explorer = Explorer(load_cell(cell))
    state, _, _ = explorer.initial()
    image = explorer.alphabet.cached_image(state[1], 0, explorer.snap.last_pulses())
    program = explorer.program
    count, started = 0, time.perf_counter()
    while time.perf_counter() - started < seconds:
        for _ in range(100):
            program.scan(image)
        count += 100
    return count / (time.perf_counter() - started)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--cell", default=str(ROOT / "configs" / "cell.yaml"))
    parser.add_argument("--depth", type=int, default=DEFAULT_DEPTH, help="depth of the whole product")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    args = parser.parse_args()
    cfg = load_cell(args.cell)
    print(machine())
    print(f"cell {args.cell}, load average {os.getloadavg()[0]:.1f} at the start")
    baseline = scans_per_s(args.cell)
    rows: list[list[object]] = [
        ["baseline: CellProgram.scan back to back", "", "", "", "", f"{baseline:.0f} scans/s", "1.00"]
    ]
    total_s = 0.0
    with ProcessPoolExecutor(args.workers, initializer=_init, initargs=(cfg,)) as pool:
        for part in parts(cfg, args.depth):
            explorer = Explorer(cfg, vary=part.vary)
            started = time.perf_counter()
            mapper = _pooled(pool, part.vary) if args.workers > 1 else None
            result = search(explorer, part.depth, DEFAULT_MAX_STATES, mapper)
            elapsed_s = time.perf_counter() - started
            total_s += elapsed_s
            rate = result.transitions / elapsed_s
            rows.append(
                [
                    f"{part.name} ({args.workers} workers)",
                    result.states,
                    result.transitions,
                    f"{result.depth}{' fixpoint' if result.fixpoint else ''}",
                    f"{elapsed_s:.1f}",
                    f"{result.states / elapsed_s:.0f} states/s, {rate:.0f} transitions/s",
                    f"{rate / baseline:.2f}",
                ]
            )
    print(
        table(
            ["part", "states", "transitions", "depth", "time s", "rate", "transitions/s / scans/s"],
            rows,
        )
    )
    print(f"whole run: {total_s:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
