"""The RTDE wire protocol, sans-IO: bytes in, events out; events in, bytes out.

Framing (every package, both directions, big-endian)::

    +------------+------+---------------------+
    | size  u16  | type | payload (size - 3)  |
    +------------+------+---------------------+
      includes the 3 header bytes; type is an ASCII letter: V v M U O I S P

``ServerSession`` is the controller's side of one connection (its state machine: protocol
version, output recipe, input recipes with ids 1, 2, 3 ... and the inputs it owns);
``ClientSession`` is an application's side. Neither touches a socket: ``server.py``,
``client.py`` and the in-memory lockstep transport move the bytes. Both speak protocol
versions 1 and 2 (v1: no frequency in ``O``, no recipe id in output data packages, a
different server text message). Reactions to bad input follow ``reference/rtde.md``
sections 4 and 8; ``docs/rtde.md`` lists them, and each has a test.
"""

from __future__ import annotations

import functools
import math
import operator
import struct
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from plc_runtime.rtde import variables

HEADER = struct.Struct(">HB")
MAX_PACKAGE = 65535
NAME_LIST_LIMIT = 2048  # the guide's limit; longer lists are processed but noted
MAX_INPUT_RECIPES = 255  # recipe ids are a uint8; 0 means "refused"
MIN_FREQUENCY_HZ = 1.0  # the guide: "the frequency must be between 1 and 125 Hz" (CB3)

REQUEST_PROTOCOL_VERSION = ord("V")
GET_URCONTROL_VERSION = ord("v")
TEXT_MESSAGE = ord("M")
DATA_PACKAGE = ord("U")
SETUP_OUTPUTS = ord("O")
SETUP_INPUTS = ord("I")
START = ord("S")
PAUSE = ord("P")
PACKAGE_TYPES = frozenset(
    {
        REQUEST_PROTOCOL_VERSION,
        GET_URCONTROL_VERSION,
        TEXT_MESSAGE,
        DATA_PACKAGE,
        SETUP_OUTPUTS,
        SETUP_INPUTS,
        START,
        PAUSE,
    }
)
SUPPORTED_PROTOCOLS = (1, 2)

NOT_FOUND = "NOT_FOUND"
IN_USE = "IN_USE"

_U8 = struct.Struct(">B")
_U16 = struct.Struct(">H")
_F64 = struct.Struct(">d")
_VERSION = struct.Struct(">IIII")


class FramingError(Exception):
    """The byte stream cannot be framed any more (size field < 3): the connection must close."""


def frame(package_type: int, payload: bytes = b"") -> bytes:
    size = len(payload) + 3
    if size > MAX_PACKAGE:
        raise ValueError(f"RTDE package of {size} bytes exceeds {MAX_PACKAGE}")
    return HEADER.pack(size, package_type) + payload


class Framer:
    """Reassembles packages from arbitrary chunks of a TCP stream.

    Holds at most one incomplete package (<= 65535 bytes) between calls.
    """

    def __init__(self) -> None:
        self._buffer = bytearray()

    @property
    def pending(self) -> int:
        """Bytes received that do not yet make a whole package."""
        return len(self._buffer)

    def feed(self, data: bytes) -> list[tuple[int, bytes]]:
        """Append ``data``; return every complete (type, payload). Raises FramingError."""
        buffer = self._buffer
        buffer += data
        packages: list[tuple[int, bytes]] = []
        offset = 0
        end = len(buffer)
        unpack_from = HEADER.unpack_from
        while end - offset >= 3:
            size, package_type = unpack_from(buffer, offset)
            if size < 3:
                del buffer[:]
                raise FramingError(f"package size field {size} < 3")
            if end - offset < size:
                break
            packages.append((package_type, bytes(buffer[offset + 3 : offset + size])))
            offset += size
        if offset:
            del buffer[:offset]
        return packages


# ----------------------------------------------------------------------------------------------
# Recipes: one precompiled struct (and one compiled flatten/regroup) per list of types


