"""What ``plc-runtime run`` checks before it starts: the journal can be written, the RTDE address bound.

A valid config can still name a journal in a directory nobody may write, or an RTDE host that
does not resolve or is not this machine's; ``check`` cannot know (it may run elsewhere), so
``run`` finds out before the scan starts and reports the key, as a config error (exit 2),
never as a traceback halfway through the start-up.
"""

from __future__ import annotations

import errno
import os
import socket
from pathlib import Path

from plc_runtime.config.cell import CellConfig
from plc_runtime.config.schema import ConfigError


def journal_problem(source: str, path: Path, key: str) -> str | None:
    """Why the journal at ``path`` cannot be written, or None. Creates no file."""
    if path.is_dir():
        return f"{source}: {key}: {str(path)!r} is a directory"
    existing = path.parent
    while not existing.exists():  # the daemon creates the missing directories: check the first that exists
        if existing.parent == existing:
            break
        existing = existing.parent
    if not existing.is_dir():
        return f"{source}: {key}: {str(existing)!r} is not a directory"
    if path.exists():
        if not os.access(path, os.W_OK):
            return f"{source}: {key}: {str(path)!r} is not writable"
    elif not os.access(existing, os.W_OK | os.X_OK):
        return f"{source}: {key}: cannot create {str(path)!r}: {str(existing)!r} is not writable"
    return None


def address_problem(source: str, host: str, port: int) -> str | None:
    """Why ``host:port`` cannot be served, or None. Binds and releases at once."""
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE)
    except (socket.gaierror, UnicodeError, OSError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
        return f"{source}: rtde.host: {host!r} does not resolve: {reason}"
    for family, kind, proto, _, address in infos:
        with socket.socket(family, kind, proto) as probe:
            probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as asyncio's server does
            try:
                probe.bind(address)
            except OSError as exc:
                if exc.errno == errno.EADDRINUSE:
                    return f"{source}: rtde.port: {port} on {host!r} is already in use"
                return f"{source}: rtde.host: cannot bind {host!r}: {exc.strerror}"
    return None


def check_start(cfg: CellConfig, journal_path: str | None) -> None:
    """Raise ConfigError (one line per problem) if the daemon could not start with ``cfg``."""
    source = cfg.source or "config"
    key = "--journal" if journal_path else "journal.path"
    problems = [
        problem
        for problem in (
            journal_problem(source, Path(journal_path or cfg.journal.path), key),
            address_problem(source, cfg.rtde.host, cfg.rtde.port),
        )
        if problem is not None
    ]
    if problems:
        raise ConfigError(problems)
