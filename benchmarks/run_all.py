"""`make bench`: run every benchmark script in turn and print its table.

Each script can also run alone (``python benchmarks/<name>.py --help``). Figures go into
docs/PERFORMANCE.md by hand, with the machine line each script prints.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
ORDER = ["scan_lateness.py"]


def main() -> int:
    failed = 0
    scripts = ORDER + sorted(
        p.name for p in HERE.glob("*.py") if p.name not in [*ORDER, "run_all.py", "common.py", "__init__.py"]
    )
    for name in scripts:
        print(f"\n## {name}\n", flush=True)
        result = subprocess.run([sys.executable, str(HERE / name), *sys.argv[1:]], cwd=HERE.parent)
        failed += result.returncode != 0
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
