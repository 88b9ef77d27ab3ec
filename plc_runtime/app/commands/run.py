"""``plc-runtime run CELL [--scenario S]``: the real-time daemon, until SIGINT/SIGTERM."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from plc_runtime.app import log
from plc_runtime.app.commands.common import EXIT_FAILED, EXIT_INVALID, EXIT_OK, add_cell_argument, load_live
from plc_runtime.app.commands.plant_args import add_plant_arguments, plant_options
from plc_runtime.app.commands.record_option import add_record_arguments, close_recorder, open_recorder


def register(commands: Any) -> None:
    parser: argparse.ArgumentParser = commands.add_parser(
        "run", help="run the real-time daemon until SIGINT/SIGTERM"
    )
    add_cell_argument(parser)
    parser.add_argument("--scenario", help="scenario file: the people in the cell (and its faults), run live")
    parser.add_argument("--journal", help="journal path (default: journal.path of the config)")
    parser.add_argument(
        "--duration", type=float, help="stop after this many seconds (default: the scenario's, else never)"
    )
    parser.add_argument(
        "--robot",
        action="store_true",
        help="also run the UR5 kinematic client (plc-runtime robot) against this daemon, as a child process",
    )
    add_record_arguments(parser)
    add_plant_arguments(parser)
    parser.add_argument(
        "--token-file",
        help="write the role tokens here (default: per host and port, docs/rtde.md, 'Roles')",
    )
    parser.add_argument("--log", choices=("json", "console"), default="json", help="log format on stderr")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from plc_runtime.app.daemon import Daemon, DaemonError

    live = load_live(args)
    cfg, scenario, cell_overrides = live.cfg, live.scenario, live.cell_overrides
    from plc_runtime.app.start_checks import check_start

    check_start(cfg, args.journal)
    log.configure(args.log)
    from plc_runtime.app import memstats
    from plc_runtime.app.memtrace import start_from_env

    try:
        memtrace = start_from_env()  # a debugging aid, off unless its variable is set
        sampler = memstats.start_from_env()  # another, for what tracemalloc cannot see
    except ValueError as exc:
        print(f"plc-runtime run: {exc}", file=sys.stderr)
        return EXIT_INVALID
    robot = None
    if args.robot:
        from plc_runtime.app.robot_process import RobotProcess

        robot = RobotProcess(args.cell, cell_overrides)
        robot.token_file = args.token_file
    try:
        plant = plant_options(args, cfg.opcua, cfg.source or args.cell)
    except ValueError as exc:
        print(f"plc-runtime run: {exc}", file=sys.stderr)
        return EXIT_INVALID
    recorder = open_recorder(args, cfg, cell_overrides, args.scenario)
    daemon = Daemon(
        cfg,
        scenario,
        journal_path=args.journal,
        duration_s=args.duration,
        robot=robot,
        token_file=args.token_file,
        plant=plant,
        observers=recorder.observers if recorder is not None else None,
    )
    try:
        result = daemon.run()
    except DaemonError as exc:
        print(f"plc-runtime run: {exc}", file=sys.stderr)
        return EXIT_FAILED
    finally:
        close_recorder(recorder, "run")
        if memtrace is not None:
            memtrace.stop()
        if sampler is not None:
            sampler.stop()
    if result.scan_lost:
        print("plc-runtime run: the scan process died; the outputs were held safe", file=sys.stderr)
        return EXIT_FAILED
    return EXIT_OK