def _compile_pack(codec: struct.Struct, lengths: Sequence[int]) -> Callable[[Sequence[Any]], bytes]:
    """One function that packs recipe values with a single C call: ``pack(v[0], *v[1], ...)``.

    Generated from integer indices only (as ``collections.namedtuple`` does), so the flatten
    of vector values costs no Python loop on the hot path.
    """
    arguments = ", ".join(f"*values[{i}]" if n else f"values[{i}]" for i, n in enumerate(lengths))
    namespace: dict[str, Any] = {"_pack": codec.pack}
    exec(f"def pack_values(values):\n    return _pack({arguments})\n", namespace)
    function: Callable[[Sequence[Any]], bytes] = namespace["pack_values"]
    return function


def _compile_regroup(lengths: Sequence[int]) -> Callable[[tuple[Any, ...]], tuple[Any, ...]]:
    """Flat struct values -> one value per variable (vectors as tuples), in C via itemgetter."""
    if not any(lengths):
        return lambda flat: flat
    keys: list[int | slice] = []
    index = 0
    for n in lengths:
        keys.append(slice(index, index + n) if n else index)
        index += n or 1
    getter = operator.itemgetter(*keys)
    if len(keys) == 1:
        return lambda flat: (getter(flat),)
    return getter


@dataclass(frozen=True, slots=True, eq=False)
class Recipe:
    """An ordered list of variables with their types and the struct that packs them.

    ``Recipe.of`` returns the same object for the same names and types, so connections with
    equal recipes share it (and the server builds their data package once per cycle).
    """

    names: tuple[str, ...]
    types: tuple[str, ...]
    codec: struct.Struct
    vector_lengths: tuple[int, ...]  # 0 for a scalar
    pack: Callable[[Sequence[Any]], bytes] = field(repr=False)
    _regroup: Callable[[tuple[Any, ...]], tuple[Any, ...]] = field(repr=False)

    @classmethod
    def of(cls, names: Sequence[str], types: Sequence[str]) -> Recipe:
        return _recipe(tuple(names), tuple(types))

    @property
    def size(self) -> int:
        return self.codec.size

    def unpack(self, payload: bytes | bytearray | memoryview, offset: int = 0) -> tuple[Any, ...]:
        return self._regroup(self.codec.unpack_from(payload, offset))


@functools.lru_cache(maxsize=512)
def _recipe(names: tuple[str, ...], types: tuple[str, ...]) -> Recipe:
    codec = struct.Struct(">" + "".join(variables.TYPE_FORMATS[t] for t in types))
    lengths = tuple(variables.TYPE_LENGTHS.get(t, 0) for t in types)
    return Recipe(names, types, codec, lengths, _compile_pack(codec, lengths), _compile_regroup(lengths))


def parse_names(payload: bytes) -> tuple[str, ...]:
    """Split a comma-separated name list; strip blanks, drop empty entries (ur_rtde's trailing comma)."""
    text = payload.decode("ascii", errors="replace")
    return tuple(name.strip() for name in text.split(",") if name.strip())


def _text(payload: bytes) -> str:
    return payload.decode("ascii", errors="replace")


def _shown(names: Sequence[str], limit: int = 10) -> str:
    """A short, printable list of names for a log line."""
    shown = ", ".join(name[:40].encode("ascii", "backslashreplace").decode() for name in names[:limit])
    return shown + (f" (+{len(names) - limit} more)" if len(names) > limit else "")


# ----------------------------------------------------------------------------------------------
# Server side


@dataclass(frozen=True, slots=True)
class InputsWritten:
    """A client's input data package, decoded with its recipe."""

    recipe_id: int
    names: tuple[str, ...]
    values: tuple[Any, ...]


@dataclass(frozen=True, slots=True)
class StreamingChanged:
    """Output streaming started (``started``) or stopped for this connection."""

    started: bool


