"""The ``plc-runtime`` command: run | check | reset | stop.

Exit codes (a contract for scripts): 0 success; 1 a check failed or the daemon could not be
reached; 2 invalid input (config, scenario, arguments), never with a traceback.
"""

from __future__ import annotations

import argparse
import asyncio
import sys
from collections.abc import Sequence

from plc_runtime import log
from plc_runtime.schema import ConfigError

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_INVALID = 2


def _add_config_args(parser: argparse.ArgumentParser, cell_required: bool = True) -> None:
    parser.add_argument("cell", nargs=None if cell_required else "?", default="configs/cell.yaml", help="cell config (YAML)")
    parser.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a config key (dotted path, YAML value); repeatable",
    )


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="plc-runtime", description="Soft-PLC cyclic safety runtime (not safety-rated).")
    commands = parser.add_subparsers(dest="command", required=True)

    run = commands.add_parser("run", help="run the real-time daemon until SIGINT/SIGTERM")
    _add_config_args(run)
    run.add_argument("--scenario", help="scenario file: people (and later faults) to run live")
    run.add_argument("--journal", help="journal path (default: journal.path of the config)")
    run.add_argument("--duration", type=float, help="stop after this many seconds (default: the scenario's)")
    run.add_argument("--log", choices=("json", "console"), default="json", help="log format on stderr")

    check = commands.add_parser("check", help="validate a cell config and print its summary")
    _add_config_args(check)

    for name, text in (("reset", "send a Reset edge to a running daemon"), ("stop", "request a category 2 stop")):
        command = commands.add_parser(name, help=text)
        command.add_argument("--host", default="127.0.0.1")
        command.add_argument("--port", type=int, default=30004)
        if name == "stop":
            command.add_argument("--release", action="store_true", help="withdraw the stop request")
    return parser


def _load_cell(path: str, overrides: Sequence[str]):  # type: ignore[no-untyped-def]
    from plc_runtime.config import load_cell

    return load_cell(path, overrides)


def _cmd_check(args: argparse.Namespace) -> int:
    from plc_runtime.config import summary_lines

    cfg = _load_cell(args.cell, args.overrides)
    for line in summary_lines(cfg):
        print(line)
    print("config valid")
    return EXIT_OK


def _cmd_run(args: argparse.Namespace) -> int:
    from plc_runtime.daemon import Daemon, DaemonError
    from plc_runtime.io.scenario import load_scenario

    cfg = _load_cell(args.cell, args.overrides)
    scenario = load_scenario(args.scenario) if args.scenario else None
    log.configure(args.log)
    daemon = Daemon(cfg, scenario, journal_path=args.journal, duration_s=args.duration)
    try:
        daemon.run()
    except DaemonError as exc:
        print(f"plc-runtime run: {exc}", file=sys.stderr)
        return EXIT_FAILED
    return EXIT_OK


async def _set_bit(host: str, port: int, register: str, pulse: bool, value: bool) -> None:
    from plc_runtime.rtde.client import RtdeClient

    client = RtdeClient(host, port)
    await client.connect()
    try:
        await client.negotiate()
        recipe = await client.setup_inputs([register])
        if pulse:  # a rising edge: FALSE, TRUE held for a few scans, FALSE
            for level, hold_s in ((False, 0.02), (True, 0.1), (False, 0.02)):
                await client.send(recipe, [level])
                await asyncio.sleep(hold_s)
        else:
            await client.send(recipe, [value])
            await asyncio.sleep(0.02)
    finally:
        await client.close()


def _cmd_operator(args: argparse.Namespace) -> int:
    from plc_runtime.rtde import registers
    from plc_runtime.rtde.client import RtdeError

    try:
        if args.command == "reset":
            asyncio.run(_set_bit(args.host, args.port, registers.IN_RESET, pulse=True, value=True))
            print(f"reset sent to {args.host}:{args.port} ({registers.IN_RESET} rising edge)")
        else:
            asyncio.run(_set_bit(args.host, args.port, registers.IN_STOP_REQUEST, pulse=False, value=not args.release))
            state = "released" if args.release else "requested"
            print(f"stop {state} at {args.host}:{args.port} ({registers.IN_STOP_REQUEST})")
    except RtdeError as exc:
        print(f"plc-runtime {args.command}: {exc}", file=sys.stderr)
        return EXIT_FAILED
    return EXIT_OK


def main(argv: Sequence[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    log.configure("console")
    handlers = {"run": _cmd_run, "check": _cmd_check, "reset": _cmd_operator, "stop": _cmd_operator}
    try:
        return handlers[args.command](args)
    except ConfigError as exc:
        for problem in exc.problems:
            print(problem, file=sys.stderr)
        return EXIT_INVALID
    except KeyboardInterrupt:
        return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
