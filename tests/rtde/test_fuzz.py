"""Hypothesis fuzzing of the sans-IO ServerSession: random and mutated byte streams.

Whatever arrives, in whatever chunks: ``receive_data`` never raises, every request gets at
most one reply of its own type, the session's state stays consistent, and another session
sharing the input ownership is never changed by it.
"""

from __future__ import annotations

import itertools
import struct

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, initialize, invariant, rule

from plc_runtime.rtde import codec, variables
from plc_runtime.rtde.codec.server import InputOwnership, ServerSession

REQUESTS = frozenset(b"VvOISP")
WRITABLE = sorted(n for n, v in variables.catalogue().items() if v.writable)
READABLE = sorted(n for n, v in variables.catalogue().items() if v.readable)
UR_RTDE_IO = [
    b"input_int_register_23",
    b"input_int_register_23,standard_digital_output_mask,standard_digital_output",
    b"input_int_register_23,speed_slider_mask,speed_slider_fraction",
]


def ur_rtde_like_session() -> bytes:
    """What ur_rtde Receive and IO send, in one stream: the seed the mutations start from."""
    names = b",".join(n.encode() for n in READABLE[:40]) + b","
    stream = [
        codec.frame(ord("V"), b"\x00\x02"),
        codec.frame(ord("v")),
        codec.frame(ord("O"), struct.pack(">d", 500.0) + names),
        codec.frame(ord("S")),
        *(codec.frame(ord("I"), names + b",") for names in UR_RTDE_IO),
        codec.frame(ord("U"), struct.pack(">Bi", 1, 22)),
        codec.frame(ord("U"), struct.pack(">BiIdd", 3, 22, 1, 0.5, 0.0)[:-8]),
        codec.frame(ord("U"), struct.pack(">BiBB", 2, 13, 4, 4)),
        codec.frame(ord("P")),
    ]
    return b"".join(stream)


SEED = ur_rtde_like_session()


@st.composite
def mutated(draw: st.DrawFn) -> bytes:
    data = bytearray(SEED)
    for _ in range(draw(st.integers(1, 8))):
        if not data:
            break
        at = draw(st.integers(0, len(data) - 1))
        action = draw(st.sampled_from(["flip", "delete", "insert", "truncate", "duplicate"]))
        if action == "flip":
            data[at] = draw(st.integers(0, 255))
        elif action == "delete":
            del data[at : at + draw(st.integers(1, 16))]
        elif action == "insert":
            data[at:at] = draw(st.binary(min_size=1, max_size=16))
        elif action == "truncate":
            del data[at:]
        else:
            data[at:at] = data[at : at + draw(st.integers(1, 64))]
    return bytes(data)


@st.composite
def packages(draw: st.DrawFn) -> bytes:
    """Well-framed packages of any type with payloads that are half plausible, half junk."""
    kind = draw(st.sampled_from([*b"VvMUOISP", 0, 255]))
    names = draw(st.lists(st.sampled_from([*WRITABLE[:20], *READABLE[:20], "junk", ""]), max_size=6))
    plausible = ",".join(names).encode()
    if kind == ord("O"):
        plausible = struct.pack(">d", draw(st.floats())) + plausible
    elif kind == ord("U"):
        plausible = bytes([draw(st.integers(0, 4))]) + draw(st.binary(max_size=30))
    elif kind == ord("V"):
        plausible = struct.pack(">H", draw(st.integers(0, 4)))
    payload = draw(st.one_of(st.just(plausible), st.binary(max_size=40)))
    return codec.frame(kind, payload)


def chunked(data: bytes, cuts: list[int]) -> list[bytes]:
    points = sorted({c % (len(data) + 1) for c in cuts} | {0, len(data)})
    return [data[a:b] for a, b in itertools.pairwise(points)]


def check_consistent(session: ServerSession) -> None:
    assert session.protocol in codec.SUPPORTED_PROTOCOLS
    assert 1 <= session.next_input_id <= codec.MAX_INPUT_RECIPES + 1
    assert all(1 <= rid < session.next_input_id for rid in session.input_recipes)
    assert not session.started or session.output is not None
    if session.output is not None:
        assert 1 <= session.output.divider <= session.base_rate_hz
        assert session.output.recipe.size + 4 <= codec.MAX_PACKAGE
    owned = session.ownership.owned_by(session.connection_id)
    for recipe in session.input_recipes.values():
        assert set(recipe.names) <= owned
    assert session.framer.pending < codec.MAX_PACKAGE


