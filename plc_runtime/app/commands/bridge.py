"""``plc-runtime bridge CELL --robot HOST``: the cell's scan regulating a real UR's speed slider over RTDE."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from plc_runtime.app import log
from plc_runtime.app.commands.common import EXIT_FAILED, EXIT_INVALID, EXIT_OK, add_cell_argument, load_live
from plc_runtime.app.commands.record_option import add_record_arguments, close_recorder, open_recorder


def register(commands: Any) -> None:
    parser: argparse.ArgumentParser = commands.add_parser(
        "bridge", help="run the scan against a real UR controller (RTDE client): it sets the speed slider"
    )
    add_cell_argument(parser)
    parser.add_argument("--robot", required=True, metavar="HOST", help="the UR controller (or URSim) address")
    parser.add_argument("--port", type=int, default=30004, help="its RTDE port (default 30004)")
    parser.add_argument(
        "--scenario", help="scenario file: simulated people against the real robot (commissioning)"
    )
    parser.add_argument("--journal", help="journal path (default: journal.path of the config)")
    parser.add_argument(
        "--duration", type=float, help="stop after this many seconds (default: the scenario's, else never)"
    )
    parser.add_argument(
        "--slider-policy",
        choices=("floor", "zero"),
        default="floor",
        help="while the safe fraction is 0: floor writes --slider-floor (default), zero writes 0.0",
    )
    parser.add_argument(
        "--slider-floor", type=float, default=0.01, help="the floor policy's value, in (0, 0.01]"
    )
    parser.add_argument("--log", choices=("json", "console"), default="console", help="log format on stderr")
    add_record_arguments(parser)
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from plc_runtime.app.status import status_line
    from plc_runtime.bridge.bridge import Bridge, BridgeError
    from plc_runtime.bridge.slider import SliderPolicy

    live = load_live(args)
    cfg, scenario = live.cfg, live.scenario
    try:
        policy = SliderPolicy(args.slider_policy, args.slider_floor)
    except ValueError as exc:
        print(f"plc-runtime bridge: {exc}", file=sys.stderr)
        return EXIT_INVALID
    log.configure(args.log)
    recorder = open_recorder(args, cfg, live.cell_overrides, args.scenario)
    bridge = Bridge(
        cfg,
        args.robot,
        scenario,
        port=args.port,
        policy=policy,
        journal_path=args.journal,
        duration_s=args.duration,
        status_line=status_line,
        observers=recorder.observers if recorder is not None else None,
    )
    try:
        bridge.run()
    except BridgeError as exc:
        print(f"plc-runtime bridge: {exc}", file=sys.stderr)
        return EXIT_FAILED
    finally:
        close_recorder(recorder, "bridge")
    return EXIT_OK
