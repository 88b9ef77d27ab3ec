"""The plant flags' errors name the flag and the rule; the operator token file; a taken port is a clear
error before the scan starts; the HMI's command endpoint refuses what it must."""

from __future__ import annotations

import socket
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from plc_runtime.app.cli import parser
from plc_runtime.app.commands.plant_args import plant_options
from plc_runtime.ops.operator_token import OperatorToken, default_token_path, ensure_token
from tests.conftest import CONFIGS, free_loopback_host


def _options(*flags: str):  # type: ignore[no-untyped-def]
    return plant_options(parser().parse_args(["run", "configs/cell.yaml", *flags]))


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (("--hmi", "8080"), "--hmi '8080': must be HOST:PORT"),
        (("--hmi", "127.0.0.1:99999"), "PORT in 0..65535"),
        (("--modbus", "host:"), "--modbus 'host:'"),
        (("--hmi-control",), "--hmi-control needs --hmi"),
        (("--opcua", "http://127.0.0.1:4840"), "must be opc.tcp://HOST:PORT"),
        (("--opcua", "opc.tcp://127.0.0.1:x"), "the port must be a number"),
        (("--opcua", "opc.tcp://h:1", "--opcua-cert", "c.pem"), "go together"),
    ],
)
def test_bad_plant_flags_name_the_flag_and_the_rule(flags: tuple[str, ...], message: str) -> None:
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(".", r"\.")):
        _options(*flags)


def test_plant_flags_off_by_default_and_parsed() -> None:
    off = _options()
    assert off.hmi is None and off.opcua is None and off.modbus is None and not off.hmi_control
    on = _options("--hmi", "[::1]:0", "--modbus", "127.0.0.5:5020", "--opcua", "opc.tcp://127.0.0.1:4840")
    assert on.hmi == ("::1", 0) and on.modbus == ("127.0.0.5", 5020)


def test_the_token_file_is_created_private_and_checked(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("XDG_RUNTIME_DIR", str(tmp_path))
    # by default the HMI checks the operator line of the daemon's role tokens
    assert default_token_path("127.0.0.1", 30004) == tmp_path / "plc-runtime" / "127.0.0.1-30004" / "tokens"
    roles_file = tmp_path / "roles"
    roles_file.write_text("robot r0b0t\noperator 0p3rat0r\n")
    assert OperatorToken(roles_file).check("0p3rat0r") and not OperatorToken(roles_file).check("r0b0t")
    # --operator-token FILE: a file of its own, created with a random token
    path = tmp_path / "plc-runtime" / "own" / "operator.token"
    token = OperatorToken(path)
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    assert stat.S_IMODE(path.parent.stat().st_mode) == 0o700
    secret = path.read_text().strip()
    assert len(secret) >= 24 and ensure_token(path) == secret
    assert token.check(secret) and not token.check("") and not token.check(secret + "x")
    path.write_text("rotated\n")
    assert token.check("rotated") and not token.check(secret)
    monkeypatch.delenv("XDG_RUNTIME_DIR")
    assert default_token_path("h", 1).parent.parent.name.startswith("plc-runtime-")
    empty = tmp_path / "empty.token"
    empty.write_text("\n")
    with pytest.raises(ValueError, match="is empty"):
        ensure_token(empty)


def test_a_taken_hmi_port_is_a_clear_error(tmp_path: Path) -> None:
    host = free_loopback_host()
    with socket.socket() as taken:
        taken.bind((host, 0))
        taken.listen()
        port = taken.getsockname()[1]
        result = subprocess.run(
            [sys.executable, "-m", "plc_runtime.app.cli", "run", str(CONFIGS / "cell.yaml"), "--set",
             f"rtde.host={host}", "--journal", str(tmp_path / "j.jsonl"), "--hmi", f"{host}:{port}",
             "--duration", "5"],
            capture_output=True, text=True, timeout=60, cwd=tmp_path,
        )  # fmt: skip
    assert result.returncode == 1, result.stderr[-2000:]
    assert f"cannot serve the HMI on {host}:{port}" in result.stderr
