"""Arguments and exit codes shared by the subcommands."""

from __future__ import annotations

import argparse

from plc_runtime.config.cell import CellConfig
from plc_runtime.config.load import load_cell

# Exit codes: a contract for scripts.
EXIT_OK = 0
EXIT_FAILED = 1  # a check failed, or the daemon could not be reached
EXIT_INVALID = 2  # invalid input: config, scenario or arguments
EXIT_LINK_LOST = 3  # the robot client lost its RTDE link


def add_cell_argument(parser: argparse.ArgumentParser, optional: bool = False) -> None:
    parser.add_argument(
        "cell", nargs="?" if optional else None, default="configs/cell.yaml", help="cell config (YAML)"
    )
    add_set_argument(parser)


SET_HELP = "override a config key (dotted path, YAML value); repeatable"


def add_set_argument(parser: argparse.ArgumentParser, help_text: str = SET_HELP) -> None:
    parser.add_argument(
        "--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE", help=help_text
    )


def load(args: argparse.Namespace) -> CellConfig:
    return load_cell(args.cell, args.overrides)