@dataclass(frozen=True, slots=True)
class Notice:
    """Something the I/O layer should log (a dropped package, a refused recipe).

    ``kind`` is a stable short name (the reaction table of docs/rtde.md uses it), so the
    server can count and rate-limit notices per kind.
    """

    level: str
    message: str
    kind: str = "notice"


@dataclass(frozen=True, slots=True)
class CloseConnection:
    """The connection cannot continue (unframeable stream, unanswerable request)."""

    reason: str


ServerEvent = InputsWritten | StreamingChanged | Notice | CloseConnection


@dataclass(frozen=True, slots=True)
class OutputRecipe:
    recipe: Recipe
    frequency_hz: float  # as requested
    divider: int  # every N-th controller cycle

    def rate_hz(self, base_rate_hz: float) -> float:
        return base_rate_hz / self.divider


class InputOwnership:
    """Which connection controls which input variable (shared by every session of a server)."""

    def __init__(self) -> None:
        self._owner: dict[str, int] = {}

    def owner(self, name: str) -> int | None:
        return self._owner.get(name)

    def owned_by(self, connection_id: int) -> frozenset[str]:
        return frozenset(n for n, owner in self._owner.items() if owner == connection_id)

    def claim(self, connection_id: int, names: Sequence[str]) -> None:
        for name in names:
            self._owner[name] = connection_id

    def release(self, connection_id: int) -> None:
        for name in [n for n, owner in self._owner.items() if owner == connection_id]:
            del self._owner[name]


