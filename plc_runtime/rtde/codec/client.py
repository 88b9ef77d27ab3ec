"""The client's side of an RTDE session, sans-IO: requests out, replies and data packages in.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from plc_runtime.rtde import variables
from plc_runtime.rtde.codec.framing import (
    DATA_PACKAGE,
    F64,
    GET_URCONTROL_VERSION,
    IN_USE,
    NOT_FOUND,
    PAUSE,
    REQUEST_PROTOCOL_VERSION,
    SETUP_INPUTS,
    SETUP_OUTPUTS,
    START,
    TEXT_MESSAGE,
    U8,
    U16,
    VERSION,
    Framer,
    frame,
)
from plc_runtime.rtde.codec.recipes import Recipe, decode_text


@dataclass(frozen=True, slots=True)
class ProtocolVersionReply:
    accepted: bool


@dataclass(frozen=True, slots=True)
class ControllerVersionReply:
    major: int
    minor: int
    bugfix: int
    build: int


@dataclass(frozen=True, slots=True)
class SetupReply:
    """Reply to O or I: the recipe id (0 = refused) and one type per requested name."""

    kind: int
    recipe_id: int
    types: tuple[str, ...]

    @property
    def valid(self) -> bool:
        return self.recipe_id != 0 and NOT_FOUND not in self.types and IN_USE not in self.types


@dataclass(frozen=True, slots=True)
class StartReply:
    accepted: bool


@dataclass(frozen=True, slots=True)
class PauseReply:
    accepted: bool


@dataclass(frozen=True, slots=True)
class DataReceived:
    recipe_id: int
    values: tuple[Any, ...]


@dataclass(frozen=True, slots=True)
class TextReceived:
    level: int
    message: str
    source: str = ""


@dataclass(frozen=True, slots=True)
class UndecodedPackage:
    package_type: int
    reason: str


ClientEvent = (
    ProtocolVersionReply
    | ControllerVersionReply
    | SetupReply
    | StartReply
    | PauseReply
    | DataReceived
    | TextReceived
    | UndecodedPackage
)


@dataclass
class ClientSession:
    """An application's side of one RTDE connection: requests out, replies and data in.

    Only the newest data package of each chunk of received bytes is decoded (a controller
    client wants the latest state); ``skipped_packages`` counts the ones passed over.
    """

    protocol: int = 1
    output_names: tuple[str, ...] = ()
    output_recipe: Recipe | None = None
    input_recipes: dict[int, Recipe] = field(default_factory=dict)
    skipped_packages: int = 0
    _framer: Framer = field(default_factory=Framer)
    _pending_outputs: list[tuple[str, ...]] = field(default_factory=list)
    _pending_inputs: list[tuple[str, ...]] = field(default_factory=list)
    _pending_protocol: list[int] = field(default_factory=list)

    # -- requests ---------------------------------------------------------------------------
    def request_protocol_version(self, version: int = 2) -> bytes:
        self._pending_protocol.append(version)
        return frame(REQUEST_PROTOCOL_VERSION, U16.pack(version))

    def get_controller_version(self) -> bytes:
        return frame(GET_URCONTROL_VERSION)

    def setup_outputs(self, names: Sequence[str], frequency_hz: float = 125.0) -> bytes:
        """O: in v2 with the frequency; v1 has no frequency field (the controller's maximum)."""
        self._pending_outputs.append(tuple(names))
        body = ",".join(names).encode("ascii")
        if self.protocol >= 2:
            body = F64.pack(frequency_hz) + body
        return frame(SETUP_OUTPUTS, body)

    def setup_inputs(self, names: Sequence[str]) -> bytes:
        self._pending_inputs.append(tuple(names))
        return frame(SETUP_INPUTS, ",".join(names).encode("ascii"))

    def start(self) -> bytes:
        return frame(START)

    def pause(self) -> bytes:
        return frame(PAUSE)

    def send_inputs(self, recipe_id: int, values: Sequence[Any]) -> bytes:
        """U with input recipe ``recipe_id`` (the id byte is there in v1 and v2). Raises ValueError."""
        recipe = self.input_recipes.get(recipe_id)
        if recipe is None:
            raise ValueError(f"input recipe {recipe_id} is not set up")
        if len(values) != len(recipe.names):
            raise ValueError(
                f"input recipe {recipe_id} has {len(recipe.names)} variables, got {len(values)} values"
            )
        try:
            body = recipe.pack(values)
        except (struct.error, TypeError) as exc:
            raise ValueError(f"input recipe {recipe_id} ({', '.join(recipe.names)}): {exc}") from None
        return frame(DATA_PACKAGE, U8.pack(recipe_id) + body)

    def text_message(self, message: str, source: str = "plc_runtime", level: int = 3) -> bytes:
        m, s = message.encode("ascii", "replace")[:255], source.encode("ascii", "replace")[:255]
        return frame(TEXT_MESSAGE, U8.pack(len(m)) + m + U8.pack(len(s)) + s + U8.pack(level))

    # -- replies ----------------------------------------------------------------------------
    def receive_data(self, data: bytes) -> list[ClientEvent]:
        """Decode received bytes. Raises FramingError if the stream cannot be framed."""
        packages = self._framer.feed(data)
        newest_data = -1
        for index, (package_type, _) in enumerate(packages):
            if package_type == DATA_PACKAGE:
                if newest_data >= 0:
                    self.skipped_packages += 1
                newest_data = index
        return [
            self._decode(t, p)
            for index, (t, p) in enumerate(packages)
            if t != DATA_PACKAGE or index == newest_data
        ]

    def _decode(self, package_type: int, payload: bytes) -> ClientEvent:
        try:
            return self._decode_strict(package_type, payload)
        except (struct.error, IndexError, ValueError) as exc:
            return UndecodedPackage(package_type, f"{exc}")

    def _decode_strict(self, package_type: int, payload: bytes) -> ClientEvent:
        if package_type == DATA_PACKAGE:
            if self.output_recipe is None:
                return UndecodedPackage(package_type, "data before an output recipe")
            offset = 1 if self.protocol >= 2 else 0
            if len(payload) - offset != self.output_recipe.size:
                return UndecodedPackage(package_type, f"data of {len(payload)} bytes does not fit the recipe")
            recipe_id = payload[0] if offset else 1
            return DataReceived(recipe_id, self.output_recipe.unpack(payload, offset))
        if package_type == REQUEST_PROTOCOL_VERSION:
            accepted = len(payload) == 1 and payload[0] == 1
            version = self._pending_protocol.pop(0) if self._pending_protocol else self.protocol
            if accepted:
                self.protocol = version
            return ProtocolVersionReply(accepted)
        if package_type == GET_URCONTROL_VERSION:
            return ControllerVersionReply(*VERSION.unpack(payload))
        if package_type == SETUP_OUTPUTS:
            names = self._pending_outputs.pop(0) if self._pending_outputs else ()
            if self.protocol >= 2:
                recipe_id, text = payload[0], payload[1:]
            else:
                text = payload
                recipe_id = 1 if payload and NOT_FOUND.encode() not in payload else 0
            types = tuple(t for t in decode_text(text).split(",") if t)
            reply = SetupReply(SETUP_OUTPUTS, recipe_id, types)
            if reply.valid and len(types) == len(names) and all(t in variables.TYPE_FORMATS for t in types):
                self.output_names = names
                self.output_recipe = Recipe.of(names, types)
            return reply
        if package_type == SETUP_INPUTS:
            names = self._pending_inputs.pop(0) if self._pending_inputs else ()
            types = tuple(t for t in decode_text(payload[1:]).split(",") if t)
            reply = SetupReply(SETUP_INPUTS, payload[0], types)
            if reply.valid and len(types) == len(names) and all(t in variables.TYPE_FORMATS for t in types):
                self.input_recipes[reply.recipe_id] = Recipe.of(names, types)
            return reply
        if package_type == START:
            return StartReply(len(payload) == 1 and payload[0] == 1)
        if package_type == PAUSE:
            return PauseReply(len(payload) == 1 and payload[0] == 1)
        if package_type == TEXT_MESSAGE:
            if self.protocol >= 2:
                n = payload[0]
                message = decode_text(payload[1 : 1 + n])
                m = payload[1 + n]
                source = decode_text(payload[2 + n : 2 + n + m])
                return TextReceived(payload[2 + n + m], message, source)
            return TextReceived(payload[0], decode_text(payload[1:]))
        return UndecodedPackage(package_type, "unknown package type")
