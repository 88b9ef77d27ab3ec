"""The operator token the HMI's Reset and Stop buttons need: where its file is, creating it, checking it.

By default it is the operator role's token in the file the daemon writes at start for its RTDE
host and port (``ROLE TOKEN`` lines, 0600 in a 0700 directory: ``rtde/roles.py``, docs/rtde.md
"Roles"), the same token ``plc-runtime reset`` and ``stop --release`` present, so the HMI and
the commands share one secret. ``--operator-token FILE`` names another file instead: one line, a
token (created with a random one, 0600, when the file does not exist) (docs/hmi.md).
"""

from __future__ import annotations

import hmac
import os
import secrets
from pathlib import Path

from plc_runtime.rtde import roles


def default_token_path(host: str, port: int) -> Path:
    """The daemon's role tokens for ``host:port``, whose operator line the HMI checks."""
    return roles.default_token_path(host, port)


def ensure_token(path: Path) -> str:
    """The token in ``path``; a new random one is written there (0600) when the file does not exist."""
    if path.exists():
        token = path.read_text(encoding="utf-8").strip()
        if not token:
            raise ValueError(f"operator token file {path} is empty: write a token into it or delete it")
        return token
    path.parent.mkdir(parents=True, exist_ok=True, mode=0o700)
    token = secrets.token_urlsafe(24)
    descriptor = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(descriptor, "w", encoding="utf-8") as file:
        file.write(token + "\n")
    return token


class OperatorToken:
    """Checks a presented token against the file's, in constant time; the file is re-read on each check,
    so replacing it takes effect without a restart."""

    def __init__(self, path: Path):
        self.path = path
        if not path.exists():
            ensure_token(path)
        if self._expected() is None:
            raise ValueError("holds neither an operator line nor a single token")

    def _expected(self) -> str | None:
        """The operator line of a role-token file, or the one token of a file of its own."""
        token = roles.read_token(self.path, "operator")
        if token is not None:
            return token
        try:
            words = self.path.read_text(encoding="utf-8").split()
        except (OSError, UnicodeDecodeError):
            return None
        return words[0] if len(words) == 1 else None

    def check(self, presented: str) -> bool:
        expected = self._expected()
        return expected is not None and hmac.compare_digest(expected.encode(), presented.strip().encode())
