"""The operator token the HMI's Reset and Stop buttons need: where its file is, creating it, checking it.

The file holds one line, a random token; the directory is 0700 and the file 0600, so only the
daemon's user (and root) can read it. Its default place is
``$XDG_RUNTIME_DIR/plc-runtime/HOST-PORT/operator.token`` (HOST and PORT of the RTDE server),
or ``/tmp/plc-runtime-UID/HOST-PORT/operator.token`` where ``XDG_RUNTIME_DIR`` is not set
(docs/hmi.md).
"""

from __future__ import annotations

import hmac
import os
import secrets
import tempfile
from pathlib import Path


def default_token_path(host: str, port: int) -> Path:
    runtime = os.environ.get("XDG_RUNTIME_DIR")
    base = (
        Path(runtime) / "plc-runtime"
        if runtime
        else Path(tempfile.gettempdir()) / f"plc-runtime-{os.getuid()}"
    )
    return base / f"{host}-{port}" / "operator.token"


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
        ensure_token(path)

    def check(self, presented: str) -> bool:
        try:
            expected = self.path.read_text(encoding="utf-8").strip()
        except OSError:
            return False
        return bool(expected) and hmac.compare_digest(expected.encode(), presented.strip().encode())
