"""The sans-IO RTDE codec: byte-exact packages, round trips, split and partial packets."""

from __future__ import annotations

import struct

import pytest
from hypothesis import given
from hypothesis import strategies as st

from plc_runtime.rtde import codec, variables
from plc_runtime.rtde.codec.client import ClientSession
from plc_runtime.rtde.codec.recipes import Recipe
from plc_runtime.rtde.codec.server import InputOwnership, ServerSession

IO_RECIPE_4 = ("input_int_register_23", "speed_slider_mask", "speed_slider_fraction")


def server(
    connection_id: int = 1, ownership: InputOwnership | None = None, version=(5, 15, 0, 0)
) -> ServerSession:
    return ServerSession(connection_id, version, 500.0, ownership or InputOwnership())


def test_set_speed_slider_half_is_byte_exact() -> None:
    """rtde.md 10.2: setSpeedSlider(0.5) = 00 14 55 04 00000016 00000001 3FE0000000000000."""
    client = ClientSession(protocol=2)
    client.input_recipes[4] = Recipe.of(IO_RECIPE_4, ("INT32", "UINT32", "DOUBLE"))
    data = client.send_inputs(4, [22, 1, 0.5])
    assert data == bytes.fromhex("0014550400000016000000013FE0000000000000")


def test_request_protocol_version_2_is_byte_exact() -> None:
    assert ClientSession().request_protocol_version(2) == bytes.fromhex("00055600 02".replace(" ", ""))


def test_server_answers_v_and_version_exactly() -> None:
    session = server(version=(3, 15, 8, 106339))
    reply, events = session.receive_data(bytes.fromhex("0005560002") + bytes.fromhex("000376"))
    assert reply[:4] == bytes.fromhex("00045601")
    assert reply[4:] == bytes.fromhex("0013") + b"v" + struct.pack(">IIII", 3, 15, 8, 106339)
    assert events == []
    assert session.protocol == 2


def test_setup_outputs_with_trailing_comma_gets_one_type_per_name() -> None:
    session = server()
    session.receive_data(bytes.fromhex("0005560002"))
    payload = struct.pack(">d", 500.0) + b"timestamp,actual_q,speed_scaling,"
    reply, _ = session.receive_data(codec.frame(codec.SETUP_OUTPUTS, payload))
    assert reply == codec.frame(codec.SETUP_OUTPUTS, b"\x01DOUBLE,VECTOR6D,DOUBLE")
    assert session.output is not None and session.output.divider == 1


def test_unknown_output_name_is_not_found_and_start_refused() -> None:
    session = server()
    session.receive_data(bytes.fromhex("0005560002"))
    reply, events = session.receive_data(
        codec.frame(codec.SETUP_OUTPUTS, struct.pack(">d", 125.0) + b"timestamp,no_such_thing")
    )
    assert reply == codec.frame(codec.SETUP_OUTPUTS, b"\x00DOUBLE,NOT_FOUND")
    reply, _ = session.receive_data(codec.frame(codec.START))
    assert reply == codec.frame(codec.START, b"\x00")
    assert any(isinstance(e, codec.Notice) for e in events)


def test_input_ids_are_sequential_and_a_failed_recipe_uses_up_its_number() -> None:
    session = server()
    replies = []
    for names in (b"speed_slider_mask", b"not_an_input", b"input_int_register_30,"):
        reply, _ = session.receive_data(codec.frame(codec.SETUP_INPUTS, names))
        replies.append(reply)
    assert replies[0] == codec.frame(codec.SETUP_INPUTS, b"\x01UINT32")
    assert replies[1] == codec.frame(codec.SETUP_INPUTS, b"\x00NOT_FOUND")
    assert replies[2] == codec.frame(codec.SETUP_INPUTS, b"\x03INT32")
    assert sorted(session.input_recipes) == [1, 3]


def test_second_connection_gets_in_use_until_the_first_closes() -> None:
    ownership = InputOwnership()
    first, second = server(1, ownership), server(2, ownership)
    first.receive_data(codec.frame(codec.SETUP_INPUTS, b"speed_slider_mask,speed_slider_fraction"))
    reply, _ = second.receive_data(codec.frame(codec.SETUP_INPUTS, b"speed_slider_fraction"))
    assert reply == codec.frame(codec.SETUP_INPUTS, b"\x00IN_USE")
    first.close()
    reply, _ = second.receive_data(codec.frame(codec.SETUP_INPUTS, b"speed_slider_fraction"))
    assert reply == codec.frame(codec.SETUP_INPUTS, b"\x02DOUBLE")


def test_input_data_is_accepted_without_outputs_or_start() -> None:
    session = server()
    session.receive_data(codec.frame(codec.SETUP_INPUTS, ",".join(IO_RECIPE_4).encode()))
    _, events = session.receive_data(bytes.fromhex("0014550100000016000000013FE0000000000000"))
    assert events == [codec.InputsWritten(1, IO_RECIPE_4, (22, 1, 0.5))]


