"""Hostile and broken files: each is refused promptly with exit 2 and one line naming the file.

Each case runs the real command line in its own process with a deadline, so a loader that
hangs (a FIFO, an alias bomb) fails the test instead of hanging the suite.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import pytest

from tests.conftest import CONFIGS, ROOT, free_loopback_host

DEADLINE_S = 10.0
CELL_TEXT = (CONFIGS / "cell.yaml").read_text()


def variant(old: str, new: str) -> Callable[[Path], str]:
    def make(tmp: Path) -> str:
        assert old in CELL_TEXT, old
        path = tmp / "cell.yaml"
        path.write_text(CELL_TEXT.replace(old, new, 1))
        return str(path)

    return make


def raw(data: bytes) -> Callable[[Path], str]:
    def make(tmp: Path) -> str:
        path = tmp / "cell.yaml"
        path.write_bytes(data)
        return str(path)

    return make


def fifo(tmp: Path) -> str:
    path = tmp / "cell.yaml"
    os.mkfifo(path)
    return str(path)


def directory(tmp: Path) -> str:
    path = tmp / "cell.yaml"
    path.mkdir()
    return str(path)


def huge(tmp: Path) -> str:
    path = tmp / "cell.yaml"
    with path.open("w") as out:
        out.write(CELL_TEXT)
        line = "# " + "x" * 1000 + "\n"
        for _ in range(3000):  # 3 MB
            out.write(line)
    return str(path)


BOMB = "\n".join(
    ["a: &a [x, x, x, x, x, x, x, x, x, x]"]
    + [f"{chr(98 + i)}: &{chr(98 + i)} [{', '.join(['*' + chr(97 + i)] * 10)}]" for i in range(8)]
    + ["scanners: *i"]
).encode()


@dataclass(frozen=True)
class Case:
    name: str
    make: Callable[[Path], str]
    expected: str
    command: str = "check"
    extra: tuple[str, ...] = ()
    may_hang: bool = False  # run in a process of its own, killed at the deadline


CASES = [
    Case("alias_bomb", raw(BOMB), "aliases expand to more than", may_hang=True),
    Case(
        "alias_bomb_after_the_cell",
        variant(
            "journal:\n",
            "bomb_base: &z [1, 2, 3, 4, 5, 6, 7, 8]\n"
            + "".join(
                f"bomb{i}: &z{i} [{', '.join(['*z' if i == 0 else f'*z{i - 1}'] * 8)}]\n" for i in range(7)
            )
            + "journal:\n",
        ),
        "aliases expand to more than",
        may_hang=True,
    ),
    Case("over_one_megabyte", huge, "file too large", may_hang=True),
    Case(
        "over_the_flag_limit",
        variant("journal:", "journal:"),
        "file too large",
        extra=("--max-file-bytes", "100"),
    ),
    Case("fifo", fifo, "not a regular file", may_hang=True),
    Case("directory", directory, "a directory"),
    Case("missing_file", lambda tmp: str(tmp / "nowhere.yaml"), "cannot read file"),
    Case("deep_flow_lists", raw(b"cell: " + b"[" * 5000 + b"]" * 5000), "nested deeper than", may_hang=True),
    Case(
        "deep_flow_mappings",
        raw(b"cell: " + b"{a: " * 5000 + b"1" + b"}" * 5000),
        "nested deeper than",
        may_hang=True,
    ),
    Case("not_utf8", raw(CELL_TEXT.encode().replace(b"# ", b"# \xff\xfe ", 1)), "not UTF-8 text"),
    Case("nul_byte", raw(b"cell:\x00 x\n"), "YAML syntax error"),
    Case("empty_file", raw(b""), "the file is empty"),
    Case("top_level_list", raw(b"- 1\n- 2\n"), "must be a mapping"),
    Case("yaml_syntax", variant("  period_s: 0.002", "  period_s: [0.002"), "YAML syntax error"),
    Case("tab_indentation", variant("  period_s: 0.002", "\tperiod_s: 0.002"), "YAML syntax error"),
    Case("duplicate_key", variant("\njournal:", "\ncamera:\n  cap: 0.2\n\njournal:"), "given twice"),
    Case(
        "python_object_tag",
        variant("  period_s: 0.002", "  period_s: !!python/object:os.system {}"),
        "could not determine a constructor",
    ),
    Case(
        "python_apply_tag",
        variant("  period_s: 0.002", "  period_s: !!python/object/apply:os.system [ls]"),
        "could not determine a constructor",
    ),
    Case("unhashable_key", variant("\njournal:", "\n? [a, b]\n: 1\njournal:"), "a key must be a plain value"),
    Case(
        "nan_period",
        variant("  period_s: 0.002", "  period_s: .nan"),
        "scan.period_s: must be a finite number",
    ),
    Case(
        "inf_watchdog",
        variant("  watchdog_s: 0.050", "  watchdog_s: .inf"),
        "scan.watchdog_s: must be a finite",
    ),
    Case(
        "uncapped_connections",
        variant("max_connections: 10", "max_connections: 99999999999999999999999999"),
        "rtde.max_connections: must be <= 1024",
    ),
    Case(
        "int_of_5000_digits",
        variant("max_connections: 10", "max_connections: " + "9" * 5000),
        "YAML syntax error",
    ),
    Case(
        "zero_connections",
        variant("max_connections: 10", "max_connections: 0"),
        "rtde.max_connections: must be >= 1",
    ),
    Case("port_out_of_range", variant("port: 30004", "port: 70000"), "rtde.port: must be <= 65535"),
    Case("wrong_type", variant("  period_s: 0.002", "  period_s: fast"), "scan.period_s: must be a number"),
    Case("missing_key", variant("  stopping_time_s: 0.35\n", ""), "robot.stopping_time_s: missing key"),
    Case("negative_time", variant("  period_s: 0.002", "  period_s: -0.002"), "scan.period_s: must be > 0"),
    Case(
        "unknown_key",
        variant("  watchdog_s: 0.050", "  watchdog_s: 0.050\n  watchdgo_s: 1"),
        "scan.watchdgo_s: unknown key",
    ),
    Case(
        "huge_list_value",
        variant("  period_s: 0.002", "  period_s: [" + ", ".join(["1"] * 20000) + "]"),
        "scan.period_s: must be a number",
    ),
    Case(
        "unresolvable_host",
        variant("host: 127.0.0.1", "host: 'no such host!'"),
        "rtde.host: 'no such host!' does not resolve",
        command="run",
    ),
    Case(
        "host_not_on_this_machine",
        variant("host: 127.0.0.1", "host: 192.0.2.1"),
        "rtde.host: cannot bind '192.0.2.1'",
        command="run",
    ),
    Case(
        "journal_under_a_file",
        variant("  path: out/journal.jsonl", "  path: {tmp}/plain/journal.jsonl"),
        "journal.path:",
        command="run",
    ),
    Case(
        "journal_is_a_directory",
        variant("  path: out/journal.jsonl", "  path: {tmp}"),
        "journal.path:",
        command="run",
    ),
]


def run_in_process(args: list[str], cwd: Path, capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    from plc_runtime.app.cli import main

    here = Path.cwd()
    os.chdir(cwd)
    try:
        code = main(args)
    finally:
        os.chdir(here)
    return code, capsys.readouterr().err


def run_cli(args: list[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run(
        [sys.executable, "-m", "plc_runtime.app.cli", *args],
        capture_output=True,
        text=True,
        timeout=DEADLINE_S,
        cwd=cwd,
        env=env,
    )


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_a_broken_file_is_exit_2_with_one_line(
    tmp_path: Path, case: Case, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "plain").write_text("a file, not a directory\n")
    path = case.make(tmp_path)
    if Path(path).is_file():
        text = Path(path).read_bytes().replace(b"{tmp}", str(tmp_path).encode())
        Path(path).write_bytes(text)
    args = [*case.extra, case.command, path]
    if case.command == "run":
        args += ["--duration", "0.1", "--set", "rtde.port=0"]
        if "rtde.host" not in case.expected:
            args += ["--set", f"rtde.host={free_loopback_host()}"]
    if case.may_hang:
        result = run_cli(args, tmp_path)
        code, err = result.returncode, result.stderr.strip()
    else:
        code, err = run_in_process(args, tmp_path, capsys)
        err = err.strip()
    assert code == 2, (code, err)
    assert "Traceback" not in err, err
    assert len(err.splitlines()) == 1, err
    assert path in err or path.split("/")[-1] in err, err
    assert case.expected in err, err


def test_at_least_25_broken_files() -> None:
    assert len(CASES) >= 25


def test_a_port_in_use_names_rtde_port(tmp_path: Path) -> None:
    host = free_loopback_host()
    with socket.socket() as holder:
        holder.bind((host, 0))
        holder.listen()
        port = holder.getsockname()[1]
        result = run_cli(
            [
                "run",
                str(CONFIGS / "cell.yaml"),
                "--duration",
                "0.1",
                "--set",
                f"rtde.host={host}",
                "--set",
                f"rtde.port={port}",
            ],
            tmp_path,
        )
    assert result.returncode == 2, result.stderr
    assert f"rtde.port: {port} on '{host}' is already in use" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1, result.stderr


def test_a_fifo_as_the_scenario_is_refused_not_waited_on(tmp_path: Path) -> None:
    path = tmp_path / "scenario.yaml"
    os.mkfifo(path)
    result = run_cli(["simulate", str(path)], tmp_path)
    assert result.returncode == 2, result.stderr
    assert f"{path}: cannot read file: not a regular file" in result.stderr
