"""``plc-runtime reset`` / ``plc-runtime stop``: operator commands over RTDE bit registers 64 / 65."""

from __future__ import annotations

import argparse
import asyncio
import sys
from typing import Any

from plc_runtime.app.commands.common import EXIT_FAILED, EXIT_OK
from plc_runtime.rtde import registers
from plc_runtime.rtde.client import RtdeClient, RtdeError


def register(commands: Any) -> None:
    for name, text in (
        ("reset", "send a Reset (rising edge of input_bit_register_64) to a running daemon"),
        ("stop", "request a category 2 stop (input_bit_register_65 TRUE), or --release it"),
    ):
        parser: argparse.ArgumentParser = commands.add_parser(name, help=text)
        parser.add_argument("--host", default="127.0.0.1")
        parser.add_argument("--port", type=int, default=30004)
        if name == "stop":
            parser.add_argument("--release", action="store_true", help="withdraw the stop request")
        parser.set_defaults(handler=run)


async def set_bit(host: str, port: int, register: str, pulse: bool, value: bool = True) -> None:
    """Write one input bit register; with ``pulse``: FALSE, TRUE held 0.1 s, FALSE (a rising edge)."""
    client = RtdeClient(host, port)
    await client.connect()
    try:
        await client.negotiate()
        recipe = await client.setup_inputs([register])
        steps = ((False, 0.02), (True, 0.1), (False, 0.02)) if pulse else ((value, 0.02),)
        for level, hold_s in steps:
            await client.send(recipe, [level])
            await asyncio.sleep(hold_s)
    finally:
        await client.close()


def run(args: argparse.Namespace) -> int:
    try:
        if args.command == "reset":
            asyncio.run(set_bit(args.host, args.port, registers.IN_RESET, pulse=True))
            print(f"reset sent to {args.host}:{args.port} ({registers.IN_RESET} rising edge)")
        else:
            asyncio.run(
                set_bit(args.host, args.port, registers.IN_STOP_REQUEST, pulse=False, value=not args.release)
            )
            state = "released" if args.release else "requested"
            print(f"stop {state} at {args.host}:{args.port} ({registers.IN_STOP_REQUEST})")
    except RtdeError as exc:
        print(f"plc-runtime {args.command}: {exc}", file=sys.stderr)
        return EXIT_FAILED
    return EXIT_OK
