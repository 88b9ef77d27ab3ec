"""The ``plc-runtime`` command line: one subcommand per module of ``plc_runtime.commands``.

Exit codes (a contract for scripts, see ``commands/common.py``): 0 success; 1 a check failed
or the daemon could not be reached; 2 invalid input (config, scenario, arguments), always as
a message naming the file and key, never a traceback; 3 the robot client lost its link; 4 the
robot client's registers are held by another client.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

from plc_runtime.app import log
from plc_runtime.app.commands import (
    bridge,
    check,
    kpi,
    operator,
    replay,
    robot,
    run,
    scanner_emulator,
    simulate,
    verify,
)
from plc_runtime.app.commands.common import EXIT_INVALID, EXIT_OK
from plc_runtime.config.reading import DEFAULT_MAX_FILE_BYTES, set_max_file_bytes
from plc_runtime.config.schema import ConfigError

COMMANDS = (run, check, operator, simulate, kpi, robot, verify, replay, scanner_emulator, bridge)


def parser() -> argparse.ArgumentParser:
    top = argparse.ArgumentParser(
        prog="plc-runtime", description="Soft-PLC cyclic safety runtime for an HRC cell (not safety-rated)."
    )
    top.add_argument(
        "--max-file-bytes",
        type=int,
        default=DEFAULT_MAX_FILE_BYTES,
        metavar="N",
        help=f"refuse config and scenario files larger than N bytes (default {DEFAULT_MAX_FILE_BYTES})",
    )
    commands = top.add_subparsers(dest="command", required=True)
    for module in COMMANDS:
        module.register(commands)
    return top


def main(argv: Sequence[str] | None = None) -> int:
    args = parser().parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)  # as typed: reports quote their command
    log.configure("console")
    try:
        set_max_file_bytes(args.max_file_bytes)
        result: int = args.handler(args)
        return result
    except ConfigError as exc:
        for problem in exc.problems:
            print(problem, file=sys.stderr)
        return EXIT_INVALID
    except KeyboardInterrupt:
        return EXIT_OK
    except BrokenPipeError:
        # the reader went away (`plc-runtime robot | head`): stop quietly, as Unix tools do
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
