"""The controller's side of an RTDE session, sans-IO: bytes in, events out; events in, bytes out.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from plc_runtime.rtde import variables
from plc_runtime.rtde.codec.framing import (
    DATA_PACKAGE,
    F64,
    GET_URCONTROL_VERSION,
    HEADER,
    IN_USE,
    MAX_INPUT_RECIPES,
    MAX_NAME_LIST_BYTES,
    MAX_PACKAGE,
    MIN_FREQUENCY_HZ,
    NAME_LIST_LIMIT,
    NOT_FOUND,
    PAUSE,
    REQUEST_PROTOCOL_VERSION,
    SETUP_INPUTS,
    SETUP_OUTPUTS,
    START,
    SUPPORTED_PROTOCOLS,
    TEXT_MESSAGE,
    U8,
    U16,
    VERSION,
    Framer,
    FramingError,
    frame,
)
from plc_runtime.rtde.codec.recipes import Recipe, decode_text, parse_names, shown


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


@dataclass(frozen=True, slots=True)
class AccessRefused:
    """An input setup asked for names this connection may not write (``may_write`` said no)."""

    recipe_number: int
    names: tuple[str, ...]


ServerEvent = InputsWritten | StreamingChanged | Notice | CloseConnection | AccessRefused


def _anyone(name: str) -> bool:
    return True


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
        may_write: Callable[[str], bool] = _anyone,
        shared_inputs: frozenset[str] = frozenset(),
        on_text: Callable[[str], None] | None = None,
    ):
        self.connection_id = connection_id
        self.may_write = may_write  # the connection's role: a name it may not write is IN_USE
        self.shared_inputs = shared_inputs  # written by many connections at once, owned by none
        # A client's text message, handed over at once: a role claim in it must count for the
        # setups that follow in the same read, before any event is handled.
        self.on_text = on_text
        self.controller_version = controller_version
        self.base_rate_hz = base_rate_hz
        self.ownership = ownership
        self._output_type = output_type
        self._input_type = input_type
        self._version_reply = frame(GET_URCONTROL_VERSION, VERSION.pack(*controller_version))
        self.protocol = 1  # until a V is accepted (the guide)
        self.output: OutputRecipe | None = None
        self.started = False
        self.input_recipes: dict[int, Recipe] = {}
        self.next_input_id = 1  # the number the next I request uses up, success or not
        self.setup_done = False  # a valid recipe (O or I) exists: the idle timeout no longer applies
        self.packages_received = 0  # whole packages handled, good or bad
        self.setups_received = 0  # O and I packages handled (the server budgets them per second)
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
            version = U16.unpack(payload)[0] if len(payload) == 2 else None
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
            replies.append(frame(REQUEST_PROTOCOL_VERSION, U8.pack(1 if accepted else 0)))
        elif package_type == GET_URCONTROL_VERSION:
            replies.append(self._version_reply)
        elif package_type == SETUP_OUTPUTS:
            self.setups_received += 1
            self._setup_outputs(payload, replies, events)
        elif package_type == SETUP_INPUTS:
            self.setups_received += 1
            self._setup_inputs(payload, replies, events)
        elif package_type == START:
            ok = self.output is not None
            replies.append(frame(START, U8.pack(1 if ok else 0)))
            if ok and not self.started:
                self.started = True
                events.append(StreamingChanged(True))
            elif not ok:
                events.append(Notice("warning", "S: refused, no valid output recipe", "start_refused"))
        elif package_type == PAUSE:
            replies.append(frame(PAUSE, U8.pack(1)))  # always answered: ur_rtde waits for the reply
            if self.started:
                self.started = False
                events.append(StreamingChanged(False))
        elif package_type == TEXT_MESSAGE:
            message = decode_text(payload)
            if self.protocol >= 2 and payload and 1 + payload[0] <= len(payload):
                message = decode_text(payload[1 : 1 + payload[0]])  # v2: length-prefixed message
            if self.on_text is not None:
                self.on_text(message[:255])  # the server logs it, unless it holds a token
            else:
                events.append(Notice("info", f"M from client: {message[:200]!r}", "text_message"))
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
                replies.append(frame(SETUP_OUTPUTS, U8.pack(0)))
                return
            if self._names_over_limit("O", len(payload) - 8, events):
                self._refuse_outputs(events)
                replies.append(frame(SETUP_OUTPUTS, U8.pack(0)))
                return
            frequency = F64.unpack_from(payload)[0]
            names = parse_names(payload[8:])
        else:
            if self._names_over_limit("O", len(payload), events):
                self._refuse_outputs(events)
                replies.append(frame(SETUP_OUTPUTS, b""))
                return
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
        reply_payload = (U8.pack(1 if valid else 0) if self.protocol >= 2 else b"") + body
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
                    Notice("warning", f"O: recipe refused, NOT_FOUND: {shown(missing)}", "not_found")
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

    def _names_over_limit(self, request: str, size: int, events: list[ServerEvent]) -> bool:
        if size <= MAX_NAME_LIST_BYTES:
            return False
        events.append(
            Notice(
                "warning",
                f"{request}: name list of {size} bytes over {MAX_NAME_LIST_BYTES}, refused unread",
                "names_over_limit",
            )
        )
        return True

    def _setup_inputs(self, payload: bytes, replies: list[bytes], events: list[ServerEvent]) -> None:
        if self._names_over_limit("I", len(payload), events):
            number = self.next_input_id  # a refused recipe still uses up its number
            self.next_input_id = min(number + 1, MAX_INPUT_RECIPES + 1)
            replies.append(frame(SETUP_INPUTS, U8.pack(0)))
            return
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
        forbidden: list[str] = []
        for name in names:
            input_type = self._input_type(name)
            owner = self.ownership.owner(name)
            if input_type is None:
                types.append(NOT_FOUND)
            elif not self.may_write(name):
                types.append(IN_USE)  # as a UR refuses: the connection is kept
                forbidden.append(name)
            elif owner is not None and owner != self.connection_id and name not in self.shared_inputs:
                types.append(IN_USE)
            else:
                types.append(input_type)
        valid = bool(names) and NOT_FOUND not in types and IN_USE not in types
        # A failed recipe still uses up its number so that later ids never shift.
        number = self.next_input_id
        self.next_input_id = min(number + 1, MAX_INPUT_RECIPES + 1)
        recipe_id = number if valid and number <= MAX_INPUT_RECIPES else 0
        reply_payload = U8.pack(recipe_id) + ",".join(types).encode("ascii")
        if len(reply_payload) + 3 > MAX_PACKAGE:
            events.append(
                CloseConnection(f"I: the reply for {len(names)} names would exceed {MAX_PACKAGE} bytes")
            )
            return
        recipe = Recipe.of(names, types) if recipe_id else None
        if recipe is not None and recipe.size + 4 > MAX_PACKAGE:
            recipe_id, recipe = 0, None
            reply_payload = U8.pack(0) + reply_payload[1:]
            events.append(
                Notice(
                    "warning", f"I: recipe {number} does not fit a data package, refused", "recipe_too_large"
                )
            )
        replies.append(frame(SETUP_INPUTS, reply_payload))
        if forbidden:
            events.append(AccessRefused(number, tuple(forbidden)))
        if recipe is not None:
            self.input_recipes[recipe_id] = recipe
            self.ownership.claim(self.connection_id, [n for n in names if n not in self.shared_inputs])
            self.setup_done = True
            return
        missing = [n for n, t in zip(names, types, strict=True) if t == NOT_FOUND]
        in_use = [n for n, t in zip(names, types, strict=True) if t == IN_USE]
        if missing:
            events.append(
                Notice("warning", f"I: recipe {number} refused, NOT_FOUND: {shown(missing)}", "not_found")
            )
        if in_use:
            events.append(
                Notice("warning", f"I: recipe {number} refused, IN_USE: {shown(in_use)}", "in_use")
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
        bad = recipe.bad_bool(payload, 1)
        if bad is not None:
            events.append(
                Notice(
                    "warning",
                    f"U: recipe {recipe_id}: BOOL byte 0x{payload[1 + bad]:02x} at {bad} not 0 or 1, dropped",
                    "bad_bool",
                )
            )
            return
        events.append(InputsWritten(recipe_id, recipe.names, recipe.unpack(payload, 1)))

    # -- bytes out --------------------------------------------------------------------------
    def data_package(self, values: Sequence[Any]) -> bytes:
        """Encode one output data package for this connection's recipe (values in recipe order)."""
        assert self.output is not None
        return encode_data(self.output.recipe, self.protocol, values)


def encode_text(protocol: int, message: str, source: str = "plc_runtime", level: int = 2) -> bytes:
    """A text message from the controller (``M``): why a connection is about to be closed.

    v2: length-prefixed message and source and a warning level (2 = error); v1: the text only.
    """
    m, s = message.encode("ascii", "replace")[:255], source.encode("ascii", "replace")[:255]
    if protocol >= 2:
        return frame(TEXT_MESSAGE, U8.pack(len(m)) + m + U8.pack(len(s)) + s + U8.pack(level))
    return frame(TEXT_MESSAGE, m)


def encode_data(recipe: Recipe, protocol: int, values: Sequence[Any]) -> bytes:
    """One output data package: v2 carries the output recipe id (always 1), v1 does not."""
    body = recipe.pack(values)
    if protocol >= 2:
        return HEADER.pack(len(body) + 4, DATA_PACKAGE) + b"\x01" + body
    return HEADER.pack(len(body) + 3, DATA_PACKAGE) + body
