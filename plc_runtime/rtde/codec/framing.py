"""RTDE framing: package types, constants, the header, ``frame`` and the incremental ``Framer``.
"""

from __future__ import annotations

import struct

HEADER = struct.Struct(">HB")


MAX_PACKAGE = 65535


NAME_LIST_LIMIT = 2048  # the guide's limit; longer lists are processed but noted
# Longer name lists are refused before they are parsed: twice the guide's limit leaves room for
# a client that relies on a controller's tolerance, and bounds a setup's work to a few hundred
# names (a 65 kB list of 6 500 names cost the loop, and the scan, milliseconds per package).
MAX_NAME_LIST_BYTES = 2 * NAME_LIST_LIMIT


MAX_INPUT_RECIPES = 255  # recipe ids are a uint8; 0 means "refused"


MIN_FREQUENCY_HZ = 1.0  # the guide: "the frequency must be between 1 and 125 Hz" (CB3)


REQUEST_PROTOCOL_VERSION = ord("V")


GET_URCONTROL_VERSION = ord("v")


TEXT_MESSAGE = ord("M")


DATA_PACKAGE = ord("U")


SETUP_OUTPUTS = ord("O")


SETUP_INPUTS = ord("I")


START = ord("S")


PAUSE = ord("P")


PACKAGE_TYPES = frozenset(
    {
        REQUEST_PROTOCOL_VERSION,
        GET_URCONTROL_VERSION,
        TEXT_MESSAGE,
        DATA_PACKAGE,
        SETUP_OUTPUTS,
        SETUP_INPUTS,
        START,
        PAUSE,
    }
)


SUPPORTED_PROTOCOLS = (1, 2)


NOT_FOUND = "NOT_FOUND"


IN_USE = "IN_USE"


U8 = struct.Struct(">B")


U16 = struct.Struct(">H")


F64 = struct.Struct(">d")


VERSION = struct.Struct(">IIII")


class FramingError(Exception):
    """The byte stream cannot be framed any more (size field < 3): the connection must close."""


def frame(package_type: int, payload: bytes = b"") -> bytes:
    size = len(payload) + 3
    if size > MAX_PACKAGE:
        raise ValueError(f"RTDE package of {size} bytes exceeds {MAX_PACKAGE}")
    return HEADER.pack(size, package_type) + payload


class Framer:
    """Reassembles packages from arbitrary chunks of a TCP stream.

    Holds at most one incomplete package (<= 65535 bytes) between calls.
    """

    def __init__(self) -> None:
        self._buffer = bytearray()

    @property
    def pending(self) -> int:
        """Bytes received that do not yet make a whole package."""
        return len(self._buffer)

    def feed(self, data: bytes) -> list[tuple[int, bytes]]:
        """Append ``data``; return every complete (type, payload). Raises FramingError."""
        buffer = self._buffer
        buffer += data
        packages: list[tuple[int, bytes]] = []
        offset = 0
        end = len(buffer)
        unpack_from = HEADER.unpack_from
        while end - offset >= 3:
            size, package_type = unpack_from(buffer, offset)
            if size < 3:
                del buffer[:]
                raise FramingError(f"package size field {size} < 3")
            if end - offset < size:
                break
            packages.append((package_type, bytes(buffer[offset + 3 : offset + size])))
            offset += size
        if offset:
            del buffer[:offset]
        return packages
