"""The recording in Foxglove: the scene and log messages validate against Foxglove's published JSON schemas
(tests/data/foxglove/, with their source), and the layout names topics the recording has."""

from __future__ import annotations

import json
from pathlib import Path

import jsonschema

from plc_runtime.ops import recording_channels as ch
from plc_runtime.ops.recording_read import read_recording
from tests.conftest import ROOT

SCHEMAS = ROOT / "tests" / "data" / "foxglove"
RECORDING = ROOT / "tests" / "data" / "walk_through.mcap"
LAYOUT = ROOT / "docs" / "foxglove-layout.json"
# foxglove.SceneEntity's fields (schemas/jsonschema/SceneEntity.json)
ENTITY_KEYS = {
    "timestamp",
    "frame_id",
    "id",
    "lifetime",
    "frame_locked",
    "metadata",
    "arrows",
    "cubes",
    "spheres",
    "cylinders",
    "lines",
    "triangles",
    "texts",
    "models",
}
TIME = {
    "type": "object",
    "properties": {
        "sec": {"type": "integer", "minimum": 0},
        "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999},
    },
    "required": ["sec", "nsec"],
}


def _validator(name: str) -> jsonschema.Draft202012Validator:
    schema = json.loads((SCHEMAS / f"{name}.json").read_text(encoding="utf-8"))
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


def test_scene_updates_validate_against_foxglove_schemas() -> None:
    lines, spheres, time = (
        _validator("LinePrimitive"),
        _validator("SpherePrimitive"),
        jsonschema.Draft202012Validator(TIME),
    )
    updates = [m.data for m in read_recording(RECORDING).messages if m.topic == ch.SCENE]
    assert len(updates) > 10
    counted = {"lines": 0, "spheres": 0}
    for update in updates:
        assert set(update) == {"deletions", "entities"}
        ids = {entity["id"] for entity in update["entities"]}
        assert {"quadrants", "fields", "skeleton"} <= ids
        for entity in update["entities"]:
            assert set(entity) <= ENTITY_KEYS and entity["frame_id"] == "cell"
            time.validate(entity["timestamp"])
            for line in entity["lines"]:
                lines.validate(line)
                counted["lines"] += 1
            for sphere in entity["spheres"]:
                spheres.validate(sphere)
                counted["spheres"] += 1
    assert counted["lines"] > 0 and counted["spheres"] > 0  # the fields and the walking person's joints


def test_journal_log_messages_validate_against_foxglove_log() -> None:
    log = _validator("Log")
    messages = [m.data for m in read_recording(RECORDING).messages if m.topic == ch.LOG]
    journal = [m.data for m in read_recording(RECORDING).messages if m.topic == ch.JOURNAL]
    assert len(messages) == len(journal) > 0
    for message in messages:
        log.validate(message)
        assert message["level"] in (2, 3, 4)


def _topics_in_layout(layout: dict[str, object]) -> set[str]:
    text = json.dumps(layout["configById"])
    return {t for t in (ch.SCENE, ch.OUTPUT, ch.LOG) if f'"{t}' in text}


def test_the_layout_shows_the_scene_the_plots_and_the_journal() -> None:
    layout = json.loads(LAYOUT.read_text(encoding="utf-8"))
    panels = set(layout["configById"])
    assert {"3D!cell", "Plot!fraction", "Plot!distance", "Log!journal"} <= panels
    assert _topics_in_layout(layout) == {ch.SCENE, ch.OUTPUT, ch.LOG}
    paths = [
        p["value"] for key in ("Plot!fraction", "Plot!distance") for p in layout["configById"][key]["paths"]
    ]
    assert "/scan/output.safe_fraction" in paths and "/scan/output.closest_distance_m" in paths
    recorded = {m.topic for m in read_recording(RECORDING).messages}
    assert {ch.SCENE, ch.OUTPUT, ch.LOG} <= recorded
    assert Path(LAYOUT).name == "foxglove-layout.json"
