"""The recording in Foxglove: the scene and log messages validate against Foxglove's published JSON schemas
(tests/data/foxglove/, with their source), and the layout names topics the recording has."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import jsonschema
import pytest

from plc_runtime.app.cli import main
from plc_runtime.ops import recording_channels as ch
from plc_runtime.ops.recording_read import read_recording
from tests.conftest import ROOT

SCHEMAS = ROOT / "tests" / "data" / "foxglove"
RECORDING = ROOT / "tests" / "data" / "walk_through.mcap"  # recorded live
FAST_WALK = ROOT / "tests" / "data" / "fast_walk.yaml"
LAYOUT = ROOT / "docs" / "foxglove-layout.json"


def _schema(name: str) -> dict[str, Any]:
    schema: dict[str, Any] = json.loads((SCHEMAS / f"{name}.json").read_text(encoding="utf-8"))
    jsonschema.Draft202012Validator.check_schema(schema)
    return schema


def _validator(name: str) -> jsonschema.Draft202012Validator:
    return jsonschema.Draft202012Validator(_schema(name))


@pytest.fixture(scope="module")
def simulated(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A recording the recorder writes now: fast_walk for 3 s under simulate --record."""
    folder = tmp_path_factory.mktemp("foxglove")
    path = folder / "walk.mcap"
    args = ["simulate", str(FAST_WALK), "--set", "duration_s=3", "--out", str(folder / "out")]
    assert main([*args, "--no-progress", "--no-trace", "--record", str(path)]) == 0
    return path


@pytest.fixture(params=["checked_in", "simulated"])
def recording(request: pytest.FixtureRequest) -> Path:
    if request.param == "checked_in":
        return RECORDING
    path: Path = request.getfixturevalue("simulated")
    return path


def test_the_shipped_primitives_are_the_ones_scene_update_embeds() -> None:
    entity = _schema("SceneUpdate")["properties"]["entities"]["items"]
    assert entity["title"] == "foxglove.SceneEntity"
    for name, key in (("LinePrimitive", "lines"), ("SpherePrimitive", "spheres")):
        standalone = {k: v for k, v in _schema(name).items() if k != "$comment"}
        assert entity["properties"][key]["items"] == standalone


def test_scene_updates_validate_against_foxglove_scene_update(recording: Path) -> None:
    schema = _schema("SceneUpdate")
    scene_update = jsonschema.Draft202012Validator(schema)
    entity_keys = set(schema["properties"]["entities"]["items"]["properties"])
    updates = [m.data for m in read_recording(recording).messages if m.topic == ch.SCENE]
    assert len(updates) > 10
    counted = {"lines": 0, "spheres": 0}
    for update in updates:
        scene_update.validate(update)  # the whole message: update, entities, primitives, timestamps
        # the published schema requires no field and allows unknown ones: the keys are checked here
        assert set(update) == {"deletions", "entities"}
        ids = {entity["id"] for entity in update["entities"]}
        assert {"quadrants", "fields", "skeleton"} <= ids
        for entity in update["entities"]:
            assert set(entity) == entity_keys and entity["frame_id"] == "cell"
            assert set(entity["timestamp"]) == {"sec", "nsec"} == set(entity["lifetime"])
            counted["lines"] += len(entity["lines"])
            counted["spheres"] += len(entity["spheres"])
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
