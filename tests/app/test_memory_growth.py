"""What keeps the daemon's memory flat in a soak: the bounded robot-client output, the full collection
that empties CPython's free lists, and the memstats sampler that found both (docs/PERFORMANCE.md)."""

from __future__ import annotations

import asyncio
import dataclasses
import gc
import subprocess
import sys
import time
from pathlib import Path

import pytest

from plc_runtime.app import memstats
from plc_runtime.app.collector import CollectorStats, collect_every
from plc_runtime.app.robot_process import LINES_KEPT, LINK_LINES_KEPT, RobotProcess


def _read_from(process: RobotProcess, script: str) -> None:
    """Feed ``process`` the output of a real child (the robot client's own lines, as many as a long run)."""
    process._proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    process._read()
    process._proc.wait(10)


def test_the_robot_clients_output_is_kept_bounded_and_its_summary_survives() -> None:
    process = RobotProcess("cell.yaml")
    _read_from(
        process,
        "for i in range(5000): print(f't {i:7.2f} s  tcp (0.1, 0.2, 0.3) m  quadrant left')\n"
        "print('robot steps 123, 10.0 s of arm time; parts sorted 4, units done 1')\n"
        "print('time at each speed level: full 10.0 s')",
    )
    assert len(process.lines) == LINES_KEPT
    assert process.summary_lines() == [
        "robot steps 123, 10.0 s of arm time; parts sorted 4, units done 1",
        "time at each speed level: full 10.0 s",
    ]


def test_without_a_summary_the_last_link_lines_are_reported(capsys: pytest.CaptureFixture[str]) -> None:
    process = RobotProcess("cell.yaml")
    _read_from(
        process,
        "for i in range(100):\n"
        "    print(f'link lost: timeout {i}; arm stopped (category 1) and held')\n"
        "    for _ in range(50): print('t 1.00 s  status')",
    )
    lines = process.summary_lines()
    assert len(lines) == LINK_LINES_KEPT
    assert lines[-1] == "link lost: timeout 99; arm stopped (category 1) and held"
    assert "robot client: link lost: timeout 0" in capsys.readouterr().err  # relayed as it happened


@dataclasses.dataclass
class _Five:
    a: int = 0
    b: int = 0
    c: int = 0
    d: int = 0
    e: int = 0


def _allocated() -> int:
    return memstats.pymalloc_figures(memstats.malloc_stats_text())["# bytes in allocated blocks"]


@pytest.mark.skipif(sys.version_info[:2] != (3, 11), reason="free-list sizes of CPython 3.11")
def test_dataclass_fields_fill_a_tuple_free_list_that_a_full_collection_empties() -> None:
    """The mechanism of the soak's growth (app/collector.py): each ``fields()`` parks a tuple in a
    free list until a full collection; 1500 calls keep about 1500 x 80 bytes allocated."""
    instance = _Five()
    _allocated()  # its own first call compiles patterns
    gc.collect()
    before = _allocated()
    for _ in range(1500):
        dataclasses.fields(instance)
    filled = _allocated()
    gc.collect()
    emptied = _allocated()
    assert filled - before > 1000 * 64
    assert filled - emptied > 1000 * 64


async def test_the_collector_runs_full_collections_until_cancelled() -> None:
    stats = CollectorStats()
    full_before = gc.get_stats()[2]["collections"]
    task = asyncio.ensure_future(collect_every(stats, interval_s=0.01))
    deadline = time.monotonic() + 10.0
    while stats.collections < 3 and time.monotonic() < deadline:
        await asyncio.sleep(0.01)
    task.cancel()
    with pytest.raises(asyncio.CancelledError):
        await task
    assert stats.collections >= 3
    assert gc.get_stats()[2]["collections"] >= full_before + 3
    assert 0 < stats.max_pause_ns < 10e9


def test_memstats_writes_blocks_with_the_allocator_and_collector_figures(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "memstats.txt"
    monkeypatch.setenv(memstats.ENV, f"0.05:{path}")
    sampler = memstats.start_from_env()
    assert sampler is not None
    deadline = time.monotonic() + 20.0
    try:
        while time.monotonic() < deadline and (not path.exists() or path.read_text().count("\n## ") < 3):
            time.sleep(0.05)
    finally:
        sampler.stop()
    text = path.read_text()
    assert text.count("\n## ") >= 3
    assert "VmRSS" in text and "gc counts" in text and "bytes in allocated blocks" in text
    assert "pymalloc blocks in use since the first block" in text


class _Holder:
    def __init__(self) -> None:
        self.kept: list[int] = []


def test_the_walk_finds_a_growing_container_and_its_holder() -> None:
    holder = _Holder()
    gc.freeze()  # the daemon's start-up objects are frozen: the walk must see them too
    try:
        before = memstats.container_sizes()
        holder.kept.extend(range(1000))
        after = memstats.container_sizes()
        key = id(holder.kept)
        assert before[key] == ("list", 0) and after[key] == ("list", 1000)
        assert "_Holder" in memstats.owner(key) or "kept" in memstats.owner(key)
    finally:
        gc.unfreeze()


@pytest.mark.parametrize("spec", ["x", "0", "-1:out.txt"])
def test_memstats_refuses_a_bad_spec(spec: str, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(memstats.ENV, spec)
    with pytest.raises(ValueError, match=memstats.ENV):
        memstats.start_from_env()
