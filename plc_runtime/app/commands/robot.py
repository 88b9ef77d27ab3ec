"""``plc-runtime robot [CELL] [--host H] [--port P] [--reconnect]``: the UR5 kinematic client over RTDE.

It presents the robot role's token from the daemon's token file (found by host and port, or
``--token-file``). Exit codes: 0, 2 invalid config, 3 link lost, 4 robot registers held by
another client (its setup was refused IN_USE).
"""

from __future__ import annotations

import argparse
import asyncio
import signal
import sys
from typing import Any

from plc_runtime.app.commands.common import (
    EXIT_LINK_LOST,
    EXIT_OK,
    EXIT_REGISTERS_HELD,
    add_cell_argument,
    add_token_argument,
    load,
    role_claim,
)


def register(commands: Any) -> None:
    parser: argparse.ArgumentParser = commands.add_parser(
        "robot",
        help="run the UR5 kinematic client: the sorting task under the daemon's speed and stop commands",
    )
    add_cell_argument(parser, optional=True)
    parser.add_argument("--host", default="127.0.0.1", help="the daemon's RTDE address")
    parser.add_argument("--port", type=int, default=30004)
    parser.add_argument(
        "--reconnect", action="store_true", help="on link loss keep the arm held and retry, never exit 3"
    )
    parser.add_argument(
        "--duration", type=float, help="stop after this many seconds (default: until SIGINT/SIGTERM)"
    )
    add_token_argument(parser, "robot")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from plc_runtime.robot.client import ClientOptions, RobotClient
    from plc_runtime.robot.step import RobotStep

    cfg = load(args)
    robot = RobotStep(cfg)  # a ConfigError (e.g. an unreachable task point) exits 2
    options = ClientOptions(
        host=args.host,
        port=args.port,
        reconnect=args.reconnect,
        duration_s=args.duration,
        role_claim=lambda: role_claim(args, "robot"),
    )
    client = RobotClient(robot, options, sys.stdout)

    async def main() -> bool:
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(sig, client.stop)
        return await client.run()

    link_lost = asyncio.run(main())
    if client.registers_held:
        print("plc-runtime robot: robot registers held by another client", file=sys.stderr)
        return EXIT_REGISTERS_HELD
    return EXIT_LINK_LOST if link_lost else EXIT_OK
