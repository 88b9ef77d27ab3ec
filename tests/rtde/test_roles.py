"""Roles over real sockets: the robot registers and Reset are role-bound, the stop is shared and latched.

Servers here grant roles by token only (``NO_ROLES``), as the shipped cells do on 127.0.0.1.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

import pytest

from plc_runtime.config.cell import RolesConfig
from plc_runtime.rtde import codec, registers, roles
from plc_runtime.rtde.client import InputsInUse, RtdeClient, RtdeError
from plc_runtime.rtde.server import RtdeServer
from tests.rtde.support import NO_ROLES, RawClient, ServeFactory, until


class Refusals:
    def __init__(self, server: RtdeServer) -> None:
        self.seen: list[tuple[str, str, tuple[str, ...]]] = []
        server.on_refusal = lambda peer, lacked, names: self.seen.append((peer, lacked, names))


async def client(server: RtdeServer, role: roles.Role | None = None, token: str | None = None) -> RtdeClient:
    claim = None
    if role is not None:
        claim = roles.claim_message(role, token if token is not None else server.grants.tokens[role])
    rtde = RtdeClient("127.0.0.1", server.port, role_claim=claim)
    await rtde.connect()
    await rtde.negotiate()
    return rtde


async def test_an_observer_is_refused_the_robot_registers_as_a_ur_refuses(serve: ServeFactory) -> None:
    server = await serve(roles=NO_ROLES)
    refusals = Refusals(server)
    observer = await client(server)
    try:
        with pytest.raises(InputsInUse, match="input_double_register_24=IN_USE"):
            await observer.setup_inputs([registers.IN_Q[0], "input_int_register_30"])
        # the connection is kept and its next recipe (a free register) works, with the next id
        assert await observer.setup_inputs(["input_int_register_30"]) == 2
        assert observer.connected
        assert [(lacked, names) for _, lacked, names in refusals.seen] == [("robot", (registers.IN_Q[0],))]
        assert refusals.seen[0][0].startswith("127.0.0.1:")
    finally:
        await observer.close()


async def test_the_robot_token_grants_the_robot_registers_and_a_wrong_one_is_journaled(
    serve: ServeFactory,
) -> None:
    server = await serve(roles=NO_ROLES)
    refusals = Refusals(server)
    robot = await client(server, "robot")
    forger = await client(server, "robot", token="0" * 32)
    try:
        recipe = await robot.setup_inputs([*registers.IN_Q, registers.IN_HEARTBEAT])
        await robot.send(recipe, [0.5] * 6 + [7])
        await until(lambda: server.controller.scan_inputs.heartbeat == 7, what="heartbeat applied")
        with pytest.raises(InputsInUse):
            await forger.setup_inputs([registers.IN_HEARTBEAT])
        lacked = [(lack, names) for _, lack, names in refusals.seen]
        assert ("robot", ("token",)) in lacked and ("robot", (registers.IN_HEARTBEAT,)) in lacked
    finally:
        await robot.close()
        await forger.close()


async def test_reset_needs_the_operator_role(serve: ServeFactory) -> None:
    server = await serve(roles=NO_ROLES)
    refusals = Refusals(server)
    observer = await client(server)
    operator = await client(server, "operator")
    robot = await client(server, "robot")
    try:
        with pytest.raises(InputsInUse):
            await observer.setup_inputs([registers.IN_RESET])
        with pytest.raises(InputsInUse):
            await robot.setup_inputs([registers.IN_RESET])  # the robot role is not the operator's
        recipe = await operator.setup_inputs([registers.IN_RESET])
        await operator.send(recipe, [True])
        await until(lambda: server.controller.scan_inputs.reset_edges == 1, what="reset edge")
        assert [lacked for _, lacked, _ in refusals.seen] == ["operator", "operator"]
    finally:
        for c in (observer, operator, robot):
            await c.close()


async def test_holding_bits_64_and_65_blocks_nobody(serve: ServeFactory) -> None:
    server = await serve(roles=NO_ROLES)
    hoarder = await client(server, "operator")
    operator = await client(server, "operator")
    observer = await client(server)
    try:
        await hoarder.setup_inputs([registers.IN_RESET, registers.IN_STOP_REQUEST])
        await operator.setup_inputs([registers.IN_RESET, registers.IN_STOP_REQUEST])
        await observer.setup_inputs([registers.IN_STOP_REQUEST])
    finally:
        for c in (hoarder, operator, observer):
            await c.close()


async def test_anyone_requests_a_stop_and_only_the_operator_or_a_reset_releases_it(
    serve: ServeFactory,
) -> None:
    server = await serve(roles=NO_ROLES)
    first, second = await client(server), await client(server)
    operator = await client(server, "operator")
    try:
        ids = [await c.setup_inputs([registers.IN_STOP_REQUEST]) for c in (first, second, operator)]
        reset = await operator.setup_inputs([registers.IN_RESET])
        inputs = server.controller
        await first.send(ids[0], [True])
        await until(lambda: inputs.scan_inputs.stop_request, what="stop requested")
        await second.send(ids[1], [False])  # an observer cannot withdraw it
        await first.send(ids[0], [False])  # nor can the one who asked
        await second.send(ids[1], [False])
        # each FALSE is refused with a notice: once all three are handled, the stop still holds
        await until(lambda: server.notice_counts["input_refused"] >= 3, what="the three FALSE handled")
        assert inputs.scan_inputs.stop_request
        await operator.send(ids[2], [False])
        await until(lambda: not inputs.scan_inputs.stop_request, what="released by the operator")
        await second.send(ids[1], [True])
        await until(lambda: inputs.scan_inputs.stop_request, what="requested again")
        await operator.send(reset, [True])
        await until(lambda: not inputs.scan_inputs.stop_request, what="released by a Reset edge")
    finally:
        for c in (first, second, operator):
            await c.close()


async def test_an_address_allow_list_grants_a_role_without_a_token(serve: ServeFactory) -> None:
    server = await serve(roles=RolesConfig(robot=("127.0.0.1/32",)))
    robot = await client(server)
    try:
        await robot.setup_inputs(list(registers.IN_Q))
        with pytest.raises(RtdeError):
            await robot.setup_inputs([registers.IN_RESET])
    finally:
        await robot.close()


def test_the_token_file_is_private_and_found_by_host_and_port(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("XDG_RUNTIME_DIR", str(tmp_path))
    path = roles.default_token_path("127.0.0.5", 30004)
    assert path == tmp_path / "plc-runtime" / "127.0.0.5-30004" / "tokens"
    grants = roles.RoleGrants((), ())
    roles.write_tokens(path, grants.tokens)
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    assert stat.S_IMODE(path.parent.stat().st_mode) == 0o700
    assert roles.read_token(path, "robot") == grants.tokens["robot"]
    assert roles.read_token(path, "operator") == grants.tokens["operator"]
    assert roles.read_token(path, "observer") is None
    assert grants.by_token("operator", grants.tokens["operator"]) == "operator"
    assert grants.by_token("operator", grants.tokens["robot"]) is None
    monkeypatch.delenv("XDG_RUNTIME_DIR")
    fallback = roles.default_token_path("127.0.0.5", 30004)
    assert fallback.parent.parent.name == f"plc-runtime-{os.getuid()}"


def test_a_token_directory_that_is_a_symlink_is_refused(tmp_path: Path) -> None:
    (tmp_path / "elsewhere").mkdir()
    (tmp_path / "plc").symlink_to(tmp_path / "elsewhere")
    with pytest.raises(roles.TokenError, match="not a directory"):
        roles.write_tokens(tmp_path / "plc" / "tokens", {"robot": "x"})


def test_a_claim_is_a_text_message_standard_clients_never_send() -> None:
    message = roles.claim_message("robot", "ab" * 16)
    assert roles.parse_claim(message) == ("robot", "ab" * 16)
    assert roles.parse_claim("hello from ur_rtde") is None
    assert codec.IN_USE == "IN_USE"


async def test_a_claim_counts_for_the_setup_in_the_same_read(serve: ServeFactory) -> None:
    """Claim and setup arrive in one segment (as from a fast client): the setup sees the role."""
    server = await serve(roles=NO_ROLES)
    raw = await RawClient.open(server)
    try:
        session = codec.ClientSession()
        claim = roles.claim_message("robot", server.grants.tokens["robot"])
        await raw.send(
            codec.frame(codec.REQUEST_PROTOCOL_VERSION, b"\x00\x02")
            + session.text_message(claim)
            + codec.frame(codec.SETUP_INPUTS, registers.IN_HEARTBEAT.encode())
        )
        reply = await raw.package(codec.SETUP_INPUTS)
        assert reply[0] == 1 and reply[1:] == b"INT32"
    finally:
        raw.close()
