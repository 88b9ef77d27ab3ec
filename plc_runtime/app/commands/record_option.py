"""``--record FILE.mcap`` and ``--record-max-mb``: the recording option any command that runs a scan takes.

A command adds the arguments with ``add_record_arguments``, opens the recorder with ``open_recorder``
(None without ``--record``), passes ``recorder.observers`` to ``build_scan`` (through the daemon or
``simulate``) and calls ``close_recorder`` when the scan has ended.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import TYPE_CHECKING

from plc_runtime.config.cell import CellConfig
from plc_runtime.config.schema import ConfigError

if TYPE_CHECKING:  # mcap is the record extra's: imported only when a command records
    from plc_runtime.ops.recording import Recorder

DEFAULT_MAX_MB = 512.0


def add_record_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--record",
        metavar="FILE.mcap",
        help="record every input and output of the scan to an MCAP file (docs/recording.md)",
    )
    parser.add_argument(
        "--record-max-mb",
        type=float,
        default=DEFAULT_MAX_MB,
        metavar="MB",
        help="start the next file of the series (FILE.001.mcap, ...) at this size (default: %(default)s)",
    )


def open_recorder(
    args: argparse.Namespace,
    cfg: CellConfig,
    cell_overrides: Sequence[str],
    scenario_path: str | None,
    mode: str = "live",
) -> Recorder | None:
    if not getattr(args, "record", None):
        return None
    if args.record_max_mb <= 0:
        raise ConfigError([f"--record-max-mb: must be > 0, got {args.record_max_mb:g}"])
    try:
        from plc_runtime.ops.recording import Recorder, RecordingSource
    except ImportError as exc:
        needs = "--record: needs the record extra (pip install 'plc_runtime[record]')"
        raise ConfigError([f"{needs}: {exc}"]) from None
    source = RecordingSource.of(cfg, cell_overrides, scenario_path, getattr(args, "argv", ()), mode)
    try:
        return Recorder(
            args.record, cfg, source, max_mb=args.record_max_mb, block_when_full=mode == "simulate"
        )
    except OSError as exc:
        raise ConfigError([f"--record: cannot write {args.record}: {exc.strerror or exc}"]) from None


def close_recorder(recorder: Recorder | None, command: str) -> None:
    if recorder is None:
        return
    stats = recorder.close()
    files = ", ".join(str(p) for p in stats.files)
    print(
        f"recorded {stats.scans} scans, {stats.messages} messages to {files}; dropped {stats.dropped}",
        file=sys.stderr,
    )
    if recorder.error is not None:
        print(f"plc-runtime {command}: recording stopped early: {recorder.error}", file=sys.stderr)
