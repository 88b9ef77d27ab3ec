"""The MCAP recorder: a scan observer that hands each scan's frozen images to a writer thread.

The scan's thread does one ``put_nowait`` per scan (and one per batch of journal lines): the
InputImage and OutputImage are frozen, so the writer thread can encode them later. A full queue
drops the item (counted; journalled at most once per second as a ``recording`` line) and never
delays a scan. The writer thread encodes the messages (JSON schema, ``recording_channels.py``),
writes a source's message only when the source changed (device frames, e-stop, commands), ends a
chunk at least once a second (so a file cut by a crash is readable up to its last complete
chunk), and starts the next file of the series when a file reaches ``max_bytes``.
"""

from __future__ import annotations

import json
import queue
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO

from mcap.writer import CompressionType, Writer

from plc_runtime.config.cell import CellConfig
from plc_runtime.image import InputImage, OutputImage
from plc_runtime.journal import Event, JournalWriter
from plc_runtime.ops import recording_channels as ch
from plc_runtime.ops.recording_scene import log_message, scene_update
from plc_runtime.scan.cycle import CellCycle, ScanObserver

DEFAULT_MAX_MB = 512.0  # --record-max-mb's default (app/commands/record_option.py)
QUEUE_ITEMS = 8192  # about 16 s of scans at 500 Hz
CHUNK_BYTES = 1 << 20
FLUSH_EVERY_S = 1.0
SCENE_EVERY_S = 0.1


@dataclass(frozen=True)
class RecordingSource:
    """What the file's metadata holds so that ``replay`` needs nothing else: the cell file's text and
    the overrides applied to it, the scenario's text (if any) and the command as typed."""

    cell_path: str
    cell_yaml: str
    cell_overrides: tuple[str, ...] = ()
    scenario_path: str = ""
    scenario_yaml: str = ""
    command: tuple[str, ...] = ()
    mode: str = "live"  # live (run, bridge) or simulate

    @classmethod
    def of(
        cls,
        cfg: CellConfig,
        overrides: Sequence[str],
        scenario_path: str | None = None,
        command: Sequence[str] = (),
        mode: str = "live",
    ) -> RecordingSource:
        return cls(
            cell_path=cfg.source,
            cell_yaml=Path(cfg.source).read_text(encoding="utf-8"),
            cell_overrides=tuple(overrides),
            scenario_path=scenario_path or "",
            scenario_yaml=Path(scenario_path).read_text(encoding="utf-8") if scenario_path else "",
            command=tuple(command),
            mode=mode,
        )


def series_path(path: Path, index: int) -> Path:
    """File ``index`` of a rotated series: FILE.mcap, then FILE.001.mcap, FILE.002.mcap, ..."""
    return path if index == 0 else path.with_name(f"{path.stem}.{index:03d}{path.suffix}")


@dataclass
class RecordingStats:
    scans: int = 0
    messages: int = 0
    dropped: int = 0
    files: list[Path] = field(default_factory=list)


_Item = tuple[Any, ...]


