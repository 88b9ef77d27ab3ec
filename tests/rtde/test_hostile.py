"""Every malformed input of docs/rtde.md's reaction table, over a real socket, with a bystander.

Each case runs against a live in-process server while a well-behaved client streams and owns
an input: the hostile connection gets the documented reaction (ignored and logged, or closed)
and the bystander's stream, recipes and inputs never change.
"""

from __future__ import annotations

import asyncio
import math
import struct
from dataclasses import dataclass

import pytest

from plc_runtime.rtde import codec
from plc_runtime.rtde.client import RtdeClient
from tests.rtde.support import RawClient, ServeFactory

SLIDER = b"speed_slider_mask,speed_slider_fraction"


def frame(kind: str, payload: bytes = b"") -> bytes:
    return codec.frame(ord(kind), payload)


def outputs(names: bytes, frequency_hz: float = 125.0) -> bytes:
    return frame("O", struct.pack(">d", frequency_hz) + names)


def slider(fraction: float, recipe_id: int = 1) -> bytes:
    return frame("U", struct.pack(">BId", recipe_id, 1, fraction))


@dataclass(frozen=True)
class Case:
    data: bytes
    kind: str  # the Notice kind counted, or "closed"
    reply: tuple[str, bytes] | None = None  # (type, payload) of the expected reply
    slider_after: float | None = None  # the slider the hostile connection leaves (it starts at 1.0)


CASES = {
    "size field below 3": Case(b"\x00\x02V", "closed"),
    "unknown package type": Case(frame("X", b"abc"), "unknown_type"),
    "V with a truncated payload": Case(frame("V", b"\x02"), "version_refused", ("V", b"\x00")),
    "V with an unsupported version": Case(frame("V", b"\x00\x03"), "version_refused", ("V", b"\x00")),
    "O without a frequency": Case(frame("O", b"\x40\x5f"), "no_frequency", ("O", b"\x00")),
    "U with a truncated payload": Case(frame("U", b"\x01\x00\x00\x00\x01\x3f"), "wrong_length"),
    "U one byte too long": Case(frame("U", struct.pack(">BId", 1, 1, 0.5) + b"\x00"), "wrong_length"),
    "U with an unknown recipe id": Case(slider(0.5, recipe_id=9), "unknown_recipe"),
    "U with no payload": Case(frame("U"), "empty_data"),
    "slider NaN": Case(slider(math.nan), "input_refused", slider_after=1.0),
    "slider inf": Case(slider(math.inf), "input_refused", slider_after=1.0),
    "slider above 1": Case(slider(1.5), "input_refused", slider_after=1.0),
    "slider below 0": Case(slider(-0.5), "input_refused", slider_after=0.0),
    "non-ASCII names": Case(
        outputs("tïmestamp,\u20ac".encode() + b"\xff"), "not_found", ("O", b"\x00NOT_FOUND,NOT_FOUND")
    ),
    "3 kB of valid names": Case(
        outputs(b"timestamp," * 300), "long_name_list", ("O", b"\x01" + b",".join([b"DOUBLE"] * 300))
    ),
    "3 kB of unknown names": Case(
        outputs(b"nope," * 600), "not_found", ("O", b"\x00" + b",".join([b"NOT_FOUND"] * 600))
    ),
    "10 kB of valid names": Case(outputs(b"timestamp," * 1000), "names_over_limit", ("O", b"\x00")),
    "65 kB of input names": Case(
        codec.frame(codec.SETUP_INPUTS, b",".join([b"input_int_register_30"] * 3000)[:65000]),
        "names_over_limit",
        ("I", b"\x00"),
    ),
    "O with an empty name list": Case(outputs(b","), "no_names", ("O", b"\x00")),
    "a list whose reply cannot be framed": Case(outputs(b"a," * 30000), "names_over_limit"),
    "I naming an input another connection owns": Case(
        frame("I", SLIDER), "in_use", ("I", b"\x00IN_USE,IN_USE")
    ),
    "text message": Case(frame("M", b"\x02hi\x03src\x03"), "text_message"),
}


@pytest.mark.parametrize("name", CASES)
async def test_malformed_input_gets_its_documented_reaction_and_spares_the_others(
    serve: ServeFactory, name: str
) -> None:
    case = CASES[name]
    server = await serve(base_rate_hz=125.0, controller_version=(3, 15, 0, 0))
    bystander = RtdeClient("127.0.0.1", server.port)
    await bystander.connect()
    await bystander.negotiate()
    await bystander.setup_outputs(["timestamp", "target_speed_fraction"], 125.0)
    owned = await bystander.setup_inputs(["input_int_register_30", "input_double_register_30"])
    await bystander.send(owned, [7, 0.5])
    await bystander.start()
    await bystander.receive()
    hostile = await RawClient.open(server)
    await hostile.request(codec.REQUEST_PROTOCOL_VERSION, b"\x00\x02")
    if name != "I naming an input another connection owns":
        assert (await hostile.request(codec.SETUP_INPUTS, SLIDER))[0] == 1
    else:
        await bystander.send(await bystander.setup_inputs(SLIDER.decode().split(",")), [0, 1.0])
    counted = server.notice_counts[case.kind]

    await hostile.send(case.data)
    if case.kind == "closed":
        assert await hostile.closed_by_server(2.0)
    else:
        if case.reply is not None:
            kind, payload = case.reply
            assert await hostile.package(ord(kind)) == payload
        assert await hostile.request(codec.PAUSE) == b"\x01"  # still served, in order
    assert server.notice_counts[case.kind] == counted + 1
    if case.slider_after is not None:
        assert server.controller.inputs.speed_slider == case.slider_after
    # the bystander: still streaming, its inputs and recipes as they were
    stamps = [(await bystander.receive())["timestamp"] for _ in range(5)]
    assert stamps == sorted(stamps) and len(set(stamps)) == 5
    assert server.controller.inputs.int_registers[30] == 7
    assert server.ownership.owner("input_int_register_30") == 1
    await bystander.send(owned, [8, 0.25])
    await asyncio.sleep(0.02)
    assert server.controller.inputs.double_registers[30] == 0.25
    assert bystander.connected
    hostile.close()
    await bystander.close()


async def test_a_size_field_claiming_more_than_arrives_holds_only_that_connection(
    serve: ServeFactory,
) -> None:
    server = await serve()
    bystander = RtdeClient("127.0.0.1", server.port)
    await bystander.connect()
    await bystander.negotiate()
    await bystander.setup_outputs(["timestamp"], 500.0)
    await bystander.start()
    hostile = await RawClient.open(server)
    assert (await hostile.request(codec.SETUP_INPUTS, SLIDER))[0] == 1
    await hostile.send(b"\x03\xe8U" + b"\x01" * 10)  # claims 1000 bytes, sends 13
    await hostile.send(frame("P"))  # swallowed as part of the claimed payload
    with pytest.raises(TimeoutError):
        await hostile.package(codec.PAUSE, timeout_s=0.3)
    for _ in range(50):
        await bystander.receive()  # unaffected meanwhile
    session = next(c.session for c in server.connections if c.session and c.session.connection_id == 2)
    assert session.framer.pending == 16
    await hostile.send(b"\x00" * (1000 - 16))  # the claimed package completes: a U of the wrong length
    await hostile.send(frame("P"))
    assert await hostile.package(codec.PAUSE) == b"\x01"
    assert server.notice_counts["wrong_length"] == 1
    hostile.close()
    await bystander.close()
