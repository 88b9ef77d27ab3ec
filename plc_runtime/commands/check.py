"""``plc-runtime check CELL``: validate a cell config and print its summary."""

from __future__ import annotations

import argparse
from typing import Any

from plc_runtime.commands.common import EXIT_OK, add_cell_argument, load
from plc_runtime.config import summary_lines


def register(commands: Any) -> None:
    parser: argparse.ArgumentParser = commands.add_parser("check", help="validate a cell config and print its summary")
    add_cell_argument(parser)
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    cfg = load(args)
    for line in summary_lines(cfg):
        print(line)
    print("config valid")
    return EXIT_OK