class Recorder:
    """Owns the MCAP series and the writer thread. ``observers`` plugs it into ``build_scan``."""

    def __init__(
        self,
        path: str | Path,
        cfg: CellConfig,
        source: RecordingSource,
        max_mb: float = DEFAULT_MAX_MB,
        block_when_full: bool = False,
        queue_items: int = QUEUE_ITEMS,
    ):
        self.path = Path(path)
        self.cfg = cfg
        self.source = source
        self.max_bytes = int(max_mb * 1024 * 1024)
        # simulate blocks instead (no deadline to keep; a lossless, repeatable file)
        self.block_when_full = block_when_full
        self.stats = RecordingStats()
        self._queue: queue.Queue[_Item | None] = queue.Queue(maxsize=queue_items)
        self._start_wall_ns = time.time_ns()
        self._thread: threading.Thread | None = None
        self._observer: RecorderObserver | None = None
        self._stream: BinaryIO | None = None
        self._writer: Writer | None = None
        self._channels: dict[str, int] = {}
        self._last: dict[str, bytes] = {}
        self._last_flush = 0.0
        self._next_scene_ns = 0
        self.error: str | None = None
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._open(0)  # a path that cannot be written fails here, before the scan starts

    # ---- the scan's side ------------------------------------------------------------------
    def observers(self, parts: Any) -> list[ScanObserver]:
        """The observer factory for ``build_scan``: taps the journal and watches the cell."""
        journal: JournalWriter | None = parts.journal
        if journal is not None:
            journal.taps.append(self.journal_lines)
        self.start()
        self._observer = RecorderObserver(self, parts.cell, journal)
        return [self._observer]

    def offer(self, item: _Item) -> None:
        if self.block_when_full:
            self._queue.put(item)
            return
        try:
            self._queue.put_nowait(item)
        except queue.Full:
            self.stats.dropped += 1

    def journal_lines(self, events: list[Event]) -> None:
        self.offer(("journal", events, time.time_ns()))

    # ---- the writer thread ----------------------------------------------------------------
    def start(self) -> None:
        if self._thread is None:
            self._thread = threading.Thread(target=self._drain, name="recording", daemon=True)
            self._thread.start()

    def close(self) -> RecordingStats:
        """Write what is queued, finish the file (summary and index), stop the thread."""
        if self._observer is not None:
            self._observer.finish()  # a safe state forced after the last scan
        if self._thread is not None:
            self._queue.put(None)
            self._thread.join()
            self._thread = None
        else:
            self._drain_now()
        self._finish()
        return self.stats

    def _open(self, index: int) -> None:
        path = series_path(self.path, index)
        self._stream = path.open("wb", buffering=0)
        self.stats.files.append(path)
        writer = Writer(self._stream, chunk_size=CHUNK_BYTES, compression=CompressionType.ZSTD)
        writer.start(profile="", library="plc_runtime")
        source = self.source
        writer.add_metadata(
            ch.METADATA_NAME,
            {
                "format_version": ch.FORMAT_VERSION,
                "cell_path": source.cell_path,
                "cell_yaml": source.cell_yaml,
                "cell_overrides": json.dumps(list(source.cell_overrides)),
                "scenario_path": source.scenario_path,
                "scenario_yaml": source.scenario_yaml,
                "command": json.dumps(list(source.command)),
                "mode": source.mode,
                "scanners": json.dumps([s.name for s in self.cfg.scanners]),
                "series_index": str(index),
                "started_unix_ns": str(self._start_wall_ns),
            },
        )
        self._writer = writer
        self._channels = {}
        self._last = {}  # every file of a series starts with every source's state
        self._last_objects: dict[str, Any] = {}
        self._schema_ids: dict[str, int] = {}
        self._last_flush = time.monotonic()

    def _finish(self) -> None:
        if self._writer is not None:
            self._writer.finish()  # type: ignore[no-untyped-call]
            self._writer = None
        if self._stream is not None:
            self._stream.close()
            self._stream = None

    def _channel(self, topic: str) -> int:
        channel = self._channels.get(topic)
        if channel is None:
            assert self._writer is not None
            name = ch.topic_schema(topic)
            schema_id = self._schema_ids.get(name)
            if schema_id is None:
                schema = ch.schemas().get(name) or _foxglove_schema(name)
                schema_id = self._writer.register_schema(name, "jsonschema", ch.dumps(schema))
                self._schema_ids[name] = schema_id
            channel = self._writer.register_channel(topic, "json", schema_id)
            self._channels[topic] = channel
        return channel

    def _unchanged(self, topic: str, value: Any) -> bool:
        """The device handed the scan the same frame object as last time: nothing new to write."""
        if self._last_objects.get(topic) is value and topic in self._last:
            return True
        self._last_objects[topic] = value
        return False

    def _write(self, topic: str, data: Any, log_ns: int, publish_ns: int, dedup: bool = False) -> None:
        if dedup:
            # the stamp changes every scan; the source changed only if the rest did
            key = ch.dumps({k: v for k, v in data.items() if k not in ("scan", "t_s")})
            if self._last.get(topic) == key:
                return
            self._last[topic] = key
        payload = ch.dumps(data)
        assert self._writer is not None
        self._writer.add_message(self._channel(topic), log_ns, payload, publish_ns)
        self.stats.messages += 1
        if self.stats.messages % 256 == 0:
            self._maybe_rotate()  # a chunk may have ended: the size on disk is known

    def _drain(self) -> None:
        while True:
            try:
                item = self._queue.get(timeout=0.2)
            except queue.Empty:
                item = ()
            if item is None:
                self._drain_now()
                return
            try:
                if item:
                    self._handle(item)
                self._maybe_flush()
            except Exception as exc:  # a broken disk ends the recording, never the scan
                self.error = f"{type(exc).__name__}: {exc}"
                self._drop_rest()
                return

    def _drop_rest(self) -> None:
        while True:
            item = self._queue.get()
            if item is None:
                return
            self.stats.dropped += 1

    def _drain_now(self) -> None:
        while True:
            try:
                item = self._queue.get_nowait()
            except queue.Empty:
                return
            if item:
                self._handle(item)

    def _maybe_flush(self) -> None:
        if time.monotonic() - self._last_flush < FLUSH_EVERY_S or self._writer is None:
            return
        self._writer.flush()  # type: ignore[no-untyped-call]
        self._last_flush = time.monotonic()
        self._maybe_rotate()

    def _maybe_rotate(self) -> None:
        assert self._stream is not None
        if self._stream.tell() >= self.max_bytes:
            self._finish()
            self._open(len(self.stats.files))

    def _log_ns(self, t_s: float) -> int:
        return self._start_wall_ns + round(t_s * 1e9)

    def _handle(self, item: _Item) -> None:
        kind = item[0]
        if kind == "scan":
            _, inputs, outputs, capture_ns = item
            self._scan(inputs, outputs, capture_ns)
        elif kind == "forced":
            _, outputs, capture_ns = item
            self._write(ch.FORCED, ch.output_data(outputs), self._log_ns(outputs.t_s), capture_ns)
        elif kind == "journal":
            _, events, capture_ns = item
            for event in events:
                log_ns = self._log_ns(float(event["t_s"]))
                self._write(ch.JOURNAL, event, log_ns, capture_ns)
                self._write(ch.LOG, log_message(event, log_ns), log_ns, capture_ns)

    def _scan(self, inputs: InputImage, outputs: OutputImage, capture_ns: int) -> None:
        scan, t_s = inputs.scan, inputs.t_s
        log_ns = self._log_ns(t_s)
        for frame in inputs.scanners:
            if self._unchanged(ch.scanner_topic(frame.name), frame):
                continue
            self._write(
                ch.scanner_topic(frame.name),
                ch.stamped_data(scan, t_s, frame),
                log_ns,
                self._log_ns(frame.capture_t_s),
                dedup=True,
            )
        skeleton = inputs.skeleton
        if not self._unchanged(ch.SKELETON, skeleton):
            capture_s = skeleton.capture_t_s if skeleton is not None else t_s
            data = ch.skeleton_data(scan, t_s, skeleton)
            self._write(ch.SKELETON, data, log_ns, self._log_ns(capture_s), dedup=True)
        self._write(ch.ESTOP, ch.stamped_data(scan, t_s, inputs.estop), log_ns, capture_ns, dedup=True)
        self._write(ch.ROBOT, ch.stamped_data(scan, t_s, inputs.robot), log_ns, capture_ns)
        self._write(ch.COMMANDS, ch.stamped_data(scan, t_s, inputs.commands), log_ns, capture_ns, dedup=True)
        header = ch.ScanHeader(scan, t_s, inputs.dt_s, inputs.watchdog_tripped)
        self._write(ch.SCAN, ch.header_data(header), log_ns, capture_ns)
        self._write(ch.OUTPUT, ch.output_data(outputs), log_ns, capture_ns)
        if log_ns >= self._next_scene_ns:
            self._next_scene_ns = log_ns + round(SCENE_EVERY_S * 1e9)
            self._write(ch.SCENE, scene_update(self.cfg, inputs, outputs, log_ns), log_ns, capture_ns)
        self.stats.scans += 1