def output_divider(frequency_hz: float, base_rate_hz: float) -> int:
    """The controller's divider rule: send every N-th cycle, N = floor(base / f), at least 1.

    f <= 0, NaN, inf or at/above the base rate means the base rate (N = 1); f below 1 Hz (the
    guide's minimum) is taken as 1 Hz, so N never exceeds the base rate.
    """
    if not math.isfinite(frequency_hz) or frequency_hz <= 0 or frequency_hz >= base_rate_hz:
        return 1
    return max(1, int(base_rate_hz // max(frequency_hz, MIN_FREQUENCY_HZ)))


class ServerSession:
    """The controller side of one RTDE connection."""

    def __init__(
        self,
        connection_id: int,
        controller_version: tuple[int, int, int, int],
        base_rate_hz: float,
        ownership: InputOwnership,
        output_type: Callable[[str], str | None] = variables.output_type,
        input_type: Callable[[str], str | None] = variables.input_type,
    ):
        self.connection_id = connection_id
        self.controller_version = controller_version
        self.base_rate_hz = base_rate_hz
        self.ownership = ownership
        self._output_type = output_type
        self._input_type = input_type
        self._version_reply = frame(GET_URCONTROL_VERSION, _VERSION.pack(*controller_version))
        self.protocol = 1  # until a V is accepted (the guide)
        self.output: OutputRecipe | None = None
        self.started = False
        self.input_recipes: dict[int, Recipe] = {}
        self.next_input_id = 1  # the number the next I request uses up, success or not
        self.setup_done = False  # a valid recipe (O or I) exists: the idle timeout no longer applies
        self.packages_received = 0  # whole packages handled, good or bad
        self.framer = Framer()

    # -- bytes in ---------------------------------------------------------------------------
    def receive_data(self, data: bytes) -> tuple[bytes, list[ServerEvent]]:
        """Feed received bytes; return the reply bytes to send and the events for the server.

        Never raises: every problem is a ``Notice`` (the package is ignored) or a final
        ``CloseConnection`` (nothing after it is processed).
        """
        try:
            packages = self.framer.feed(data)
            failure: str | None = None
        except FramingError as exc:
            packages, failure = [], str(exc)
        replies: list[bytes] = []
        events: list[ServerEvent] = []
        self.packages_received += len(packages)
        for package_type, payload in packages:
            self._handle(package_type, payload, replies, events)
            if events and isinstance(events[-1], CloseConnection):
                return b"".join(replies), events
        if failure is not None:
            events.append(CloseConnection(failure))
        return b"".join(replies), events

    def close(self) -> None:
        """The connection is gone (closed or reset): give its inputs back."""
        self.started = False
        self.ownership.release(self.connection_id)

    def _handle(
        self, package_type: int, payload: bytes, replies: list[bytes], events: list[ServerEvent]
    ) -> None:
        if package_type == DATA_PACKAGE:
            self._data(payload, events)
        elif package_type == REQUEST_PROTOCOL_VERSION:
            version = _U16.unpack(payload)[0] if len(payload) == 2 else None
            accepted = version in SUPPORTED_PROTOCOLS
            if accepted:
                assert version is not None
                self.protocol = version
            else:
                events.append(
                    Notice(
                        "warning",
                        f"V: protocol version payload {payload[:8].hex()} refused",
                        "version_refused",
                    )
                )
            replies.append(frame(REQUEST_PROTOCOL_VERSION, _U8.pack(1 if accepted else 0)))
        elif package_type == GET_URCONTROL_VERSION:
            replies.append(self._version_reply)
        elif package_type == SETUP_OUTPUTS:
            self._setup_outputs(payload, replies, events)
        elif package_type == SETUP_INPUTS:
            self._setup_inputs(payload, replies, events)
        elif package_type == START:
            ok = self.output is not None
            replies.append(frame(START, _U8.pack(1 if ok else 0)))
            if ok and not self.started:
                self.started = True
                events.append(StreamingChanged(True))
            elif not ok:
                events.append(Notice("warning", "S: refused, no valid output recipe", "start_refused"))
        elif package_type == PAUSE:
            replies.append(frame(PAUSE, _U8.pack(1)))  # always answered (pitfall P4)
            if self.started:
                self.started = False
                events.append(StreamingChanged(False))
        elif package_type == TEXT_MESSAGE:
            events.append(Notice("info", f"M from client: {_text(payload)[:200]!r}", "text_message"))
        else:
            events.append(
                Notice(
                    "warning",
                    f"unknown package type {package_type} ({len(payload)} bytes) ignored",
                    "unknown_type",
                )
            )

    def _setup_outputs(self, payload: bytes, replies: list[bytes], events: list[ServerEvent]) -> None:
        if self.protocol >= 2:
            if len(payload) < 8:
                events.append(
                    Notice(
                        "warning",
                        f"O: payload of {len(payload)} bytes has no frequency, refused",
                        "no_frequency",
                    )
                )
                self._refuse_outputs(events)
                replies.append(frame(SETUP_OUTPUTS, _U8.pack(0)))
                return
            frequency = _F64.unpack_from(payload)[0]
            names = parse_names(payload[8:])
        else:
            frequency = self.base_rate_hz  # v1 cannot ask for a frequency: the maximum is used
            names = parse_names(payload)
        if len(payload) > NAME_LIST_LIMIT:
            events.append(
                Notice(
                    "info",
                    f"O: name list of {len(payload)} bytes exceeds {NAME_LIST_LIMIT}",
                    "long_name_list",
                )
            )
        types = [self._output_type(name) or NOT_FOUND for name in names]
        valid = bool(names) and NOT_FOUND not in types
        recipe: Recipe | None = None
        if valid:
            recipe = Recipe.of(names, types)
            if recipe.size + 4 > MAX_PACKAGE:
                events.append(
                    Notice(
                        "warning",
                        f"O: recipe of {recipe.size} bytes is too large for a data package, refused",
                        "recipe_too_large",
                    )
                )
                valid, recipe = False, None
        body = ",".join(types).encode("ascii")
        reply_payload = (_U8.pack(1 if valid else 0) if self.protocol >= 2 else b"") + body
        if len(reply_payload) + 3 > MAX_PACKAGE:
            events.append(
                CloseConnection(f"O: the reply for {len(names)} names would exceed {MAX_PACKAGE} bytes")
            )
            return
        replies.append(frame(SETUP_OUTPUTS, reply_payload))
        if recipe is not None:
            divider = output_divider(frequency, self.base_rate_hz)
            if not (math.isfinite(frequency) and MIN_FREQUENCY_HZ <= frequency <= self.base_rate_hz):
                rate = self.base_rate_hz / divider
                events.append(
                    Notice(
                        "info", f"O: frequency {frequency!r} Hz served at {rate:g} Hz", "frequency_clamped"
                    )
                )
            self.output = OutputRecipe(recipe, frequency, divider)
            self.setup_done = True
        else:
            missing = [n for n, t in zip(names, types, strict=True) if t == NOT_FOUND]
            if missing:
                events.append(
                    Notice("warning", f"O: recipe refused, NOT_FOUND: {_shown(missing)}", "not_found")
                )
            elif not names:
                events.append(Notice("warning", "O: recipe refused, no names", "no_names"))
            self._refuse_outputs(events)

    def _refuse_outputs(self, events: list[ServerEvent]) -> None:
        """A refused O leaves no output recipe: S is refused and a running stream stops."""
        self.output = None
        if self.started:
            self.started = False
            events.append(StreamingChanged(False))

    def _setup_inputs(self, payload: bytes, replies: list[bytes], events: list[ServerEvent]) -> None:
        names = parse_names(payload)
        if len(payload) > NAME_LIST_LIMIT:
            events.append(
                Notice(
                    "info",
                    f"I: name list of {len(payload)} bytes exceeds {NAME_LIST_LIMIT}",
                    "long_name_list",
                )
            )
        types: list[str] = []
        for name in names:
            input_type = self._input_type(name)
            owner = self.ownership.owner(name)
            if input_type is None:
                types.append(NOT_FOUND)
            elif owner is not None and owner != self.connection_id:
                types.append(IN_USE)
            else:
                types.append(input_type)
        valid = bool(names) and NOT_FOUND not in types and IN_USE not in types
        # A failed recipe still uses up its number so that later ids never shift (pitfall P1/P2).
        number = self.next_input_id
        self.next_input_id = min(number + 1, MAX_INPUT_RECIPES + 1)
        recipe_id = number if valid and number <= MAX_INPUT_RECIPES else 0
        reply_payload = _U8.pack(recipe_id) + ",".join(types).encode("ascii")
        if len(reply_payload) + 3 > MAX_PACKAGE:
            events.append(
                CloseConnection(f"I: the reply for {len(names)} names would exceed {MAX_PACKAGE} bytes")
            )
            return
        recipe = Recipe.of(names, types) if recipe_id else None
        if recipe is not None and recipe.size + 4 > MAX_PACKAGE:
            recipe_id, recipe = 0, None
            reply_payload = _U8.pack(0) + reply_payload[1:]
            events.append(
                Notice(
                    "warning", f"I: recipe {number} does not fit a data package, refused", "recipe_too_large"
                )
            )
        replies.append(frame(SETUP_INPUTS, reply_payload))
        if recipe is not None:
            self.input_recipes[recipe_id] = recipe
            self.ownership.claim(self.connection_id, names)
            self.setup_done = True
            return
        missing = [n for n, t in zip(names, types, strict=True) if t == NOT_FOUND]
        in_use = [n for n, t in zip(names, types, strict=True) if t == IN_USE]
        if missing:
            events.append(
                Notice("warning", f"I: recipe {number} refused, NOT_FOUND: {_shown(missing)}", "not_found")
            )
        if in_use:
            events.append(
                Notice("warning", f"I: recipe {number} refused, IN_USE: {_shown(in_use)}", "in_use")
            )
        if not names:
            events.append(Notice("warning", f"I: recipe {number} refused, no names", "no_names"))
        elif valid and number > MAX_INPUT_RECIPES:
            events.append(
                Notice(
                    "warning", f"I: refused, more than {MAX_INPUT_RECIPES} input recipes", "too_many_recipes"
                )
            )

    def _data(self, payload: bytes, events: list[ServerEvent]) -> None:
        if not payload:
            events.append(Notice("warning", "U: empty data package dropped", "empty_data"))
            return
        recipe_id = payload[0]
        recipe = self.input_recipes.get(recipe_id)
        if recipe is None:
            events.append(
                Notice(
                    "warning", f"U: unknown input recipe id {recipe_id}, package dropped", "unknown_recipe"
                )
            )
            return
        if len(payload) - 1 != recipe.size:
            events.append(
                Notice(
                    "warning",
                    f"U: recipe {recipe_id} needs {recipe.size} bytes, got {len(payload) - 1}, dropped",
                    "wrong_length",
                )
            )
            return
        events.append(InputsWritten(recipe_id, recipe.names, recipe.unpack(payload, 1)))

    # -- bytes out --------------------------------------------------------------------------
    def data_package(self, values: Sequence[Any]) -> bytes:
        """Encode one output data package for this connection's recipe (values in recipe order)."""
        assert self.output is not None
        return encode_data(self.output.recipe, self.protocol, values)


def encode_data(recipe: Recipe, protocol: int, values: Sequence[Any]) -> bytes:
    """One output data package: v2 carries the output recipe id (always 1), v1 does not."""
    body = recipe.pack(values)
    if protocol >= 2:
        return HEADER.pack(len(body) + 4, DATA_PACKAGE) + b"\x01" + body
    return HEADER.pack(len(body) + 3, DATA_PACKAGE) + body


# ----------------------------------------------------------------------------------------------
# Client side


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
        return frame(REQUEST_PROTOCOL_VERSION, _U16.pack(version))

    def get_controller_version(self) -> bytes:
        return frame(GET_URCONTROL_VERSION)

    def setup_outputs(self, names: Sequence[str], frequency_hz: float = 125.0) -> bytes:
        """O: in v2 with the frequency; v1 has no frequency field (the controller's maximum)."""
        self._pending_outputs.append(tuple(names))
        body = ",".join(names).encode("ascii")
        if self.protocol >= 2:
            body = _F64.pack(frequency_hz) + body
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
        return frame(DATA_PACKAGE, _U8.pack(recipe_id) + body)

    def text_message(self, message: str, source: str = "plc_runtime", level: int = 3) -> bytes:
        m, s = message.encode("ascii", "replace")[:255], source.encode("ascii", "replace")[:255]
        return frame(TEXT_MESSAGE, _U8.pack(len(m)) + m + _U8.pack(len(s)) + s + _U8.pack(level))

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
            return ControllerVersionReply(*_VERSION.unpack(payload))
        if package_type == SETUP_OUTPUTS:
            names = self._pending_outputs.pop(0) if self._pending_outputs else ()
            if self.protocol >= 2:
                recipe_id, text = payload[0], payload[1:]
            else:
                text = payload
                recipe_id = 1 if payload and NOT_FOUND.encode() not in payload else 0
            types = tuple(t for t in _text(text).split(",") if t)
            reply = SetupReply(SETUP_OUTPUTS, recipe_id, types)
            if reply.valid and len(types) == len(names) and all(t in variables.TYPE_FORMATS for t in types):
                self.output_names = names
                self.output_recipe = Recipe.of(names, types)
            return reply
        if package_type == SETUP_INPUTS:
            names = self._pending_inputs.pop(0) if self._pending_inputs else ()
            types = tuple(t for t in _text(payload[1:]).split(",") if t)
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
                message = _text(payload[1 : 1 + n])
                m = payload[1 + n]
                source = _text(payload[2 + n : 2 + n + m])
                return TextReceived(payload[2 + n + m], message, source)
            return TextReceived(payload[0], _text(payload[1:]))
        return UndecodedPackage(package_type, "unknown package type")