def test_pause_is_always_answered() -> None:
    reply, _ = server().receive_data(codec.frame(codec.PAUSE))
    assert reply == codec.frame(codec.PAUSE, b"\x01")


def test_size_field_below_three_closes_the_connection() -> None:
    _, events = server().receive_data(bytes.fromhex("000256"))
    assert isinstance(events[-1], codec.CloseConnection)


@pytest.mark.parametrize("cut", [1, 2, 3, 5, 11, 19])
def test_a_package_split_anywhere_is_reassembled(cut: int) -> None:
    data = bytes.fromhex("0014550100000016000000013FE0000000000000")
    framer = codec.Framer()
    assert framer.feed(data[:cut]) == []
    assert framer.feed(data[cut:]) == [(ord("U"), data[3:])]
    assert framer.pending == 0


def test_many_packages_in_one_chunk_come_out_in_order() -> None:
    data = b"".join(codec.frame(codec.PAUSE) for _ in range(5)) + codec.frame(codec.START)[:2]
    framer = codec.Framer()
    assert [t for t, _ in framer.feed(data)] == [codec.PAUSE] * 5
    assert framer.pending == 2


def test_client_and_server_sessions_run_the_whole_handshake_in_memory() -> None:
    srv, cli = server(version=(5, 23, 0, 0)), ClientSession()
    names = ("timestamp", "speed_scaling", "safety_mode", "actual_q", "output_bit_register_64")
    events: list[codec.ClientEvent] = []
    for request in (
        cli.request_protocol_version(2),
        cli.get_controller_version(),
        None,
        cli.start(),
    ):
        if request is None:
            request = cli.setup_outputs(names, 500.0)
        reply, _ = srv.receive_data(request)
        events += cli.receive_data(reply)
    assert events[0] == codec.ProtocolVersionReply(True)
    assert events[1] == codec.ControllerVersionReply(5, 23, 0, 0)
    assert isinstance(events[2], codec.SetupReply) and events[2].valid
    assert events[3] == codec.StartReply(True)
    values = (42.5, 0.5, 2, (0.1, 0.2, 0.3, 0.4, 0.5, 0.6), True)
    received = cli.receive_data(srv.data_package(values))
    assert received == [codec.DataReceived(1, values)]


def _value_strategy(type_name: str) -> st.SearchStrategy[object]:
    finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
    scalars: dict[str, st.SearchStrategy[object]] = {
        "BOOL": st.booleans(),
        "UINT8": st.integers(0, 255),
        "UINT32": st.integers(0, 2**32 - 1),
        "UINT64": st.integers(0, 2**64 - 1),
        "INT32": st.integers(-(2**31), 2**31 - 1),
        "DOUBLE": finite,
    }
    if type_name in scalars:
        return scalars[type_name]
    n = variables.TYPE_LENGTHS[type_name]
    element = (
        st.integers(-(2**31), 2**31 - 1)
        if type_name == "VECTOR6INT32"
        else (st.integers(0, 2**32 - 1) if type_name == "VECTOR6UINT32" else finite)
    )
    return st.tuples(*[element] * n)


@st.composite
def recipes_with_values(draw: st.DrawFn) -> tuple[Recipe, tuple[object, ...]]:
    types = draw(st.lists(st.sampled_from(sorted(variables.TYPE_FORMATS)), min_size=1, max_size=20))
    values = tuple(draw(_value_strategy(t)) for t in types)
    return Recipe.of([f"v{i}" for i in range(len(types))], types), values


@given(recipes_with_values())
def test_any_recipe_round_trips(recipe_and_values: tuple[Recipe, tuple[object, ...]]) -> None:
    recipe, values = recipe_and_values
    assert recipe.unpack(recipe.pack(values)) == values


@given(st.lists(st.binary(max_size=40), max_size=30))
def test_framer_gives_the_same_packages_however_the_stream_is_cut(chunks: list[bytes]) -> None:
    packages = [codec.frame(ord("M"), chunk) for chunk in chunks]
    stream = b"".join(packages)
    whole = codec.Framer().feed(stream)
    framer = codec.Framer()
    pieces: list[tuple[int, bytes]] = []
    for i in range(0, len(stream), 7):
        pieces += framer.feed(stream[i : i + 7])
    assert pieces == whole == [(ord("M"), chunk) for chunk in chunks]


@pytest.mark.parametrize(
    ("frequency_hz", "base_rate_hz", "divider"),
    [
        (125.0, 125.0, 1),
        (100.0, 125.0, 1),  # floor(125 / 100): the actual rate 125 Hz is >= the one asked for
        (50.0, 125.0, 2),  # 62.5 Hz
        (10.0, 125.0, 12),
        (10.0, 500.0, 50),
        (1000.0, 500.0, 1),  # above the base rate: the base rate
        (0.0, 500.0, 1),
        (-3.0, 500.0, 1),
        (float("nan"), 500.0, 1),
        (float("inf"), 500.0, 1),
        (0.5, 125.0, 125),  # below the guide's 1 Hz: 1 Hz
        (5e-324, 500.0, 500),
    ],
)
def test_output_divider_follows_the_controller_rule(
    frequency_hz: float, base_rate_hz: float, divider: int
) -> None:
    assert codec.output_divider(frequency_hz, base_rate_hz) == divider


