"""The recording's message vocabulary: JSON schemas, encoders and decoders made from the image dataclasses.

Every recorded message is a JSON object described by a JSON schema (MCAP ``jsonschema`` encoding), so
Foxglove shows its fields without custom code. The schemas, encoders and decoders are all derived
from the type hints of the dataclasses in ``plc_runtime/image.py``; a field added there is recorded
and replayed without a change here. A float is written with Python's shortest round-trip repr, so
decoding gives back the same bits; a non-finite float (no closest person: ``inf``) is written as the
string ``"inf"``, ``"-inf"`` or ``"nan"`` because JSON has no such numbers.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from collections.abc import Callable
from enum import IntEnum
from functools import cache
from typing import Any

import numpy as np

Encoder = Callable[[Any], Any]
Decoder = Callable[[Any], Any]

_NON_FINITE = {"inf": math.inf, "-inf": -math.inf, "nan": math.nan}


def _encode_float(value: Any) -> Any:
    number = float(value)
    if math.isfinite(number):
        return number
    return "nan" if math.isnan(number) else ("inf" if number > 0 else "-inf")


def decode_float(value: Any) -> float:
    """A recorded float (a number, or inf / -inf / nan as a string) back to its value."""
    return _decode_float(value)


def _decode_float(value: Any) -> float:
    if isinstance(value, str):
        if value not in _NON_FINITE:
            raise ValueError(f"not a number: {value!r}")
        return _NON_FINITE[value]
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"not a number: {value!r}")
    return float(value)


def _decode_int(value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ValueError(f"not an integer: {value!r}")
    return value


def _decode_bool(value: Any) -> bool:
    if not isinstance(value, bool):
        raise ValueError(f"not a boolean: {value!r}")
    return value


def _decode_str(value: Any) -> str:
    if not isinstance(value, str):
        raise ValueError(f"not a string: {value!r}")
    return value


def _array_dtype(tp: Any) -> type[np.generic] | None:
    """np.float64 / np.bool_ for an ``npt.NDArray[...]`` hint, else None."""
    if typing.get_origin(tp) is not np.ndarray:
        return None
    dtype_hint = typing.get_args(tp)[1]
    scalar = typing.get_args(dtype_hint)[0]
    return np.bool_ if scalar is np.bool_ else np.float64


def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _is_optional(tp: Any) -> tuple[bool, Any]:
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if len(args) == 1 and len(typing.get_args(tp)) == 2:
            return True, args[0]
    return False, tp


def _tuple_items(tp: Any) -> tuple[Any, ...] | None:
    """(item,) for ``tuple[X, ...]``, (X, Y, ...) for a fixed tuple, None for no tuple."""
    if typing.get_origin(tp) is not tuple:
        return None
    args = typing.get_args(tp)
    return (args[0],) if len(args) == 2 and args[1] is Ellipsis else args


def schema_of(tp: Any) -> dict[str, Any]:
    """The JSON schema of a type hint (a dataclass becomes an object with one property per field)."""
    optional, inner = _is_optional(tp)
    if optional:
        return {"anyOf": [schema_of(inner), {"type": "null"}]}
    dtype = _array_dtype(tp)
    if dtype is not None:
        leaf: dict[str, Any] = {"type": "boolean"} if dtype is np.bool_ else {"type": ["number", "string"]}
        return {"type": "array", "items": {"anyOf": [leaf, {"type": "array"}]}}
    if dataclasses.is_dataclass(tp) and isinstance(tp, type):
        hints = _hints(tp)
        fields = dataclasses.fields(tp)
        return {
            "title": f"plc_runtime.{tp.__name__}",
            "description": (tp.__doc__ or "").strip().split("\n")[0],
            "type": "object",
            "properties": {f.name: schema_of(hints[f.name]) for f in fields},
            "required": [f.name for f in fields],
        }
    items = _tuple_items(tp)
    if items is not None:
        if len(items) == 1:
            return {"type": "array", "items": schema_of(items[0])}
        return {
            "type": "array",
            "minItems": len(items),
            "maxItems": len(items),
            "items": {"anyOf": [schema_of(i) for i in dict.fromkeys(items)]},
        }
    if isinstance(tp, type) and issubclass(tp, IntEnum):
        return {"type": "integer", "description": ", ".join(f"{m.value} {m.name}" for m in tp)}
    if tp is bool:
        return {"type": "boolean"}
    if tp is int:
        return {"type": "integer"}
    if tp is float:
        return {"type": ["number", "string"], "description": "a number; inf, -inf or nan as a string"}
    if tp is str:
        return {"type": "string"}
    if tp is typing.Any:
        return {}
    raise TypeError(f"no JSON schema for {tp!r}")


@cache
def encoder_for(tp: Any) -> Encoder:
    """A function turning a value of type ``tp`` into plain JSON data (built once per type)."""
    optional, inner = _is_optional(tp)
    if optional:
        encode_inner = encoder_for(inner)
        return lambda value: None if value is None else encode_inner(value)
    dtype = _array_dtype(tp)
    if dtype is not None:
        if dtype is np.bool_:
            return lambda value: np.asarray(value, dtype=np.bool_).tolist()
        return _encode_float_array
    if dataclasses.is_dataclass(tp) and isinstance(tp, type):
        hints = _hints(tp)
        pairs = [(f.name, encoder_for(hints[f.name])) for f in dataclasses.fields(tp)]
        return lambda value: {name: encode(getattr(value, name)) for name, encode in pairs}
    items = _tuple_items(tp)
    if items is not None:
        if len(items) == 1:
            encode_item = encoder_for(items[0])
            return lambda value: [encode_item(v) for v in value]
        encoders = [encoder_for(i) for i in items]
        return lambda value: [encode(v) for encode, v in zip(encoders, value, strict=True)]
    if isinstance(tp, type) and issubclass(tp, IntEnum):
        return lambda value: int(value)
    if tp is bool:
        return bool
    if tp is int:
        return int
    if tp is float:
        return _encode_float
    if tp is str:
        return str
    raise TypeError(f"no encoder for {tp!r}")


def _encode_float_array(value: Any) -> Any:
    array = np.asarray(value, dtype=np.float64)
    if bool(np.isfinite(array).all()):
        return array.tolist()  # Python floats: the exact values
    return _nested_floats(array.tolist())


def _nested_floats(value: Any) -> Any:
    if isinstance(value, list):
        return [_nested_floats(v) for v in value]
    return _encode_float(value)


def _nested_decode(value: Any) -> Any:
    if isinstance(value, list):
        return [_nested_decode(v) for v in value]
    return _decode_float(value)


@cache
def decoder_for(tp: Any) -> Decoder:
    """The inverse of ``encoder_for``: plain JSON data back to the exact value (ValueError if malformed)."""
    optional, inner = _is_optional(tp)
    if optional:
        decode_inner = decoder_for(inner)
        return lambda value: None if value is None else decode_inner(value)
    dtype = _array_dtype(tp)
    if dtype is not None:
        if dtype is np.bool_:
            return lambda value: np.asarray(value, dtype=np.bool_)
        return lambda value: np.asarray(_nested_decode(value), dtype=np.float64)
    if dataclasses.is_dataclass(tp) and isinstance(tp, type):
        cls: Any = tp
        hints = _hints(tp)
        pairs = [(f.name, decoder_for(hints[f.name])) for f in dataclasses.fields(tp)]

        def decode_dataclass(value: Any) -> Any:
            if not isinstance(value, dict):
                raise ValueError(f"{cls.__name__}: not an object")
            missing = [name for name, _ in pairs if name not in value]
            if missing:
                raise ValueError(f"{cls.__name__}: missing {', '.join(missing)}")
            return cls(**{name: decode(value[name]) for name, decode in pairs})

        return decode_dataclass
    items = _tuple_items(tp)
    if items is not None:
        if len(items) == 1:
            decode_item = decoder_for(items[0])
            return lambda value: tuple(decode_item(v) for v in _list(value))
        decoders = [decoder_for(i) for i in items]
        return lambda value: tuple(decode(v) for decode, v in zip(decoders, _list(value), strict=True))
    if isinstance(tp, type) and issubclass(tp, IntEnum):
        enum: Any = tp
        return lambda value: enum(_decode_int(value))
    simple: dict[Any, Decoder] = {
        bool: _decode_bool,
        int: _decode_int,
        float: _decode_float,
        str: _decode_str,
    }
    if tp in simple:
        return simple[tp]
    raise TypeError(f"no decoder for {tp!r}")


def _list(value: Any) -> list[Any]:
    if not isinstance(value, list):
        raise ValueError(f"not an array: {value!r}")
    return value
