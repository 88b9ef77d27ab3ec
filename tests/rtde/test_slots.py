"""Slots nobody can hoard: observers have their cap, the robot and the operator always get in,
and an idle observer is evicted for a newcomer only when the observer slots are full."""

from __future__ import annotations

import asyncio

from plc_runtime.rtde import codec, registers, roles
from plc_runtime.rtde.client import RtdeClient, RtdeError
from plc_runtime.rtde.server import RtdeServer
from tests.rtde.support import NO_ROLES, RawClient, ServeFactory, until


async def hoarder(server: RtdeServer, register: int) -> RawClient:
    """What the attack did: one input recipe on a free register, then silence."""
    raw = await RawClient.open(server)
    await raw.request(codec.REQUEST_PROTOCOL_VERSION, b"\x00\x02")
    reply = await raw.request(codec.SETUP_INPUTS, f"input_int_register_{register}".encode())
    assert reply[0] == 1
    return raw


async def with_role(server: RtdeServer, role: roles.Role, names: list[str]) -> RtdeClient:
    client = RtdeClient(
        "127.0.0.1", server.port, role_claim=roles.claim_message(role, server.grants.tokens[role])
    )
    await client.connect()
    await client.negotiate()
    await client.setup_inputs(names)
    return client


async def test_hoarders_filling_the_observer_slots_leave_the_robot_and_the_operator_a_way_in(
    serve: ServeFactory,
) -> None:
    server = await serve(roles=NO_ROLES, max_connections=4, reserved_slots=2, idle_timeout_s=30.0)
    hoarders = [await hoarder(server, 30 + i) for i in range(2)]
    robot = await with_role(server, "robot", [registers.IN_HEARTBEAT])
    operator = await with_role(server, "operator", [registers.IN_RESET])
    try:
        assert len(server.connections) == 4 and not any(c.probation for c in server.connections)
        # a third observer finds every slot taken and nobody idle long enough: refused
        late = await RawClient.open(server)
        assert await late.closed_by_server(2.0)
        for h in hoarders:
            assert not await h.closed_by_server(0.05)
    finally:
        for c in (robot, operator):
            await c.close()
        for h in hoarders:
            h.close()


async def test_an_observer_without_a_token_in_a_reserved_slot_is_closed_with_a_message(
    serve: ServeFactory,
) -> None:
    server = await serve(roles=NO_ROLES, max_connections=3, reserved_slots=2, idle_timeout_s=30.0)
    first = await hoarder(server, 30)
    intruder = await RawClient.open(server)
    try:
        await until(lambda: any(c.probation for c in server.connections), what="on probation")
        await intruder.send(codec.frame(codec.REQUEST_PROTOCOL_VERSION, b"\x00\x02"))
        await intruder.send(codec.frame(codec.SETUP_INPUTS, b"input_int_register_31"))
        message = await intruder.package(codec.TEXT_MESSAGE)
        assert b"observer slots full" in message
        assert await intruder.closed_by_server(2.0)
        assert server.dropped["observer slots full"] == 1
    finally:
        first.close()


async def test_an_idle_observer_is_evicted_only_under_pressure(serve: ServeFactory) -> None:
    server = await serve(roles=NO_ROLES, max_connections=3, reserved_slots=2, idle_timeout_s=0.3)
    idle = await hoarder(server, 30)
    # no pressure: long past the idle timeout it stays connected, as on a UR
    await asyncio.sleep(0.6)
    assert not await idle.closed_by_server(0.05)
    newcomer = await RawClient.open(server)
    try:
        message = await idle.package(codec.TEXT_MESSAGE)
        assert b"evicted: idle" in message
        assert await idle.closed_by_server(2.0)
        assert server.evicted == 1
        reply = await newcomer.request(codec.SETUP_INPUTS, b"input_int_register_31")
        assert reply[0] == 1  # the newcomer is an ordinary observer now
    finally:
        newcomer.close()


async def test_a_streaming_or_talking_observer_is_not_idle(serve: ServeFactory) -> None:
    server = await serve(roles=NO_ROLES, max_connections=3, reserved_slots=2, idle_timeout_s=0.3)
    streaming = RtdeClient("127.0.0.1", server.port)
    await streaming.connect()
    await streaming.negotiate()
    await streaming.setup_outputs(["timestamp"], 10.0)
    await streaming.start()
    await asyncio.sleep(0.5)
    newcomer = await RawClient.open(server)
    try:
        await until(lambda: any(c.probation for c in server.connections), what="newcomer on probation")
        assert server.evicted == 0
        await streaming.receive(1.0)
    finally:
        newcomer.close()
        await streaming.close()


async def test_a_trickle_of_partial_packages_does_not_count_as_activity(serve: ServeFactory) -> None:
    server = await serve(roles=NO_ROLES, max_connections=3, reserved_slots=2, idle_timeout_s=0.3)
    trickler = await hoarder(server, 30)
    for byte in codec.frame(codec.SETUP_INPUTS, b"input_int_register_31")[:5]:
        await trickler.send(bytes([byte]))  # never a whole package
        await asyncio.sleep(0.1)
    newcomer = await RawClient.open(server)
    try:
        assert await trickler.closed_by_server(2.0)
        assert server.evicted == 1
    finally:
        newcomer.close()


async def test_the_robot_gets_a_reserved_slot_even_when_it_arrives_last(serve: ServeFactory) -> None:
    server = await serve(roles=NO_ROLES, max_connections=3, reserved_slots=2, idle_timeout_s=30.0)
    observer = await hoarder(server, 30)
    squatter = await RawClient.open(server)  # on probation in a reserved slot
    other = await RawClient.open(server)  # takes the other reserved slot, also on probation
    await until(lambda: len(server.connections) == 3, what="three connected")
    robot = await with_role(server, "robot", [registers.IN_HEARTBEAT])  # evicts the oldest on probation
    try:
        assert await squatter.closed_by_server(2.0)
        assert robot.connected
        with_roles = [c for c in server.connections if c.roles]
        assert len(with_roles) == 1
    finally:
        await robot.close()
        for c in (observer, other):
            c.close()


async def test_a_robot_client_without_the_token_is_an_observer(serve: ServeFactory) -> None:
    server = await serve(roles=NO_ROLES)
    client = RtdeClient("127.0.0.1", server.port)
    await client.connect()
    await client.negotiate()
    try:
        try:
            await client.setup_inputs([registers.IN_HEARTBEAT])
        except RtdeError as exc:
            assert "IN_USE" in str(exc)
        else:
            raise AssertionError("an observer got the robot registers")
    finally:
        await client.close()
