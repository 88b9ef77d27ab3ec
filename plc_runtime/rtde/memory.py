"""The in-memory RTDE link: a client session joined to a server session with no socket
(as pymodbus's NullModem): every package is encoded and decoded exactly as on TCP.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from plc_runtime.config.cell import CellConfig
from plc_runtime.rtde import codec
from plc_runtime.rtde.controller import ControllerState, CycleView, Getter


class LinkError(Exception):
    """The in-memory session refused something the robot client asked for (a bug, not a condition)."""


class InMemoryLink:
    """One RTDE connection without a socket: client requests -> server session -> replies -> client."""

    def __init__(self, cfg: CellConfig, controller: ControllerState, connection_id: int = 1):
        self.controller = controller
        self.server = codec.ServerSession(
            connection_id, cfg.rtde.controller_version, cfg.rtde.base_rate_hz, codec.InputOwnership()
        )
        self.client = codec.ClientSession()
        self.notices: list[str] = []
        self._getters: list[Getter] = []

    def request(self, data: bytes) -> list[codec.ClientEvent]:
        """Send client bytes to the server; apply what it yields; return the client's events."""
        reply, events = self.server.receive_data(data)
        for event in events:
            if isinstance(event, codec.InputsWritten):
                self.notices += self.controller.apply(event.names, event.values)
            elif isinstance(event, codec.Notice):
                self.notices.append(event.message)
            elif isinstance(event, codec.CloseConnection):
                raise LinkError(event.reason)
        return self.client.receive_data(reply) if reply else []

    def _expect(self, data: bytes, kind: type[Any]) -> Any:
        for event in self.request(data):
            if isinstance(event, kind):
                return event
        raise LinkError(f"no {kind.__name__} for the request")

    def setup(self, outputs: Sequence[str], frequency_hz: float, inputs: Sequence[str]) -> int:
        """Protocol 2, one output recipe, one input recipe, start; returns the input recipe id."""
        client = self.client
        if not self._expect(client.request_protocol_version(2), codec.ProtocolVersionReply).accepted:
            raise LinkError("protocol version 2 refused")
        if not self._expect(client.setup_outputs(outputs, frequency_hz), codec.SetupReply).valid:
            raise LinkError(f"output recipe refused: {self.notices[-1:]}")
        reply = self._expect(client.setup_inputs(inputs), codec.SetupReply)
        if not reply.valid:
            raise LinkError(f"input recipe refused: {self.notices[-1:]}")
        assert self.server.output is not None
        self._getters = self.controller.getters(self.server.output.recipe.names)
        return int(reply.recipe_id)

    def start(self) -> None:
        if not self._expect(self.client.start(), codec.StartReply).accepted:
            raise LinkError("start refused")

    def data_package(self, view: CycleView) -> dict[str, Any]:
        """The server encodes one data package from ``view``; the client decodes it."""
        package = self.server.data_package([get(view) for get in self._getters])
        for event in self.client.receive_data(package):
            if isinstance(event, codec.DataReceived):
                return dict(zip(self.client.output_names, event.values, strict=True))
        raise LinkError("the data package did not decode")