def feed(session: ServerSession, chunks: list[bytes]) -> tuple[list[tuple[int, bytes]], bool]:
    """Feed chunks until a close; return the replies framed and whether the session closed."""
    replies = codec.Framer()
    answered: list[tuple[int, bytes]] = []
    for chunk in chunks:
        reply, events = session.receive_data(chunk)
        answered += replies.feed(reply)
        assert replies.pending == 0  # replies are whole packages
        check_consistent(session)
        if any(isinstance(e, codec.CloseConnection) for e in events):
            assert isinstance(events[-1], codec.CloseConnection)
            return answered, True
    return answered, False


def bystander(ownership: InputOwnership) -> ServerSession:
    other = ServerSession(2, (5, 15, 0, 0), 500.0, ownership)
    other.receive_data(codec.frame(ord("I"), b"input_int_register_30,speed_slider_mask"))
    return other


def run_stream(data: bytes, cuts: list[int]) -> None:
    ownership = InputOwnership()
    other = bystander(ownership)
    before = (dict(other.input_recipes), ownership.owned_by(2))
    session = ServerSession(1, (5, 15, 0, 0), 500.0, ownership)
    answered, closed = feed(session, chunked(data, cuts))
    requests = (
        [t for t, _ in codec.Framer().feed(data[: len(data) - session.framer.pending])]
        if not closed
        else []
    )
    assert all(kind in REQUESTS for kind, _ in answered)
    if not closed:
        assert [k for k in requests if k in REQUESTS] == [k for k, _ in answered]  # one reply each, in order
    assert (dict(other.input_recipes), ownership.owned_by(2)) == before


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=600), st.lists(st.integers(0, 600), max_size=8))
def test_random_bytes_never_raise_and_leave_a_consistent_session(data: bytes, cuts: list[int]) -> None:
    run_stream(data, cuts)


@settings(max_examples=300, deadline=None)
@given(st.lists(packages(), max_size=25), st.lists(st.integers(0, 2000), max_size=8))
def test_random_packages_get_one_reply_each_and_never_raise(stream: list[bytes], cuts: list[int]) -> None:
    run_stream(b"".join(stream), cuts)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mutated(), st.lists(st.integers(0, 4000), max_size=8))
def test_mutated_client_sessions_never_raise_and_spare_the_other_session(
    data: bytes, cuts: list[int]
) -> None:
    run_stream(data, cuts)


class OwnershipMachine(RuleBasedStateMachine):
    """Three connections claiming, using and dropping inputs: IN_USE is exact, nothing leaks."""

    @initialize()
    def start(self) -> None:
        self.ownership = InputOwnership()
        self.next_id = 3
        self.sessions = [ServerSession(i, (3, 15, 0, 0), 125.0, self.ownership) for i in range(3)]

    @rule(
        index=st.integers(0, 2),
        names=st.lists(st.sampled_from([*WRITABLE[:12], "nope"]), min_size=1, max_size=4),
    )
    def set_up_inputs(self, index: int, names: list[str]) -> None:
        if self.sessions[index].framer.pending:  # junk left half a package: this request would be its tail
            self.reconnect(index)
        session = self.sessions[index]
        others = {
            n: s.connection_id
            for s in self.sessions
            if s is not session
            for n in self.ownership.owned_by(s.connection_id)
        }
        reply, _ = session.receive_data(codec.frame(ord("I"), ",".join(names).encode()))
        ((_kind, payload),) = codec.Framer().feed(reply)
        types = payload[1:].decode().split(",")
        for name, type_name in zip(names, types, strict=True):
            if name == "nope":
                assert type_name == codec.NOT_FOUND
            elif name in others:
                assert type_name == codec.IN_USE
            else:
                assert type_name == variables.input_type(name)
        assert (payload[0] != 0) == (codec.NOT_FOUND not in types and codec.IN_USE not in types)

    @rule(index=st.integers(0, 2), data=st.binary(max_size=50))
    def send_junk(self, index: int, data: bytes) -> None:
        _, events = self.sessions[index].receive_data(data)
        if any(isinstance(e, codec.CloseConnection) for e in events):
            self.reconnect(index)

    @rule(index=st.integers(0, 2))
    def reconnect(self, index: int) -> None:
        self.sessions[index].close()
        self.sessions[index] = ServerSession(self.next_id, (3, 15, 0, 0), 125.0, self.ownership)
        self.next_id += 1

    @invariant()
    def every_owned_input_belongs_to_a_live_recipe(self) -> None:
        live = {s.connection_id: s for s in self.sessions}
        for session in self.sessions:
            check_consistent(session)
        for name in WRITABLE[:12]:
            owner = self.ownership.owner(name)
            if owner is not None:
                assert owner in live
                assert any(name in r.names for r in live[owner].input_recipes.values())


TestOwnership = OwnershipMachine.TestCase
TestOwnership.settings = settings(max_examples=60, stateful_step_count=30, deadline=None)
