"""The asyncio RtdeClient against an in-process server: v1 and v2, latest data, reconnect, errors."""

from __future__ import annotations

import asyncio

import pytest

from plc_runtime.rtde.client import RtdeClient, RtdeError
from plc_runtime.rtde.codec import server as session
from tests.rtde.support import ServeFactory


async def connected(server: object) -> RtdeClient:
    client = RtdeClient("127.0.0.1", server.port, timeout_s=1.0)  # type: ignore[attr-defined]
    await client.connect()
    return client


async def test_receive_returns_the_newest_package_and_waits_when_none_is_newer(serve: ServeFactory) -> None:
    server = await serve(base_rate_hz=125.0)
    client = await connected(server)
    assert await client.negotiate() == 2
    assert await client.controller_version() == (5, 15, 0, 0)
    await client.setup_outputs(["timestamp", "control_step"], 125.0)
    await client.start()
    first = await client.receive()
    await asyncio.sleep(0.1)  # several packages arrive meanwhile: receive() gives the newest only
    newest = await client.receive()
    assert newest["control_step"] - first["control_step"] >= 10
    assert newest == client.latest_values()
    following = await client.receive()
    assert following["control_step"] > newest["control_step"]
    await client.close()


async def test_negotiate_falls_back_to_protocol_1_when_2_is_refused(
    serve: ServeFactory, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(session, "SUPPORTED_PROTOCOLS", (1,))  # a controller that only speaks v1
    server = await serve()
    client = await connected(server)
    assert await client.negotiate() == 1
    await client.setup_outputs(["timestamp", "speed_scaling"])
    await client.start()
    assert (await client.receive())["speed_scaling"] == 1.0
    with pytest.raises(RtdeError, match="protocol version 2 refused"):
        await client.negotiate(2, fallback=False)
    await client.close()


async def test_refusals_name_the_variables_and_the_rule(serve: ServeFactory) -> None:
    server = await serve()
    client = await connected(server)
    await client.negotiate()
    with pytest.raises(RtdeError, match="nope=NOT_FOUND"):
        await client.setup_outputs(["timestamp", "nope"])
    with pytest.raises(RtdeError, match="start refused"):
        await client.start()
    with pytest.raises(RtdeError, match="nope=NOT_FOUND"):
        await client.setup_inputs(["nope"])
    recipe = await client.setup_inputs(["input_int_register_30"])
    assert recipe == 2
    with pytest.raises(RtdeError, match="has 1 variables, got 2 values"):
        await client.send(recipe, [1, 2])
    with pytest.raises(RtdeError, match="input_int_register_30"):
        await client.send(recipe, [2**40])
    await client.close()


async def test_reconnect_restores_protocol_recipes_ids_and_stream(serve: ServeFactory) -> None:
    server = await serve()
    client = await connected(server)
    await client.negotiate()
    await client.setup_outputs(["timestamp", "input_int_register_31"], 100.0)
    first = await client.setup_inputs(["input_int_register_30"])
    second = await client.setup_inputs(["input_int_register_31"])
    await client.start()
    await client.receive()
    await client.reconnect()
    assert client.session.input_recipes.keys() == {first, second}
    await client.send(second, [41])
    async with asyncio.timeout(2.0):
        while (await client.receive())["input_int_register_31"] != 41:
            pass
    assert server.ownership.owner("input_int_register_30") == client_connection_id(server)
    await client.close()


async def test_a_failed_reconnect_attempt_keeps_the_plan_for_the_next(serve: ServeFactory) -> None:
    server = await serve()
    client = await connected(server)
    await client.negotiate()
    await client.setup_outputs(["timestamp", "input_int_register_31"], 100.0)
    recipe = await client.setup_inputs(["input_int_register_31"])
    await client.start()
    await client.receive()
    port = server.port
    await server.close()

    # A controller that is going away: its socket still completes the handshake, then closes.
    async def hang_up(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        writer.close()

    dying = await asyncio.start_server(hang_up, "127.0.0.1", port)
    with pytest.raises(RtdeError):
        await client.reconnect()
    dying.close()
    await dying.wait_closed()

    await serve(port=port)
    await client.reconnect()
    assert set(client.session.input_recipes) == {recipe}
    await client.send(recipe, [43])
    async with asyncio.timeout(2.0):
        while (await client.receive())["input_int_register_31"] != 43:
            pass
    await client.close()


def client_connection_id(server: object) -> int:
    (connection,) = server.connections  # type: ignore[attr-defined]
    return int(connection.session.connection_id)


async def test_a_server_that_goes_away_fails_requests_at_once_with_the_reason(serve: ServeFactory) -> None:
    server = await serve()
    client = await connected(server)
    await client.negotiate()
    await server.close()
    async with asyncio.timeout(0.5):  # not the 1 s request timeout: the close is noticed
        with pytest.raises(RtdeError, match="closed by the server"):
            await client.controller_version()
    with pytest.raises(RtdeError, match="not connected"):
        await client.controller_version()
    await client.close()


async def test_connect_to_nothing_names_the_address() -> None:
    client = RtdeClient("127.0.0.1", 9, timeout_s=0.5)
    with pytest.raises(RtdeError, match=r"cannot connect to 127\.0\.0\.1:9"):
        await client.connect()
