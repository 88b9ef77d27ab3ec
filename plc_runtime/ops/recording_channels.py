"""The recording's channels: topic names, their schemas and how one message of each is encoded.

One channel per source (docs/recording.md): each scanner's frames, the camera's skeleton frames, the
e-stop, the robot inputs and the operator commands as the scan froze them, the scan header, the
output image, the images forced safe by the executor, the journal (as recorded and as a Foxglove
log) and the Foxglove 3D scene. Every message carries ``scan`` and ``t_s`` (the scan time); device
frames also carry their own ``capture_t_s``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

from plc_runtime.image import (
    EStopFrame,
    OperatorCommands,
    OutputImage,
    RobotInputs,
    ScannerFrame,
    SkeletonFrame,
)
from plc_runtime.ops.recording_schema import decoder_for, encoder_for, schema_of

# The version of the channel layout; replay refuses a file of another version (exit 2).
FORMAT_VERSION = "1"
METADATA_NAME = "plc_runtime.recording"

SCAN = "/scan"
OUTPUT = "/scan/output"
FORCED = "/scan/forced"
SKELETON = "/camera/skeleton"
ESTOP = "/estop"
ROBOT = "/robot/inputs"
COMMANDS = "/operator/commands"
JOURNAL = "/journal"
LOG = "/journal/log"
SCENE = "/scene"
SCANNER_PREFIX = "/scanner/"


@dataclass(frozen=True, slots=True)
class ScanHeader:
    """The scan's own part of the InputImage: its number, time, period and the watchdog flag."""

    scan: int
    t_s: float
    dt_s: float
    watchdog_tripped: bool


def scanner_topic(name: str) -> str:
    return SCANNER_PREFIX + name


_STAMP = {"scan": {"type": "integer"}, "t_s": {"type": "number", "description": "scan time (s)"}}


def _stamped(cls: type, title: str) -> dict[str, Any]:
    schema = schema_of(cls)
    schema["title"] = title
    schema["properties"] = {**_STAMP, **schema["properties"]}
    schema["required"] = ["scan", "t_s", *schema["required"]]
    return schema


def _skeleton_schema() -> dict[str, Any]:
    return {
        "title": "plc_runtime.SkeletonMessage",
        "description": "The camera frame the scan froze (null: no valid frame this scan)",
        "type": "object",
        "properties": {**_STAMP, "skeleton": schema_of(SkeletonFrame | None)},
        "required": ["scan", "t_s", "skeleton"],
    }


JOURNAL_SCHEMA: dict[str, Any] = {
    "title": "plc_runtime.JournalEvent",
    "description": "One journal line (docs/journal.md): scan, t_s, event, then the event's own keys",
    "type": "object",
    "properties": {**_STAMP, "event": {"type": "string"}},
    "required": ["scan", "t_s", "event"],
    "additionalProperties": True,
}


def schemas() -> dict[str, dict[str, Any]]:
    """Schema name -> JSON schema of every plc_runtime message type."""
    return {
        "plc_runtime.ScanHeader": schema_of(ScanHeader),
        "plc_runtime.OutputImage": schema_of(OutputImage),
        "plc_runtime.ScannerMessage": _stamped(ScannerFrame, "plc_runtime.ScannerMessage"),
        "plc_runtime.SkeletonMessage": _skeleton_schema(),
        "plc_runtime.EStopMessage": _stamped(EStopFrame, "plc_runtime.EStopMessage"),
        "plc_runtime.RobotInputsMessage": _stamped(RobotInputs, "plc_runtime.RobotInputsMessage"),
        "plc_runtime.OperatorCommandsMessage": _stamped(
            OperatorCommands, "plc_runtime.OperatorCommandsMessage"
        ),
        "plc_runtime.JournalEvent": JOURNAL_SCHEMA,
    }


def topic_schema(topic: str) -> str:
    """The schema name of a topic."""
    if topic.startswith(SCANNER_PREFIX):
        return "plc_runtime.ScannerMessage"
    return {
        SCAN: "plc_runtime.ScanHeader",
        OUTPUT: "plc_runtime.OutputImage",
        FORCED: "plc_runtime.OutputImage",
        SKELETON: "plc_runtime.SkeletonMessage",
        ESTOP: "plc_runtime.EStopMessage",
        ROBOT: "plc_runtime.RobotInputsMessage",
        COMMANDS: "plc_runtime.OperatorCommandsMessage",
        JOURNAL: "plc_runtime.JournalEvent",
        LOG: "foxglove.Log",
        SCENE: "foxglove.SceneUpdate",
    }[topic]


_encode_header = encoder_for(ScanHeader)
_encode_output = encoder_for(OutputImage)
_encode_scanner = encoder_for(ScannerFrame)
_encode_skeleton = encoder_for(SkeletonFrame | None)
_encode_estop = encoder_for(EStopFrame)
_encode_robot = encoder_for(RobotInputs)
_encode_commands = encoder_for(OperatorCommands)


def dumps(data: Any) -> bytes:
    return json.dumps(data, separators=(",", ":"), allow_nan=False).encode()


def header_data(header: ScanHeader) -> Any:
    return _encode_header(header)


def output_data(image: OutputImage) -> Any:
    return _encode_output(image)


def stamped_data(scan: int, t_s: float, value: Any) -> Any:
    """A source's message: the scan's stamp, then the value's own fields."""
    if isinstance(value, ScannerFrame):
        fields = _encode_scanner(value)
    elif isinstance(value, EStopFrame):
        fields = _encode_estop(value)
    elif isinstance(value, RobotInputs):
        fields = _encode_robot(value)
    elif isinstance(value, OperatorCommands):
        fields = _encode_commands(value)
    else:
        raise TypeError(f"not a recorded source: {type(value).__name__}")
    return {"scan": scan, "t_s": t_s, **fields}


def skeleton_data(scan: int, t_s: float, skeleton: SkeletonFrame | None) -> Any:
    return {"scan": scan, "t_s": t_s, "skeleton": _encode_skeleton(skeleton)}


_decode_header = decoder_for(ScanHeader)
_decode_output = decoder_for(OutputImage)
_decode_skeleton = decoder_for(SkeletonFrame | None)
_SOURCE_DECODERS = {
    "scanner": decoder_for(ScannerFrame),
    "estop": decoder_for(EStopFrame),
    "robot": decoder_for(RobotInputs),
    "commands": decoder_for(OperatorCommands),
}


def decode_header(data: Any) -> ScanHeader:
    header: ScanHeader = _decode_header(data)
    return header


def decode_output(data: Any) -> OutputImage:
    image: OutputImage = _decode_output(data)
    return image


def decode_skeleton(data: Any) -> SkeletonFrame | None:
    skeleton: SkeletonFrame | None = _decode_skeleton(data["skeleton"])
    return skeleton


def decode_source(kind: str, data: Any) -> Any:
    """A stamped source message back to its dataclass (the stamp is dropped)."""
    if not isinstance(data, dict):
        raise ValueError(f"{kind}: not an object")
    return _SOURCE_DECODERS[kind]({k: v for k, v in data.items() if k not in ("scan", "t_s")})
