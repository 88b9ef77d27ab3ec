"""``plc-runtime scanner-emulator CELL [--scenario S] [--duration S]``: the scanners as PSENscan devices.

Each simulated scanner of the cell (the device model, looking at the scenario's people) listens
at its ``psenscan:`` address (by default the first on 127.0.0.2, the next on 127.0.0.3, ports
3000 control / 2000 data), answers start and stop requests from any host and sends a revolution of
monitoring frames every frame period to the data port each start request names (docs/psenscan.md).
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import signal
import sys
from typing import Any

from plc_runtime.app.commands.common import EXIT_FAILED, EXIT_OK, add_cell_argument, load_live


def register(commands: Any) -> None:
    parser: argparse.ArgumentParser = commands.add_parser(
        "scanner-emulator", help="serve the cell's simulated scanners as PSENscan UDP devices"
    )
    add_cell_argument(parser)
    parser.add_argument("--scenario", help="scenario file: the people the scanners see (and its faults)")
    parser.add_argument(
        "--duration", type=float, help="stop after this many seconds (default: the scenario's, else never)"
    )
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from plc_runtime.config.cell import psenscan_ip
    from plc_runtime.io.devices import DeviceSet
    from plc_runtime.io.psenscan.transport import EmulatedScanner, Epoch

    live = load_live(args)
    cfg, scenario = live.cfg, live.scenario
    devices = DeviceSet.for_scenario(cfg, scenario) if scenario is not None else DeviceSet(cfg)
    duration_s = args.duration if args.duration is not None else (scenario.length_s if scenario else None)
    epoch = Epoch()  # the scenario begins at the first start request
    emulated = [
        EmulatedScanner(
            model, psenscan_ip(s.psenscan, i), s.psenscan.control_port, s.psenscan.data_port, epoch
        )
        for i, (s, model) in enumerate(zip(cfg.scanners, devices.scanners, strict=True))
    ]

    async def serve() -> int:
        for scanner in emulated:
            try:
                await scanner.start()
            except OSError as exc:
                print(
                    f"plc-runtime scanner-emulator: cannot listen on {scanner.ip} "
                    f"(control {scanner.control_port}, data {scanner.data_port}): {exc.strerror or exc}",
                    file=sys.stderr,
                )
                for started in emulated:
                    await started.close()
                return EXIT_FAILED
            print(
                f"{scanner.model.name}: PSENscan at {scanner.ip}, control port {scanner.control_port}, "
                f"data port {scanner.data_port}, a revolution every {scanner.model.period_s * 1e3:g} ms",
                flush=True,
            )
        print("the scenario begins at the first start request", flush=True)
        done = asyncio.Event()
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(sig, done.set)
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(done.wait(), duration_s)
        for scanner in emulated:
            await scanner.close()
        for scanner in emulated:
            print(
                f"{scanner.model.name}: {scanner.revolutions} revolutions sent, "
                f"{scanner.bad_requests} unreadable requests",
                flush=True,
            )
        return EXIT_OK

    return asyncio.run(serve())
