"""Live on loopback: ``plc-runtime scanner-emulator`` serves the simulated scanners as PSENscan devices,
``plc-runtime run`` reads them over UDP; the zone transitions are the in-process scanners' ones."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from plc_runtime.config.scenario import load_with_cell
from plc_runtime.sim.runner import simulate, standin_robot
from tests.conftest import CONFIGS, DaemonProcess, poll

SCANNER_IPS = ("127.0.16.2", "127.0.16.3")  # this suite's own; the user defaults are .0.2 / .0.3


def _zones(path: Path) -> list[tuple[str, str, str]]:
    events = [json.loads(line) for line in path.read_text().splitlines()]
    return [(e["what"], e["new"], e["cause"]) for e in events if e.get("what", "").startswith("zone_")]


def test_emulator_and_runtime_give_the_in_process_zone_transitions(tmp_path: Path) -> None:
    walk = CONFIGS / "scenarios" / "walk_through.yaml"
    addresses = [f"scanners.{i}.psenscan.ip={ip}" for i, ip in enumerate(SCANNER_IPS)]
    sets = [arg for a in addresses for arg in ("--set", a)]
    emulator = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "plc_runtime.app.cli",
            "scanner-emulator",
            str(CONFIGS / "cell.yaml"),
            "--scenario",
            str(walk),
            "--duration",
            "40",
            *sets,
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    daemon = None
    try:
        assert emulator.stdout is not None
        lines = [emulator.stdout.readline() for _ in range(3)]
        assert lines[0].startswith(
            f"scanner_left: PSENscan at {SCANNER_IPS[0]}, control port 3000, data port 2000"
        )
        assert lines[1].startswith(f"scanner_right: PSENscan at {SCANNER_IPS[1]}")
        network = [arg for i in (0, 1) for arg in ("--set", f"scanners.{i}.type=psenscan")]
        # a wide margin on a shared machine: a UDP frame up to 1 s old still counts (default 0.15 s)
        network += ["--set", "safety.max_frame_age_s=1.0"]
        daemon = DaemonProcess(tmp_path, str(CONFIGS / "cell.yaml"), "--duration", "18.5", *sets, *network)
        poll(lambda: daemon.proc.poll() is not None, timeout_s=60.0, interval_s=0.2, what="the daemon's end")
        code, _out, err = daemon.stop()
        assert code == 0, err
    finally:
        if daemon is not None and daemon.proc.poll() is None:
            daemon.proc.kill()
            daemon.proc.communicate()
        emulator.terminate()
        emulator.communicate(timeout=10)
    live = _zones(daemon.journal)
    # the in-process scanners afterwards (run beside the live pair, it starves them on 2 cores)
    scenario, cfg = load_with_cell(walk, ["duration_s=18.5"])
    simulated = simulate(scenario, cfg, tmp_path / "sim", robot=standin_robot, write_trace=False)
    assert live == _zones(simulated.journal_path)
    assert ("zone_left", "danger", "scanner_left.protective_field") in live