def _foxglove_schema(name: str) -> dict[str, Any]:
    """The schema record of a Foxglove type: Foxglove knows its own types by name, so the record
    holds a short schema (the test validates the messages against the published full schemas)."""
    return {"title": name, "type": "object", "$comment": "a Foxglove well-known schema, by name"}


class RecorderObserver(ScanObserver):
    """The recorder on the scan's thread: one queue item per scan, a drop count journalled once a second."""

    def __init__(
        self,
        recorder: Recorder,
        cell: CellCycle,
        journal: JournalWriter | None,
        clock_ns: Callable[[], int] = time.time_ns,
    ):
        self.recorder = recorder
        self.cell = cell
        self.journal = journal
        self.clock_ns = clock_ns
        self._published: OutputImage | None = None
        self._dropped_reported = 0
        self._next_report_s = 1.0

    def _forced_since(self) -> None:
        latest = self.cell.latest
        if self._published is not None and latest is not None and latest is not self._published:
            self.recorder.offer(("forced", latest, self.clock_ns()))
            self._published = latest

    def before_scan(self, scan: int, t_ns: int) -> None:
        self._forced_since()

    def after_scan(self, scan: int, t_ns: int) -> None:
        inputs, outputs = self.cell.latest_input, self.cell.latest
        if inputs is None or outputs is None:
            return
        self._published = outputs
        self.recorder.offer(("scan", inputs, outputs, self.clock_ns()))
        t_s = t_ns / 1e9
        if t_s >= self._next_report_s:
            self._next_report_s = t_s + 1.0
            dropped = self.recorder.stats.dropped
            if dropped != self._dropped_reported and self.journal is not None:
                self.journal.record(
                    [
                        {
                            "scan": scan,
                            "t_s": t_s,
                            "event": "recording",
                            "dropped": dropped,
                            "since_last": dropped - self._dropped_reported,
                        }
                    ]
                )
                self._dropped_reported = dropped

    def finish(self) -> None:
        self._forced_since()
