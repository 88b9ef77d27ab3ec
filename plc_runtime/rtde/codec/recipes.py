"""RTDE recipes: one precompiled struct (and one compiled flatten/regroup) per list of types.
"""

from __future__ import annotations

import functools
import operator
import struct
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from plc_runtime.rtde import variables


def _compile_pack(codec: struct.Struct, lengths: Sequence[int]) -> Callable[[Sequence[Any]], bytes]:
    """One function that packs recipe values with a single C call: ``pack(v[0], *v[1], ...)``.

    Generated from integer indices only (as ``collections.namedtuple`` does), so the flatten
    of vector values costs no Python loop on the hot path.
    """
    arguments = ", ".join(f"*values[{i}]" if n else f"values[{i}]" for i, n in enumerate(lengths))
    namespace: dict[str, Any] = {"_pack": codec.pack}
    exec(f"def pack_values(values):\n    return _pack({arguments})\n", namespace)
    function: Callable[[Sequence[Any]], bytes] = namespace["pack_values"]
    return function


def _compile_regroup(lengths: Sequence[int]) -> Callable[[tuple[Any, ...]], tuple[Any, ...]]:
    """Flat struct values -> one value per variable (vectors as tuples), in C via itemgetter."""
    if not any(lengths):
        return lambda flat: flat
    keys: list[int | slice] = []
    index = 0
    for n in lengths:
        keys.append(slice(index, index + n) if n else index)
        index += n or 1
    getter = operator.itemgetter(*keys)
    if len(keys) == 1:
        return lambda flat: (getter(flat),)
    return getter


@dataclass(frozen=True, slots=True, eq=False)
class Recipe:
    """An ordered list of variables with their types and the struct that packs them.

    ``Recipe.of`` returns the same object for the same names and types, so connections with
    equal recipes share it (and the server builds their data package once per cycle).
    """

    names: tuple[str, ...]
    types: tuple[str, ...]
    codec: struct.Struct
    vector_lengths: tuple[int, ...]  # 0 for a scalar
    pack: Callable[[Sequence[Any]], bytes] = field(repr=False)
    _regroup: Callable[[tuple[Any, ...]], tuple[Any, ...]] = field(repr=False)
    bool_offsets: tuple[int, ...] = ()  # byte offsets of BOOL fields: only 0 and 1 are valid there

    @classmethod
    def of(cls, names: Sequence[str], types: Sequence[str]) -> Recipe:
        return _recipe(tuple(names), tuple(types))

    @property
    def size(self) -> int:
        return self.codec.size

    def unpack(self, payload: bytes | bytearray | memoryview, offset: int = 0) -> tuple[Any, ...]:
        return self._regroup(self.codec.unpack_from(payload, offset))

    def bad_bool(self, payload: bytes | bytearray | memoryview, offset: int = 0) -> int | None:
        """The offset of a BOOL byte other than 0 / 1 (it would not re-encode to itself), or None."""
        for at in self.bool_offsets:
            if payload[offset + at] > 1:
                return at
        return None


@functools.lru_cache(maxsize=512)
def _recipe(names: tuple[str, ...], types: tuple[str, ...]) -> Recipe:
    codec = struct.Struct(">" + "".join(variables.TYPE_FORMATS[t] for t in types))
    lengths = tuple(variables.TYPE_LENGTHS.get(t, 0) for t in types)
    bools, at = [], 0
    for t in types:
        if t == "BOOL":
            bools.append(at)
        at += struct.calcsize(">" + variables.TYPE_FORMATS[t])
    return Recipe(
        names, types, codec, lengths, _compile_pack(codec, lengths), _compile_regroup(lengths), tuple(bools)
    )


def parse_names(payload: bytes) -> tuple[str, ...]:
    """Split a comma-separated name list; strip blanks, drop empty entries (ur_rtde's trailing comma)."""
    text = payload.decode("ascii", errors="replace")
    return tuple(name.strip() for name in text.split(",") if name.strip())


def decode_text(payload: bytes) -> str:
    return payload.decode("ascii", errors="replace")


def shown(names: Sequence[str], limit: int = 10) -> str:
    """A short, printable list of names for a log line."""
    shown = ", ".join(name[:40].encode("ascii", "backslashreplace").decode() for name in names[:limit])
    return shown + (f" (+{len(names) - limit} more)" if len(names) > limit else "")
