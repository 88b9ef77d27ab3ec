"""The RTDE variable catalogue: every name a UR controller knows, its exact type and its role.

Loaded once from ``variables.csv`` (the variable table of UR's RTDE guide). Roles:
``output`` (readable), ``input`` / ``input_undocumented`` (writable), ``input_readback``
(writable and readable back as an output: the input registers). Types are the controller's
exact type strings; ``TYPE_FORMATS`` gives their big-endian struct codes.
"""

from __future__ import annotations

import csv
import functools
from dataclasses import dataclass
from importlib import resources

TYPE_FORMATS: dict[str, str] = {
    "BOOL": "?",
    "UINT8": "B",
    "UINT32": "I",
    "UINT64": "Q",
    "INT32": "i",
    "DOUBLE": "d",
    "VECTOR3D": "3d",
    "VECTOR6D": "6d",
    "VECTOR6INT32": "6i",
    "VECTOR6UINT32": "6I",
}

TYPE_LENGTHS: dict[str, int] = {"VECTOR3D": 3, "VECTOR6D": 6, "VECTOR6INT32": 6, "VECTOR6UINT32": 6}

READABLE_ROLES = frozenset({"output", "input_readback"})
WRITABLE_ROLES = frozenset({"input", "input_undocumented", "input_readback"})


@dataclass(frozen=True, slots=True)
class Variable:
    name: str
    type: str
    role: str

    @property
    def readable(self) -> bool:
        return self.role in READABLE_ROLES

    @property
    def writable(self) -> bool:
        return self.role in WRITABLE_ROLES


@functools.cache
def catalogue() -> dict[str, Variable]:
    """name -> Variable for every RTDE variable."""
    text = resources.files("plc_runtime.rtde").joinpath("variables.csv").read_text(encoding="ascii")
    rows = csv.DictReader(text.splitlines())
    return {row["name"]: Variable(row["name"], row["type"], row["role"]) for row in rows}


def output_type(name: str) -> str | None:
    """The type of a readable variable, or None (the controller answers NOT_FOUND)."""
    variable = catalogue().get(name)
    return variable.type if variable is not None and variable.readable else None


def input_type(name: str) -> str | None:
    """The type of a writable variable, or None (NOT_FOUND)."""
    variable = catalogue().get(name)
    return variable.type if variable is not None and variable.writable else None


def zero_value(type_name: str) -> object:
    """The neutral value of a type: 0, 0.0, False or a vector of zeros."""
    if type_name == "BOOL":
        return False
    if type_name == "DOUBLE":
        return 0.0
    if type_name in ("VECTOR3D", "VECTOR6D"):
        return (0.0,) * TYPE_LENGTHS[type_name]
    if type_name in TYPE_LENGTHS:
        return (0,) * TYPE_LENGTHS[type_name]
    return 0
