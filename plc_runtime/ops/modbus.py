"""Modbus TCP (pymodbus), read-only: the map of ``modbus_map.py`` computed from the last published images
at each request (docs/registers.md).

Function codes 2 (discrete inputs), 3 (holding registers: the PSS 4000-style block at 970) and
4 (input registers) answer; every write is refused with ILLEGAL_FUNCTION and counted.
"""

from __future__ import annotations

from pymodbus.constants import ExcCodes
from pymodbus.server import ModbusTcpServer
from pymodbus.simulator import DataType, SimData, SimDevice

from plc_runtime.ops.modbus_map import (
    DISCRETE_INPUTS,
    INPUT_REGISTERS,
    PSS_BASE,
    PSS_COUNT,
    PSS_REGISTERS,
    View,
    register_values,
)
from plc_runtime.ops.published import Published

_IR_COUNT = PSS_BASE + PSS_COUNT  # input registers 0.. and the PSS block mirrored at 970..977
_DI_WORDS = (len(DISCRETE_INPUTS) + 15) // 16


class ModbusServer:
    """A Modbus TCP server on the daemon's loop; ``writes_refused`` counts refused write requests."""

    def __init__(self, published: Published, host: str, port: int, rate_hz: float = 20.0):
        self.published = published
        self.host = host
        self.port = port
        self.requests = 0
        self.writes_refused = 0
        device = SimDevice(
            0,
            simdata=(
                [SimData(0, count=1, datatype=DataType.BITS, readonly=True)],  # no coils
                [SimData(0, count=_DI_WORDS, datatype=DataType.BITS, readonly=True)],
                [SimData(PSS_BASE, count=PSS_COUNT, datatype=DataType.REGISTERS, readonly=True)],
                [SimData(0, count=_IR_COUNT, datatype=DataType.REGISTERS, readonly=True)],
            ),
            action=self._action,
        )
        self._server = ModbusTcpServer(device, address=(host, port))

    async def _action(
        self,
        function_code: int,
        start_address: int,
        address: int,
        count: int,
        registers: list[int],
        set_values: list[int] | list[bool] | None,
    ) -> ExcCodes | None:
        self.requests += 1
        if set_values is not None or function_code not in (2, 3, 4):
            self.writes_refused += 1
            return ExcCodes.ILLEGAL_FUNCTION
        out, inp = self.published.output(), self.published.input()
        if out is None or inp is None:
            return ExcCodes.DEVICE_BUSY
        view = View(out, inp, self.published)
        if function_code == 2:
            bits = register_values(DISCRETE_INPUTS, view)
            for word in range(min(_DI_WORDS, len(registers))):
                registers[word] = sum(bits.get(word * 16 + i, 0) << i for i in range(16))
        elif function_code == 3:
            for address_, value in register_values(PSS_REGISTERS, view).items():
                registers[address_ - PSS_BASE] = value
        else:
            values = register_values(INPUT_REGISTERS, view)
            values.update(register_values(PSS_REGISTERS, view))
            for address_, value in values.items():
                registers[address_] = value
        return None

    async def start(self) -> None:
        try:
            await self._server.serve_forever(background=True)
        except RuntimeError as exc:  # pymodbus says only that it could not listen
            raise OSError(f"{exc} (is {self.host}:{self.port} in use?)") from None
        transport = self._server.transport
        if self.port == 0 and transport is not None:
            self.port = transport.sockets[0].getsockname()[1]  # type: ignore[attr-defined]

    async def close(self) -> None:
        await self._server.shutdown()  # type: ignore[no-untyped-call]
