"""The service file and the Dockerfile, checked without systemd or docker (neither runs here): their
command lines parse with the real CLI and load the real cell, the files they copy exist, and the
ports they publish are the ones the daemon is told to serve."""

from __future__ import annotations

import configparser
import json
import re
import shlex

from plc_runtime.app.cli import parser
from plc_runtime.app.commands.plant_args import plant_options
from plc_runtime.config.load import load_cell
from tests.conftest import CONFIGS, ROOT


def _service() -> configparser.ConfigParser:
    unit = configparser.ConfigParser(strict=False, interpolation=None)
    unit.optionxform = str  # type: ignore[assignment,method-assign]
    unit.read_string(
        (ROOT / "packaging" / "plc-runtime.service").read_text(encoding="utf-8").replace("\\\n", " ")
    )
    return unit


def test_the_service_is_type_notify_with_a_watchdog_and_a_command_line_the_cli_accepts() -> None:
    service = _service()["Service"]
    assert service["Type"] == "notify"
    assert service["NotifyAccess"] == "main"  # the main process's asyncio side sends every notification
    assert re.fullmatch(r"\d+s", service["WatchdogSec"])
    argv = shlex.split(service["ExecStart"])
    assert argv[0].endswith("/plc-runtime") and argv[1] == "run"
    args = parser().parse_args(argv[1:])
    options = plant_options(args)
    assert options.hmi == ("127.0.0.1", 8080) and options.modbus == ("127.0.0.1", 5020)
    assert options.opcua == "opc.tcp://127.0.0.1:4840"


def test_the_dockerfile_copies_what_exists_and_publishes_the_ports_it_serves() -> None:
    text = (ROOT / "Dockerfile").read_text(encoding="utf-8")
    assert re.search(r"^FROM python:3\.\d+-slim$", text, re.M)
    for sources in re.findall(r"^COPY (.+) \S+$", text, re.M):
        for source in sources.split():
            assert (ROOT / source).exists(), source
    extras = re.search(r"pip install --no-cache-dir '\.\[([a-z,]+)\]'", text)
    assert extras is not None
    import tomllib

    declared = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"][
        "optional-dependencies"
    ]
    assert set(extras.group(1).split(",")) <= set(declared)
    entry = re.search(r"^ENTRYPOINT (\[.*?\])$", text.replace("\\\n", " "), re.M | re.S)
    assert entry is not None
    argv = json.loads(entry.group(1))
    args = parser().parse_args(argv[1:])
    options = plant_options(args)
    cfg = load_cell(str(CONFIGS / "cell.yaml"), args.overrides)  # the --set values are valid keys and values
    assert cfg.rtde.host == "0.0.0.0"
    exposed = {int(p) for p in re.search(r"^EXPOSE (.+)$", text, re.M).group(1).split()}  # type: ignore[union-attr]
    served = {cfg.rtde.port, options.hmi[1], options.modbus[1], int(options.opcua.rsplit(":", 1)[1])}  # type: ignore[index,union-attr]
    assert exposed == served
