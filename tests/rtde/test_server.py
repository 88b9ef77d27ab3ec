"""The asyncio server over real loopback sockets: streaming, pacing, limits, backpressure.

The server runs in the test's own loop (no ur_rtde object lives in this process).
"""

from __future__ import annotations

import asyncio
import itertools
import socket
import struct
import time

import pytest

from plc_runtime.config.cell import RtdeConfig
from plc_runtime.image import SafetyMode
from plc_runtime.rtde import codec, registers
from plc_runtime.rtde.client import RtdeClient, RtdeError
from plc_runtime.rtde.controller import RobotSample, RtdeInputs
from tests.rtde.support import ImageSource, RawClient, ServeFactory, image

BIG_RECIPE = ",".join(
    ["timestamp", "actual_q", "actual_qd", "target_q", "actual_TCP_pose", "joint_temperatures"] * 4
)


async def client_for(
    server: object, names: list[str], frequency_hz: float = 500.0, version: int = 2
) -> RtdeClient:
    client = RtdeClient("127.0.0.1", server.port)  # type: ignore[attr-defined]
    await client.connect()
    await client.negotiate(version)
    await client.setup_outputs(names, frequency_hz)
    await client.start()
    return client


async def stamps_for(client: RtdeClient, duration_s: float) -> list[float]:
    stamps: list[float] = []
    end = time.monotonic() + duration_s
    while time.monotonic() < end:
        stamps.append((await client.receive())["timestamp"])
    return stamps


async def test_stream_follows_the_divider_rule_with_uptime_above_40_s(serve: ServeFactory) -> None:
    server = await serve()
    client = await client_for(
        server, ["timestamp", "control_step"], frequency_hz=100.0
    )  # 500 / 100: every 5th
    stamps = await stamps_for(client, 0.3)
    await client.close()
    assert stamps[0] > 40.0
    steps = [round((b - a) / 0.002) for a, b in itertools.pairwise(stamps)]
    assert steps and all(step % 5 == 0 and step > 0 for step in steps)  # never a burst, never off-divider


async def test_a_protocol_1_client_gets_data_without_a_recipe_id(serve: ServeFactory) -> None:
    server = await serve()
    client = await client_for(server, ["timestamp", "speed_scaling", "safety_mode"], version=1)
    values = await client.receive()
    assert client.protocol_version == 1
    assert values["speed_scaling"] == 1.0 and values["safety_mode"] == 1 and values["timestamp"] > 40.0
    await client.close()


async def test_connections_with_one_recipe_share_one_package_and_one_snapshot_per_cycle(
    serve: ServeFactory,
) -> None:
    images = ImageSource()
    server = await serve(images)
    names = ["timestamp", "speed_scaling", "output_double_register_36", "control_step"]
    clients = [await client_for(server, names) for _ in range(3)]
    other = await client_for(server, ["timestamp", "actual_q"])
    await asyncio.gather(*(c.receive() for c in [*clients, other]))
    calls, cycle = images.calls, server.cycle
    await asyncio.sleep(0.2)
    # one image per cycle, however many connections and fields
    assert images.calls - calls <= server.cycle - cycle
    values = [c.latest_values() for c in clients]
    assert all(v is not None and v["speed_scaling"] == v["output_double_register_36"] for v in values)
    for client in [*clients, other]:
        await client.close()


async def test_pause_stops_the_stream_and_start_resumes_it(serve: ServeFactory) -> None:
    server = await serve()
    client = await client_for(server, ["timestamp"])
    await client.receive()
    await client.pause()
    assert not server.streaming
    received = client.packages_received
    await asyncio.sleep(0.05)
    assert client.packages_received - received <= 1  # at most one already on the wire
    await client.start()
    await client.receive()
    await client.close()


