"""A small study on a Dask LocalCluster and on the local pool: the same bytes; and pfl, in the
same study, never stops for the operator who walks into the protective fields."""

from __future__ import annotations

import io
from pathlib import Path

import pytest

from plc_runtime.config.schema import ConfigError
from plc_runtime.study.cluster import local_workers
from plc_runtime.study.publish import publish
from plc_runtime.study.recording import read_run
from plc_runtime.study.study import Study, run_study

pytest.importorskip("distributed")

DATA = Path(__file__).resolve().parents[1] / "data"
OUTPUTS = ("kpi.csv", "paired.csv", "bottleneck.csv")


def _files(folder: Path) -> dict[str, bytes]:
    """The tables, kpi.md and every run's files (the figures are drawn from these)."""
    return {
        str(p.relative_to(folder)): p.read_bytes()
        for p in sorted(folder.rglob("*"))
        if p.is_file() and (p.name in (*OUTPUTS, "kpi.md") or "runs" in p.relative_to(folder).parts)
    }


def test_a_local_cluster_and_the_pool_write_the_same_bytes_and_pfl_never_stops(tmp_path: Path) -> None:
    results = {}
    for name, scheduler, jobs in (("pool", "", 1), ("dask", "local:1", 0)):
        spec = Study(
            scenario=str(DATA / "kpi_short.yaml"), modes=("pfl",), units=1, runs=1,
            out=str(tmp_path / name), jobs=jobs, scheduler=scheduler,
        )  # fmt: skip
        result = run_study(spec, io.StringIO(), show_progress=False)
        publish(result, "plc-runtime kpi tests/data/kpi_short.yaml", None)
        results[name] = result
    pool, dask = _files(tmp_path / "pool"), _files(tmp_path / "dask")
    assert set(OUTPUTS) <= set(pool) and any(name.endswith("robot.csv.gz") for name in pool)
    assert pool == dask

    (point,) = results["pool"].points
    (pfl,) = point.runs["pfl"]
    record = read_run(point.run_folders["pfl"][0])
    assert any(2 in row.zones for row in record.rows)  # the operator stood in a protective field
    assert pfl.stops == () and pfl.levels.stopped_s == 0.0
    assert min(row.speed_scaling for row in record.rows) > 0.0


def test_a_bad_local_scheduler_is_a_named_problem() -> None:
    assert local_workers("tcp://10.0.0.5:8786") is None and local_workers("local:3") == 3
    with pytest.raises(ConfigError, match="local:N needs a number of workers"):
        local_workers("local:zero")
