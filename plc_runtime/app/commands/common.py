"""Arguments and exit codes shared by the subcommands."""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path

from plc_runtime.config.cell import CellConfig
from plc_runtime.config.load import load_cell
from plc_runtime.config.scenario import ScenarioConfig, check_against_cell, load_scenario
from plc_runtime.rtde.roles import Role, claim_from, default_token_path

# Exit codes: a contract for scripts.
EXIT_OK = 0
EXIT_FAILED = 1  # a check failed, or the daemon could not be reached
EXIT_INVALID = 2  # invalid input: config, scenario or arguments
EXIT_LINK_LOST = 3  # the robot client lost its RTDE link
EXIT_REGISTERS_HELD = 4  # the robot client's registers are held by another client (IN_USE)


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


def add_token_argument(parser: argparse.ArgumentParser, role: str) -> None:
    parser.add_argument(
        "--token-file",
        help=f"the daemon's token file (default: the one of --host and --port); presents the {role} token",
    )


def role_claim(args: argparse.Namespace, role: Role) -> str | None:
    """The claim of ``role`` for the daemon at ``args.host:args.port``, or None without a token."""
    path = Path(args.token_file) if args.token_file else default_token_path(args.host, args.port)
    return claim_from(path, role)


def load(args: argparse.Namespace) -> CellConfig:
    return load_cell(args.cell, args.overrides)


@dataclass(frozen=True)
class LiveCell:
    """A live command's cell with its optional scenario; ``cell_overrides`` are the scenario's own
    overrides of the cell followed by ``--set``, in the order they were applied."""

    cfg: CellConfig
    scenario: ScenarioConfig | None
    cell_overrides: list[str]


def load_live(args: argparse.Namespace) -> LiveCell:
    """``run``, ``bridge`` and ``scanner-emulator``: the cell, with the scenario's cell overrides
    before ``--set``, checked against the scenario (its people and faults must fit the cell)."""
    scenario = load_scenario(args.scenario) if args.scenario else None
    cell_overrides = [*(scenario.cell_overrides if scenario else ()), *args.overrides]
    cfg = load_cell(args.cell, cell_overrides)
    if scenario is not None:
        check_against_cell(scenario, cfg)
    return LiveCell(cfg, scenario, cell_overrides)
