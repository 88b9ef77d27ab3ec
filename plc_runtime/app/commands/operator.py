"""``plc-runtime reset`` / ``plc-runtime stop``: operator commands over RTDE bit registers 64 / 65.

Each presents the operator role's token from the daemon's token file, found by ``--host`` and
``--port`` (or ``--token-file``): Reset and releasing a stop need it; requesting a stop does not
(anyone may), so ``stop`` works without the file too.
"""

from __future__ import annotations

import argparse
import asyncio
import sys
from typing import Any

from plc_runtime.app.commands.common import EXIT_FAILED, EXIT_OK, add_token_argument, role_claim
from plc_runtime.rtde import registers
from plc_runtime.rtde.client import InputsInUse, RtdeClient, RtdeError


def register(commands: Any) -> None:
    for name, text in (
        ("reset", "send a Reset (rising edge of input_bit_register_64) to a running daemon"),
        ("stop", "request a category 2 stop (input_bit_register_65 TRUE), or --release it"),
    ):
        parser: argparse.ArgumentParser = commands.add_parser(name, help=text)
        parser.add_argument("--host", default="127.0.0.1")
        parser.add_argument("--port", type=int, default=30004)
        if name == "stop":
            parser.add_argument(
                "--release", action="store_true", help="release the stop (needs the operator token)"
            )
        add_token_argument(parser, "operator")
        parser.set_defaults(handler=run)


async def set_bit(
    host: str, port: int, register: str, pulse: bool, value: bool = True, claim: str | None = None
) -> None:
    """Write one input bit register; with ``pulse``: FALSE, TRUE held 0.1 s, FALSE (a rising edge)."""
    client = RtdeClient(host, port, role_claim=claim)
    await client.connect()
    try:
        await client.negotiate()
        recipe = await client.setup_inputs([register])
        steps = ((False, 0.02), (True, 0.1), (False, 0.02)) if pulse else ((value, 0.02),)
        for level, hold_s in steps:
            await client.send(recipe, [level])
            await asyncio.sleep(hold_s)
        if register == registers.IN_STOP_REQUEST and not value:
            # only the operator role releases: read back that the stop really is released
            await client.setup_outputs([register], 125.0)
            await client.start()
            await client.receive()
            if (await client.receive())[register]:
                raise RtdeError("the stop is still requested: the operator token was not accepted")
    finally:
        await client.close()


def run(args: argparse.Namespace) -> int:
    claim = role_claim(args, "operator")
    try:
        if args.command == "reset":
            asyncio.run(set_bit(args.host, args.port, registers.IN_RESET, pulse=True, claim=claim))
            print(f"reset sent to {args.host}:{args.port} ({registers.IN_RESET} rising edge)")
        else:
            asyncio.run(
                set_bit(
                    args.host,
                    args.port,
                    registers.IN_STOP_REQUEST,
                    pulse=False,
                    value=not args.release,
                    claim=claim,
                )
            )
            state = "released" if args.release else "requested"
            print(f"stop {state} at {args.host}:{args.port} ({registers.IN_STOP_REQUEST})")
    except InputsInUse as exc:
        why = "no operator token" if claim is None else "the operator token was refused"
        print(
            f"plc-runtime {args.command}: {why} for {args.host}:{args.port} ({exc}); the daemon writes it "
            "for its own user (docs/rtde.md, 'Roles'), --token-file names another file",
            file=sys.stderr,
        )
        return EXIT_FAILED
    except RtdeError as exc:
        print(f"plc-runtime {args.command}: {exc}", file=sys.stderr)
        return EXIT_FAILED
    return EXIT_OK
