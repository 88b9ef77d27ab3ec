"""``make test``: the whole suite in two pytest processes at once, and one exit code.

- The wall-clock tests (daemons, real sockets, real-time streams) run in one process at normal
  priority, one after the other: two daemons side by side take SCHED_FIFO and starve each other's
  clients on two cores (docs/PERFORMANCE.md, "Suite").
- The virtual-time tests (``tests/conftest.py``, ``VIRTUAL_TIME``: simulations, studies, the
  program's property tests) run beside them on pytest-xdist workers at ``SCHED_IDLE`` (nice 19
  where that is refused), so they take only the CPU the wall-clock tests leave: most of it,
  since those mostly wait on time.

The virtual-time run's output is printed after the wall-clock run's; the exit code is the first
failure of the two (an empty selection in one of them is not a failure). Arguments are passed
to both (``PYTEST_ADDOPTS`` works as usual).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
NO_TESTS = 5  # pytest's exit code when its selection is empty (e.g. a path with one kind only)


def _background() -> None:
    """In the child before exec: the lowest CPU priority the kernel gives."""
    try:
        os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))
    except (AttributeError, OSError):
        os.nice(19)


def main(argv: list[str]) -> int:
    pytest = [sys.executable, "-m", "pytest", "-q", *argv]
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    workers = str(max(1, cores or 1))
    with tempfile.TemporaryFile("w+", encoding="utf-8") as log:
        virtual = subprocess.Popen(
            [*pytest, "-m", "virtual_time", "-n", workers, "--dist", "loadfile", "-p", "no:cacheprovider"],
            cwd=ROOT, stdout=log, stderr=subprocess.STDOUT, preexec_fn=_background,
        )  # fmt: skip
        print("== wall-clock tests (one at a time; the virtual-time tests run beside them)", flush=True)
        wall = subprocess.call([*pytest, "-m", "not virtual_time"], cwd=ROOT)
        virtual_code = virtual.wait()
        log.seek(0)
        priority = "SCHED_IDLE" if hasattr(os, "SCHED_IDLE") else "nice 19"
        print(f"== virtual-time tests ({workers} pytest-xdist workers, {priority})", flush=True)
        sys.stdout.write(log.read())
    print(f"== wall-clock tests exit {wall}, virtual-time tests exit {virtual_code}")
    failed = [code for code in (wall, virtual_code) if code not in (0, NO_TESTS)]
    return failed[0] if failed else (NO_TESTS if wall == virtual_code == NO_TESTS else 0)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
