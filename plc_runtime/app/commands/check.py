"""``plc-runtime check CELL``: validate a cell config and check its minimum distances.

Prints the config summary, then per scanner and quadrant every term of ISO 13855 (and the seed's
own MSD rule, the ISO/TS 15066 separations for information) with PASS or FAIL. ``--program``
prints the program's block diagram instead; ``--json`` the same verdicts machine-readable.
Exit codes: 0 all checks pass, 1 any check fails,
2 invalid config (``commands/common.py``).
"""

from __future__ import annotations

import argparse
import json
from typing import Any

from plc_runtime.app.commands.common import EXIT_FAILED, EXIT_OK, add_cell_argument, load
from plc_runtime.config.summary import summary_lines
from plc_runtime.logic.check import cell_checks, json_report, report_lines
from plc_runtime.logic.collaborative import collaborative_lines
from plc_runtime.logic.diagram import diagram_lines
from plc_runtime.robot.stopping import stopping_table


def register(commands: Any) -> None:
    parser: argparse.ArgumentParser = commands.add_parser(
        "check", help="validate a cell config and check its ISO 13855 / ISO/TS 15066 distances"
    )
    add_cell_argument(parser)
    parser.add_argument(
        "--program", action="store_true", help="print the program's block diagram (instances, types, wiring)"
    )
    parser.add_argument(
        "--json", action="store_true", help="print the verdicts, every term and the stopping table as JSON"
    )
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    cfg = load(args)
    if args.program:
        for line in diagram_lines(cfg):
            print(line)
        return EXIT_OK
    table = stopping_table(cfg)
    results = cell_checks(cfg, table)
    if args.json:
        print(json.dumps(json_report(results, table), indent=2))
    else:
        for line in summary_lines(cfg):
            print(line)
        print("config valid")
        print()
        for line in report_lines(results):
            print(line)
        print()
        for line in collaborative_lines(cfg):
            print(line)
    counted = [r for r in results if not r.informative]
    return EXIT_OK if all(r.passed for r in counted) else EXIT_FAILED