async def test_scan_paced_cycle_falls_back_to_a_safe_stream_when_the_scan_stalls(serve: ServeFactory) -> None:
    images = ImageSource()
    server = await serve(images, paced_by_scan=True)
    faults: list[tuple[str, str]] = []
    server.on_fault = lambda kind, phase: faults.append((kind, phase))
    client = await client_for(server, ["timestamp", "speed_scaling", "safety_mode", "output_bit_register_64"])
    t_s = 0.0

    async def scan(duration_s: float) -> None:
        nonlocal t_s
        end = time.monotonic() + duration_s
        while time.monotonic() < end:
            t_s += 0.002
            images.current = image(t_s)
            server.notify_scan(images.current)
            await asyncio.sleep(0.002)

    await scan(0.2)
    live = await client.receive()
    assert live["speed_scaling"] == 1.0 and live["safety_mode"] == SafetyMode.NORMAL
    assert live["timestamp"] == pytest.approx(42.0 + t_s, abs=0.05)  # timestamp = 42 s + scan time
    # the scan stops: within a few stall periods the stream goes on, forced safe
    async with asyncio.timeout(2.0):
        while True:
            stalled = await client.receive()
            if stalled["safety_mode"] == SafetyMode.PROTECTIVE_STOP:
                break
    assert stalled["speed_scaling"] == 0.0 and stalled["output_bit_register_64"] is True
    assert server.stalled_cycles > 0
    # journaled once per stall, however long (a loaded machine may add short stalls before it)
    assert faults[-1] == ("scan_stalled", "start")
    before = await client.receive()
    assert (await client.receive())["timestamp"] > before["timestamp"]  # still streaming at the base rate
    scan_task = asyncio.create_task(scan(0.3))
    async with asyncio.timeout(2.0):
        while (await client.receive())["safety_mode"] != SafetyMode.NORMAL:
            pass
    await scan_task
    assert faults[-1] == ("scan_stalled", "end")
    assert faults == [("scan_stalled", phase) for _ in range(len(faults) // 2) for phase in ("start", "end")]
    await client.close()


async def test_the_robot_mirror_drives_the_pose_and_its_failure_streams_a_stop(serve: ServeFactory) -> None:
    pose = (0.1, -0.2, 0.3, 0.0, 3.14, 0.0)
    failing = False

    def mirror(inputs: RtdeInputs) -> RobotSample:
        if failing:
            raise ValueError("no kinematics")
        return RobotSample(q=inputs.q_rad, tcp_pose=pose, running=True)

    server = await serve(robot_mirror=mirror)
    client = await client_for(server, ["actual_q", "actual_TCP_pose", "runtime_state", "safety_mode"])
    writer = await client_for(server, ["timestamp"])
    recipe = await writer.setup_inputs(list(registers.IN_Q))
    await writer.send(recipe, [0.5, -1.0, 1.0, 0.0, 0.0, 0.25])
    async with asyncio.timeout(2.0):
        while (values := await client.receive())["actual_q"][0] != 0.5:
            pass
    assert values["actual_TCP_pose"] == pose and values["runtime_state"] == 2
    failing = True
    async with asyncio.timeout(2.0):
        while (values := await client.receive())["safety_mode"] != SafetyMode.PROTECTIVE_STOP:
            pass
    assert values["actual_q"] == (0.5, -1.0, 1.0, 0.0, 0.0, 0.25)  # the last pose known
    assert server.mirror_errors > 0 and len(server.connections) == 2
    await client.close()
    await writer.close()


async def test_a_client_that_sets_up_nothing_is_closed_after_the_idle_timeout(serve: ServeFactory) -> None:
    server = await serve(idle_timeout_s=0.3)
    silent = await RawClient.open(server)
    trickle = await RawClient.open(server)
    version_only = await RawClient.open(server)
    await version_only.request(codec.REQUEST_PROTOCOL_VERSION, b"\x00\x02")
    started = time.monotonic()
    for byte in codec.frame(codec.SETUP_INPUTS, b"speed_slider_mask")[:6]:
        await trickle.send(bytes([byte]))  # one byte at a time, never a whole package
        await asyncio.sleep(0.04)
    assert len(server.connections) == 3 and not server.streaming  # waiting costs no cycle work
    results = await asyncio.gather(*(c.closed_by_server(2.0) for c in (silent, trickle, version_only)))
    assert results == [True, True, True]
    assert time.monotonic() - started < 1.5
    assert server.dropped["no recipe set up within rtde.idle_timeout_s=0.3 s"] == 3


async def test_a_client_with_a_recipe_is_not_closed_by_the_idle_timeout(serve: ServeFactory) -> None:
    server = await serve(idle_timeout_s=0.2)
    raw = await RawClient.open(server)
    assert (await raw.request(codec.SETUP_INPUTS, b"input_int_register_30"))[0] == 1
    assert not await raw.closed_by_server(0.5)
    raw.close()


async def test_connections_beyond_the_limit_are_refused_and_the_others_go_on(serve: ServeFactory) -> None:
    server = await serve(max_connections=2)
    first = await client_for(server, ["timestamp"])
    second = await RawClient.open(server)
    await second.request(codec.PAUSE)
    third = await RawClient.open(server)
    assert await third.closed_by_server(2.0)
    assert server.refused["rtde.max_connections=2"] == 1
    await first.receive()
    second.close()
    await asyncio.sleep(0.05)
    fourth = await RawClient.open(server)  # a freed slot can be used again
    assert await fourth.request(codec.PAUSE) == b"\x01"
    fourth.close()
    await first.close()


async def test_clients_outside_the_allow_list_are_refused(serve: ServeFactory) -> None:
    defaults = RtdeConfig()
    assert defaults.host == "127.0.0.1" and defaults.allowed_clients == ("127.0.0.0/8", "::1/128")
    server = await serve(host="127.0.0.1", allowed_clients=("127.0.0.77/32",))
    outsider = await RawClient.open(server)
    assert await outsider.closed_by_server(2.0)
    assert server.refused["address"] == 1
    insider = await RawClient.open(server, local_host="127.0.0.77")
    assert await insider.request(codec.PAUSE) == b"\x01"
    insider.close()


async def test_a_client_that_stops_reading_is_closed_while_the_others_keep_their_rate(
    serve: ServeFactory,
) -> None:
    server = await serve(send_buffer_s=0.5)
    good = await client_for(server, ["timestamp"])
    stuck_socket = socket.create_connection(("127.0.0.1", server.port))
    stuck_socket.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    stuck_socket.sendall(codec.frame(codec.REQUEST_PROTOCOL_VERSION, b"\x00\x02"))
    stuck_socket.sendall(
        codec.frame(codec.SETUP_OUTPUTS, struct.pack(">d", 500.0) + BIG_RECIPE.encode())
    )
    stuck_socket.sendall(codec.frame(codec.START))
    # it never reads again: about 0.5 s of its data (1.2 MB/s) queues, then it is closed
    started = time.monotonic()
    longest_gap_s, last = 0.0, time.monotonic()
    while not any(reason.startswith("not reading") for reason in server.dropped):
        await good.receive()
        now = time.monotonic()
        longest_gap_s, last = max(longest_gap_s, now - last), now
        assert now - started < 10.0, "the stuck client was never closed"
    assert longest_gap_s < 0.25
    assert len(server.connections) == 1 and good.connected
    stamps = await stamps_for(good, 0.2)
    assert len(stamps) > 20  # still streaming at (about) its rate
    stuck_socket.close()
    await good.close()


async def test_input_ownership_is_per_connection_and_released_on_reset(serve: ServeFactory) -> None:
    server = await serve()
    owner = await RawClient.open(server)
    assert (await owner.request(codec.SETUP_INPUTS, b"speed_slider_mask,speed_slider_fraction"))[0] == 1
    other = RtdeClient("127.0.0.1", server.port)
    await other.connect()
    with pytest.raises(RtdeError, match="speed_slider_mask=IN_USE"):
        await other.setup_inputs(["speed_slider_mask", "speed_slider_fraction"])
    assert await other.setup_inputs(["input_int_register_30"]) == 2  # the refused recipe used up 1
    owner.writer.get_extra_info("socket").setsockopt(
        socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0)
    )
    owner.close()  # an RST, as ur_rtde Receive closes: a normal close for ownership
    async with asyncio.timeout(2.0):
        while server.ownership.owner("speed_slider_mask") is not None:
            await asyncio.sleep(0.01)
    assert await other.setup_inputs(["speed_slider_mask", "speed_slider_fraction"]) == 3
    await other.close()


async def test_server_close_sends_fin_to_every_client(serve: ServeFactory) -> None:
    server = await serve()
    client = await client_for(server, ["timestamp"])
    raw = await RawClient.open(server)
    await server.close()
    assert await raw.closed_by_server(2.0)
    with pytest.raises(RtdeError, match="closed by the server"):
        while True:
            await client.receive(1.0)
    await client.close()
