"""A seeded mutator over real captured sessions: 10^4 packages through the server's codec.

The sessions are captured from real clients talking to a real server over loopback (our
``RtdeClient`` with the robot client's and the operator's recipes), plus the ur_rtde-like
session of ``test_fuzz.py``. Each is mutated (bytes flipped, inserted, deleted, packages
duplicated, dropped, swapped, size fields changed) and fed in random chunks to a fresh
``ServerSession``: no exception escapes, and every package the codec decodes re-encodes to the
same bytes (frames, and input data packages through their recipe). 10^6: benchmarks/rtde_fuzz.py.
"""

from __future__ import annotations

import asyncio
import random

import pytest

from plc_runtime.rtde import codec, registers, variables
from plc_runtime.rtde.client import RtdeClient
from plc_runtime.rtde.codec.server import InputOwnership, ServerSession
from plc_runtime.rtde.server import _Connection
from tests.conftest import free_loopback_host
from tests.rtde.fuzzing import fuzz_streams, split_packages
from tests.rtde.support import ServeFactory
from tests.rtde.test_fuzz import ur_rtde_like_session

PACKAGES = 10_000


async def capture(serve: ServeFactory, monkeypatch: pytest.MonkeyPatch) -> list[bytes]:
    """Client-to-server bytes of real sessions, one stream per connection."""
    streams: dict[int, bytearray] = {}
    original = _Connection.data_received

    def recording(self: _Connection, data: bytes) -> None:
        streams.setdefault(id(self), bytearray()).extend(data)
        original(self, data)

    monkeypatch.setattr(_Connection, "data_received", recording)
    host = free_loopback_host()
    server = await serve(host=host, port=30004, base_rate_hz=125.0)
    robot = RtdeClient(host, 30004)
    await robot.connect()
    await robot.negotiate()
    await robot.setup_outputs(
        ["timestamp", "speed_scaling", registers.OUT_STOP, registers.OUT_SAFE_FRACTION], 125.0
    )
    recipe = await robot.setup_inputs([*registers.IN_Q, *registers.IN_QD, registers.IN_HEARTBEAT])
    await robot.start()
    for beat in range(20):
        await robot.receive(1.0)
        await robot.send(recipe, [0.1 * beat] * 12 + [beat])
    await robot.close()
    operator = RtdeClient(host, 30004)
    await operator.connect()
    await operator.negotiate()
    bits = await operator.setup_inputs([registers.IN_RESET, registers.IN_STOP_REQUEST])
    for level in (False, True, False):
        await operator.send(bits, [level, not level])
    await operator.close()
    await asyncio.sleep(0.05)
    assert server.packages_sent > 0
    return [bytes(s) for s in streams.values() if s] + [ur_rtde_like_session()]


async def test_mutated_captured_sessions_never_raise_and_round_trip(
    serve: ServeFactory, monkeypatch: pytest.MonkeyPatch
) -> None:
    sessions = await capture(serve, monkeypatch)
    assert len(sessions) >= 2
    rng = random.Random(20261218)
    fed = 0
    for stream, chunks in fuzz_streams(sessions, rng):
        session = ServerSession(1, (5, 15, 0, 0), 500.0, InputOwnership())
        for chunk in chunks:
            session.receive_data(chunk)  # raises on a bug: the test fails with it
        fed += session.packages_received
        check_round_trip(stream)
        if fed >= PACKAGES:
            break
    assert fed >= PACKAGES


def check_round_trip(stream: bytes) -> None:
    """Every package the codec's framer decodes from ``stream`` re-encodes to its own bytes (and
    matches an independent framing), and so does every input data package that decodes with
    the recipe its session set up."""
    by_hand = split_packages(stream)
    try:
        packages = codec.Framer().feed(b"".join(by_hand))
    except codec.FramingError as exc:  # by_hand holds only whole, well-sized packages
        raise AssertionError(f"the framer refused packages framed by hand: {exc}") from None
    assert [codec.frame(kind, payload) for kind, payload in packages] == by_hand
    recipes: dict[int, codec.Recipe] = {}
    next_id = 1
    for kind, payload in packages:
        if kind == codec.SETUP_INPUTS:
            names = codec.parse_names(payload)
            types = [variables.input_type(n) for n in names]
            if names and len(payload) <= codec.MAX_NAME_LIST_BYTES and all(types):
                recipes[next_id] = codec.Recipe.of(names, [t for t in types if t is not None])
            next_id += 1
        elif kind == codec.DATA_PACKAGE and payload and payload[0] in recipes:
            recipe = recipes[payload[0]]
            if len(payload) - 1 == recipe.size and recipe.bad_bool(payload, 1) is None:
                assert recipe.pack(recipe.unpack(payload, 1)) == payload[1:]
