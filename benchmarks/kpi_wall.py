"""Wall time of ``plc-runtime kpi`` on the shipped study scenario (stent_gun_kpi.yaml).

Rows, all in one run on the same machine, each the whole command as a user runs it (a fresh
process: imports, the three modes' runs, tables, figures, report.html):

- ``3 modes x 3 units x 2 runs``: on every core (the default ``--jobs 0``); target < 5 min on a
  2-core machine;
- baseline ``..., --jobs 1``: the same study on one worker, so the ratio is what the cores buy;
- ``3 modes x 10 units x 5 runs``: the large study (reported, no target; skip with ``--small``).

Each row also gives the simulated time over the wall time (the study's speed as a multiple of
real time) from the command's own closing line.
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from benchmarks.common import machine, table  # noqa: E402

SCENARIO = ROOT / "configs" / "scenarios" / "stent_gun_kpi.yaml"
TARGET_S = 300.0
CLOSING = re.compile(r"(\d+) runs, (\d+) s simulated in ([\d.]+) s")


def run_study(units: int, runs: int, jobs: int) -> tuple[float, float, int]:
    """(wall s, simulated s, runs) of one ``plc-runtime kpi`` process."""
    with tempfile.TemporaryDirectory() as out:
        started = time.perf_counter()
        done = subprocess.run(
            [sys.executable, "-m", "plc_runtime.app.cli", "kpi", str(SCENARIO), "--units", str(units),
             "--runs", str(runs), "--jobs", str(jobs), "--out", out, "--no-progress"],
            capture_output=True, text=True, cwd=ROOT, check=False,
        )
        wall_s = time.perf_counter() - started
    if done.returncode != 0:
        raise SystemExit(f"plc-runtime kpi failed ({done.returncode}):\n{done.stderr}")
    found = CLOSING.search(done.stdout)
    if found is None:
        raise SystemExit(f"plc-runtime kpi printed no closing line:\n{done.stdout}")
    return wall_s, float(found.group(2)), int(found.group(1))


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--small", action="store_true", help="skip the 3 x 10 x 5 study")
    args, _ = parser.parse_known_args()  # make bench passes its arguments to every script
    studies = [("3 modes x 3 units x 2 runs", 3, 2, 0), ("baseline: the same, --jobs 1", 3, 2, 1)]
    if not args.small:
        studies.append(("3 modes x 10 units x 5 runs", 10, 5, 0))
    rows, parallel_s, serial_s = [], 0.0, 0.0
    for label, units, runs, jobs in studies:
        wall_s, simulated_s, count = run_study(units, runs, jobs)
        if (units, runs, jobs) == (3, 2, 0):
            parallel_s = wall_s
        if jobs == 1:
            serial_s = wall_s
        target = f"< {TARGET_S:.0f} s" if (units, runs, jobs) == (3, 2, 0) else ""
        rows.append([label, count, simulated_s, wall_s, simulated_s / wall_s, target])
    print(f"machine: {machine()}")
    print(f"plc-runtime kpi {SCENARIO.relative_to(ROOT)}, wall time of the whole command")
    print(table(["study", "runs", "simulated s", "wall s", "x real time", "target"], rows))
    print(f"every core against one worker: {serial_s / parallel_s:.2f}x faster")


if __name__ == "__main__":
    main()