def test_protocol_1_has_no_frequency_and_no_recipe_id_in_outputs() -> None:
    session = server()
    reply, _ = session.receive_data(codec.frame(codec.SETUP_OUTPUTS, b"timestamp,speed_scaling"))
    assert reply == codec.frame(codec.SETUP_OUTPUTS, b"DOUBLE,DOUBLE")
    assert session.output is not None and session.output.divider == 1
    assert session.data_package([42.0, 1.0]) == codec.frame(
        codec.DATA_PACKAGE, struct.pack(">dd", 42.0, 1.0)
    )
    client = ClientSession()
    client.setup_outputs(["timestamp", "speed_scaling"])
    client.receive_data(reply)
    assert client.receive_data(session.data_package([42.0, 1.0])) == [codec.DataReceived(1, (42.0, 1.0))]


def test_input_data_carries_its_recipe_id_in_protocol_1_too() -> None:
    session = server()
    session.receive_data(codec.frame(codec.SETUP_INPUTS, b"input_int_register_30"))
    _, events = session.receive_data(codec.frame(codec.DATA_PACKAGE, struct.pack(">Bi", 1, -5)))
    assert events == [codec.InputsWritten(1, ("input_int_register_30",), (-5,))]


def test_a_refused_output_recipe_replaces_the_old_one_and_stops_the_stream() -> None:
    session = server()
    session.receive_data(bytes.fromhex("0005560002"))
    session.receive_data(codec.frame(codec.SETUP_OUTPUTS, struct.pack(">d", 500.0) + b"timestamp"))
    _, events = session.receive_data(codec.frame(codec.START))
    assert events == [codec.StreamingChanged(True)]
    _, events = session.receive_data(
        codec.frame(codec.SETUP_OUTPUTS, struct.pack(">d", 500.0) + b"nope")
    )
    assert codec.StreamingChanged(False) in events
    assert session.output is None and not session.started
    reply, _ = session.receive_data(codec.frame(codec.START))
    assert reply == codec.frame(codec.START, b"\x00")


def test_a_valid_output_recipe_while_started_switches_the_layout() -> None:
    session = server()
    session.receive_data(bytes.fromhex("0005560002"))
    session.receive_data(codec.frame(codec.SETUP_OUTPUTS, struct.pack(">d", 500.0) + b"timestamp"))
    session.receive_data(codec.frame(codec.START))
    session.receive_data(codec.frame(codec.SETUP_OUTPUTS, struct.pack(">d", 250.0) + b"safety_mode"))
    assert session.started and session.output is not None
    assert session.output.recipe.names == ("safety_mode",) and session.output.divider == 2


def test_after_255_input_recipes_the_ids_are_refused_but_never_reused() -> None:
    session = server()
    ids = []
    for _ in range(257):
        reply, _ = session.receive_data(codec.frame(codec.SETUP_INPUTS, b"input_int_register_30"))
        ids.append(reply[3])
    assert ids[:255] == list(range(1, 256)) and ids[255:] == [0, 0]


def test_the_same_connection_may_put_one_input_in_many_recipes() -> None:
    session = server()
    for _ in range(16):  # ur_rtde IO puts its command register into all 16 recipes
        session.receive_data(codec.frame(codec.SETUP_INPUTS, b"input_int_register_23,"))
    assert sorted(session.input_recipes) == list(range(1, 17))


def test_equal_recipes_are_one_object_so_connections_share_their_package() -> None:
    first = Recipe.of(("timestamp", "actual_q"), ("DOUBLE", "VECTOR6D"))
    assert Recipe.of(["timestamp", "actual_q"], ["DOUBLE", "VECTOR6D"]) is first


def test_the_client_decodes_only_the_newest_of_several_buffered_data_packages() -> None:
    srv, cli = server(), ClientSession()
    cli.setup_outputs(["timestamp"])
    reply, _ = srv.receive_data(codec.frame(codec.SETUP_OUTPUTS, b"timestamp"))
    cli.receive_data(reply)
    stream = b"".join(srv.data_package([float(t)]) for t in range(5))
    assert cli.receive_data(stream) == [codec.DataReceived(1, (4.0,))]
    assert cli.skipped_packages == 4


@given(recipes_with_values())
def test_compiled_pack_equals_a_per_field_struct_pack(
    recipe_and_values: tuple[Recipe, tuple[object, ...]],
) -> None:
    recipe, values = recipe_and_values
    expected = b"".join(
        struct.pack(">" + variables.TYPE_FORMATS[t], *(v if isinstance(v, tuple) else (v,)))
        for t, v in zip(recipe.types, values, strict=True)
    )
    assert recipe.pack(values) == expected
