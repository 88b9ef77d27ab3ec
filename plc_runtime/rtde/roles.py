"""Roles of RTDE connections: who may write the robot registers, Reset and release a stop.

Three roles (docs/rtde.md, "Roles"): ``robot`` (the robot link's registers), ``operator``
(Reset on ``input_bit_register_64`` and releasing a stop) and ``observer`` (everyone else,
with every input a UR gives any client). A connection starts as an observer; it gets a role
by its address (``rtde.roles.robot`` / ``rtde.roles.operator``, CIDR allow-lists) or by
presenting that role's token in an RTDE text message (``M``) before its setups:
``plc-runtime-role ROLE TOKEN``. A standard client never sends one, so it stays an observer.

The daemon writes one fresh token per role at start into a file only its user can read
(mode 0600), at a default path per host and port so that the commands find it without a
flag: ``$XDG_RUNTIME_DIR/plc-runtime/HOST-PORT/tokens``, or, without ``XDG_RUNTIME_DIR``,
``TMPDIR/plc-runtime-UID/HOST-PORT/tokens`` (a directory of mode 0700 that must be owned by
the user: one made by someone else is refused). ``--token-file`` overrides the path.
"""

from __future__ import annotations

import contextlib
import hmac
import ipaddress
import os
import secrets
import stat
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Literal

from plc_runtime.rtde import registers as reg

Role = Literal["robot", "operator", "observer"]
ROLES: tuple[Role, ...] = ("robot", "operator", "observer")
GRANTED_ROLES: tuple[Role, ...] = ("robot", "operator")  # the ones a token or an address grants
CLAIM_PREFIX = "plc-runtime-role"

ROBOT_REGISTERS = frozenset(
    [f"input_double_register_{i}" for i in range(24, 38)] + [f"input_int_register_{i}" for i in range(24, 27)]
)
OPERATOR_REGISTERS = frozenset([reg.IN_RESET])
# Inputs every connection writes at once, owned by none (a holder never blocks another):
# Reset (operators only) and the stop request (everyone; combined by OR in the controller).
SHARED_INPUTS = frozenset([reg.IN_RESET, reg.IN_STOP_REQUEST])


class TokenError(Exception):
    """The token file cannot be written or read safely."""


def role_needed(name: str) -> Role:
    """The role a connection needs to write input ``name``."""
    if name in ROBOT_REGISTERS:
        return "robot"
    if name in OPERATOR_REGISTERS:
        return "operator"
    return "observer"


def may_write(roles: frozenset[Role], name: str) -> bool:
    needed = role_needed(name)
    return needed == "observer" or needed in roles


def claim_message(role: Role, token: str) -> str:
    """The text a client sends (as an RTDE ``M`` package) to present its token."""
    return f"{CLAIM_PREFIX} {role} {token}"


def parse_claim(message: str) -> tuple[str, str] | None:
    """(role, token) if ``message`` is a role claim, else None (an ordinary text message)."""
    parts = message.split()
    if len(parts) != 3 or parts[0] != CLAIM_PREFIX:
        return None
    return parts[1], parts[2]


class RoleGrants:
    """Which roles an address or a token grants, for one server."""

    def __init__(self, robot_networks: Sequence[str], operator_networks: Sequence[str]):
        self.networks: dict[Role, list[ipaddress.IPv4Network | ipaddress.IPv6Network]] = {
            "robot": [ipaddress.ip_network(n, strict=False) for n in robot_networks],
            "operator": [ipaddress.ip_network(n, strict=False) for n in operator_networks],
        }
        self.tokens: dict[Role, str] = {role: secrets.token_hex(16) for role in GRANTED_ROLES}

    def by_address(self, address: str) -> frozenset[Role]:
        try:
            ip = ipaddress.ip_address(address.split("%")[0])
        except ValueError:
            return frozenset()
        if isinstance(ip, ipaddress.IPv6Address) and ip.ipv4_mapped is not None:
            ip = ip.ipv4_mapped
        return frozenset(
            role
            for role, nets in self.networks.items()
            if any(ip.version == n.version and ip in n for n in nets)
        )

    def by_token(self, role: str, token: str) -> Role | None:
        for granted in GRANTED_ROLES:
            if granted == role and hmac.compare_digest(self.tokens[granted], token):
                return granted
        return None


# -- the token file -------------------------------------------------------------------------
def default_token_path(host: str, port: int) -> Path:
    """Where the daemon serving ``host:port`` writes its tokens (and the commands look)."""
    leaf = f"{host}-{port}".replace("/", "_").replace(":", "_")
    runtime = os.environ.get("XDG_RUNTIME_DIR")
    if runtime and Path(runtime).is_dir():
        return Path(runtime) / "plc-runtime" / leaf / "tokens"
    return Path(tempfile.gettempdir()) / f"plc-runtime-{os.getuid()}" / leaf / "tokens"


def _private_directory(path: Path) -> None:
    """Create ``path`` (and parents) as 0700; refuse one owned by someone else or a symlink."""
    path.mkdir(mode=0o700, parents=True, exist_ok=True)
    info = os.lstat(path)
    if stat.S_ISLNK(info.st_mode) or not stat.S_ISDIR(info.st_mode):
        raise TokenError(f"{path}: not a directory")
    if info.st_uid != os.getuid():
        raise TokenError(f"{path}: owned by uid {info.st_uid}, not by this user")
    if info.st_mode & 0o077:
        os.chmod(path, 0o700)


def write_tokens(path: Path, tokens: dict[Role, str]) -> None:
    """Write ``ROLE TOKEN`` lines to ``path``, readable only by this user (0600)."""
    try:
        _private_directory(path.parent)
        tmp = path.with_name(path.name + f".{os.getpid()}.tmp")
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0), 0o600)
        try:
            os.fchmod(fd, 0o600)
            os.write(fd, "".join(f"{role} {token}\n" for role, token in tokens.items()).encode())
        finally:
            os.close(fd)
        os.replace(tmp, path)
    except OSError as exc:
        raise TokenError(f"{path}: cannot write the token file: {exc.strerror}") from None


def read_token(path: Path, role: Role) -> str | None:
    """``role``'s token from ``path``, or None if the file or the role's line is missing."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_NOFOLLOW", 0))
    except OSError:
        return None
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            return None
        text = os.read(fd, 4096).decode("ascii", "replace")
    finally:
        os.close(fd)
    for line in text.splitlines():
        parts = line.split()
        if len(parts) == 2 and parts[0] == role:
            return parts[1]
    return None


def claim_from(path: Path, role: Role) -> str | None:
    """The claim of ``role`` with its token from the token file ``path``, or None without the token."""
    token = read_token(path, role)
    return claim_message(role, token) if token is not None else None


def remove_tokens(path: Path) -> None:
    """Remove the token file at exit (a stale token is useless, but need not linger)."""
    with contextlib.suppress(OSError):
        path.unlink()
