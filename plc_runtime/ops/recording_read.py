"""Reading a recording back: a file or a rotated series, complete or cut by a crash.

Records are read in file order; a chunk is used only when it is whole, so a file cut mid-chunk
(the daemon killed while recording) gives every message up to its last complete chunk, and the
reader says that the file was cut. A file that is not MCAP, or not a plc_runtime recording of
this format, is a ``RecordingError`` (``replay`` exits 2).
"""

from __future__ import annotations

import json
import re
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.records import Channel, Chunk, Message, Metadata
from mcap.stream_reader import StreamReader, breakup_chunk

from plc_runtime.ops import recording_channels as ch


class RecordingError(Exception):
    """The file cannot be read as a plc_runtime recording."""


@dataclass
class RecordedMessage:
    topic: str
    log_time_ns: int
    data: Any
    raw: bytes  # the message as written: a replay compares its own encoding with these bytes


@dataclass
class Recording:
    files: list[Path]
    metadata: dict[str, str]
    messages: list[RecordedMessage]
    cut: list[Path] = field(default_factory=list)  # files that ended without their summary

    @property
    def cell_overrides(self) -> list[str]:
        return [str(item) for item in json.loads(self.metadata.get("cell_overrides", "[]"))]

    @property
    def scanners(self) -> list[str]:
        return [str(name) for name in json.loads(self.metadata.get("scanners", "[]"))]


_NUMBERED = re.compile(r"^(?P<stem>.*)\.(?P<index>\d{3})$")


def series(path: Path) -> list[Path]:
    """The files of the series ``path`` belongs to, in order (FILE.mcap, FILE.001.mcap, ...)."""
    match = _NUMBERED.match(path.stem)
    first = path.with_name(match.group("stem") + path.suffix) if match else path
    files = [first] if first.exists() else []
    index = 1
    while True:
        numbered = first.with_name(f"{first.stem}.{index:03d}{first.suffix}")
        if not numbered.exists():
            return files
        files.append(numbered)
        index += 1


def _read_file(path: Path, recording: Recording) -> None:
    channels: dict[int, Channel] = {}
    complete = False
    try:
        with path.open("rb") as stream:
            reader = StreamReader(stream, emit_chunks=True, validate_crcs=True)
            for record in reader.records:
                records = breakup_chunk(record, validate_crc=True) if isinstance(record, Chunk) else [record]
                for item in records:
                    if isinstance(item, Channel):
                        channels[item.id] = item
                    elif isinstance(item, Message):
                        channel = channels.get(item.channel_id)
                        if channel is None:
                            raise RecordingError(f"{path}: a message on unknown channel {item.channel_id}")
                        recording.messages.append(
                            RecordedMessage(channel.topic, item.log_time, json.loads(item.data), item.data)
                        )
                    elif (
                        isinstance(item, Metadata)
                        and item.name == ch.METADATA_NAME
                        and not recording.metadata
                    ):
                        recording.metadata = dict(item.metadata)
            complete = True
    except OSError as exc:
        raise RecordingError(f"{path}: {exc.strerror or exc}") from None
    except Exception as exc:  # a cut or corrupt record: keep what came before it
        if not recording.metadata:
            raise RecordingError(
                f"{path}: not a readable MCAP recording ({type(exc).__name__}: {exc})"
            ) from None
    if not complete:
        recording.cut.append(path)


def read_recording(path: str | Path) -> Recording:
    """Every message of the series ``path`` belongs to, in file order."""
    path = Path(path)
    if not path.exists():
        raise RecordingError(f"{path}: no such file")
    files = series(path)
    recording = Recording(files, {}, [])
    for file in files:
        _read_file(file, recording)
    if not recording.metadata:
        raise RecordingError(f"{path}: not a plc_runtime recording (no {ch.METADATA_NAME} metadata)")
    version = recording.metadata.get("format_version")
    if version != ch.FORMAT_VERSION:
        raise RecordingError(f"{path}: recording format {version!r}, this replay reads {ch.FORMAT_VERSION!r}")
    return recording


def iter_topic(recording: Recording, topic: str) -> Iterator[RecordedMessage]:
    return (m for m in recording.messages if m.topic == topic)
