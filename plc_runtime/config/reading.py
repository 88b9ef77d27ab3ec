"""Reads a config or scenario file so that no file, however hostile, can hang or crash the loader.

A file is read only if it is a regular file (a FIFO, a device or a directory is refused without
blocking: it is opened non-blocking and checked with ``fstat``) no larger than
``max_file_bytes`` (1 MB by default, ``plc-runtime --max-file-bytes N``), decoded as strict
UTF-8, and parsed by a YAML loader that refuses, at load time and before any key is checked:
nesting deeper than ``MAX_DEPTH``, a document whose aliases expand to more than
``MAX_EXPANDED_NODES`` nodes (the "billion laughs" bomb is a small file that expands to an
enormous tree), a key given twice in one mapping, an unhashable key, and any tag outside
plain YAML (``!!python/object`` and friends). Every failure is one ``ConfigError`` line naming
the file (and the line where YAML knows it).
"""

from __future__ import annotations

import os
import re
import stat
from pathlib import Path
from typing import Any

import yaml

from plc_runtime.config.schema import ConfigError

DEFAULT_MAX_FILE_BYTES = 1_000_000
MAX_DEPTH = 64  # mappings and lists nested deeper than this are refused
MAX_EXPANDED_NODES = 200_000  # the document's size with every alias expanded

_limits = {"max_file_bytes": DEFAULT_MAX_FILE_BYTES}


def set_max_file_bytes(limit: int) -> None:
    """The size limit for every file read from now on (the ``--max-file-bytes`` flag)."""
    if limit < 1:
        raise ConfigError([f"--max-file-bytes: must be >= 1, got {limit}"])
    _limits["max_file_bytes"] = limit


def max_file_bytes() -> int:
    return _limits["max_file_bytes"]


def read_text(path: Path) -> str:
    """The text of ``path`` if it is a regular UTF-8 file within the size limit."""
    limit = max_file_bytes()
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_NOCTTY", 0))
    except OSError as exc:
        raise ConfigError([f"{path}: cannot read file: {exc.strerror}"]) from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            kind = "a directory" if stat.S_ISDIR(info.st_mode) else "not a regular file"
            raise ConfigError([f"{path}: cannot read file: {kind} (only regular files are read)"])
        if info.st_size > limit:
            raise ConfigError(
                [f"{path}: file too large: {info.st_size} bytes, limit {limit} (--max-file-bytes)"]
            )
        chunks: list[bytes] = []
        size = 0
        while size <= limit:  # the file may grow while it is read: never read past the limit
            chunk = os.read(fd, min(65536, limit + 1 - size))
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
        if size > limit:
            raise ConfigError([f"{path}: file too large: over {limit} bytes (--max-file-bytes)"])
    except OSError as exc:
        raise ConfigError([f"{path}: cannot read file: {exc.strerror}"]) from None
    finally:
        os.close(fd)
    data = b"".join(chunks)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(
            [f"{path}: not UTF-8 text: byte 0x{data[exc.start]:02x} at offset {exc.start}"]
        ) from None


def _problem(message: str, node: yaml.Node) -> yaml.constructor.ConstructorError:
    return yaml.constructor.ConstructorError(None, None, message, node.start_mark)


class BoundedLoader(yaml.SafeLoader):
    """SafeLoader with a depth limit, an alias expansion limit, and no key given twice."""

    def __init__(self, stream: str):
        super().__init__(stream)
        self._depth = 0

    def compose_node(self, parent: yaml.Node | None, index: Any) -> yaml.Node | None:
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                mark = self.peek_event().start_mark  # type: ignore[no-untyped-call]
                raise yaml.composer.ComposerError(None, None, f"nested deeper than {MAX_DEPTH} levels", mark)
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_document(self, node: yaml.Node) -> Any:
        expanded_size(node)  # before anything is built from the tree
        return super().construct_document(node)

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen: dict[Any, yaml.Node] = {}
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            try:
                first_node = seen.get(key)
            except TypeError:
                raise _problem("a key must be a plain value, not a list or mapping", key_node) from None
            if first_node is not None:
                first = first_node.start_mark
                raise _problem(
                    f"key {key!r} given twice in one mapping (first at line {first.line + 1})", key_node
                )
            seen[key] = key_node
        return super().construct_mapping(node, deep=deep)


def expanded_size(root: yaml.Node) -> int:
    """Nodes in the tree with every alias expanded; raises once over ``MAX_EXPANDED_NODES``.

    An alias is the same node object as its anchor, so the size of each node is computed once
    (iteratively, children first): the cost is that of the file, not of its expansion.
    """
    sizes: dict[int, int] = {}
    stack: list[tuple[yaml.Node, bool]] = [(root, False)]
    while stack:
        node, children_done = stack.pop()
        if id(node) in sizes:
            continue
        if isinstance(node, yaml.MappingNode):
            children = [n for pair in node.value for n in pair]
        elif isinstance(node, yaml.SequenceNode):
            children = list(node.value)
        else:
            sizes[id(node)] = 1
            continue
        if not children_done:
            stack.append((node, True))
            stack.extend((child, False) for child in children if id(child) not in sizes)
            continue
        total = 1 + sum(sizes.get(id(child), 0) for child in children)
        if total > MAX_EXPANDED_NODES:
            raise _problem(f"aliases expand to more than {MAX_EXPANDED_NODES} nodes (an alias bomb?)", node)
        sizes[id(node)] = total
    return sizes[id(root)]


_BRACKETS = re.compile(r"[\[\]{}]")


def _flow_depth_problem(path: Path, text: str) -> str | None:
    """Refuse deep flow nesting (``[[[[...``) before the parser sees it.

    PyYAML's scanner keeps a possible key per open bracket and walks them all on every token,
    so a line of brackets costs quadratic time long before the composer's depth check is
    reached. A linear count of brackets (quoted ones too: a false refusal needs more than
    ``MAX_DEPTH`` unbalanced brackets inside strings) stops that at once.
    """
    depth = 0
    for match in _BRACKETS.finditer(text):
        depth += 1 if match.group() in "[{" else -1
        if depth > MAX_DEPTH:
            line = text.count("\n", 0, match.start()) + 1
            return f"{path}:{line}: YAML syntax error: nested deeper than {MAX_DEPTH} levels"
        depth = max(depth, 0)
    return None


def read_yaml(path: Path) -> Any:
    """Read and parse ``path``; every failure is a one-line ConfigError naming the file."""
    text = read_text(path)
    problem = _flow_depth_problem(path, text)
    if problem is not None:
        raise ConfigError([problem])
    try:
        return yaml.load(text, Loader=BoundedLoader)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark
        where = f"{path}:{mark.line + 1}:{mark.column + 1}" if mark else str(path)
        problem = str(exc.problem).splitlines()[0] if exc.problem else "not valid YAML"
        raise ConfigError([f"{where}: YAML syntax error: {problem}"]) from None
    except (yaml.YAMLError, ValueError, OverflowError, RecursionError, MemoryError) as exc:
        # ValueError: e.g. an integer of more digits than Python converts
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ConfigError([f"{path}: YAML syntax error: {first[:200]}"]) from None
