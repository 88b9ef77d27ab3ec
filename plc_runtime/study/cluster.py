"""The study's runs on a Dask distributed cluster (``kpi --scheduler ADDRESS`` or ``local:N``).

``ADDRESS`` (``tcp://host:8786``) is a running ``dask scheduler`` with its ``dask worker``s;
``local:N`` starts a ``LocalCluster`` of N single-threaded worker processes for the study and
stops it after. Each run is ``study.execute(spec)``, a pure function of its spec (seed, configs,
folder), so the outcomes are the same as the local pool's; they come back in spec order. The
workers write the run folders, so on several machines ``--out`` must be a path every worker sees
(a shared file system). dask.distributed is the optional ``cluster`` extra.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Sequence
from typing import Any, TypeVar

from plc_runtime.config.schema import ConfigError

Spec = TypeVar("Spec")
Outcome = TypeVar("Outcome")
LOCAL_PREFIX = "local:"


def local_workers(address: str) -> int | None:
    """N of ``local:N``, None for a scheduler address; ConfigError for a bad ``local:``."""
    if not address.startswith(LOCAL_PREFIX):
        return None
    text = address[len(LOCAL_PREFIX) :]
    if not text.isdigit() or int(text) < 1:
        raise ConfigError([f"--scheduler {address}: local:N needs a number of workers N >= 1"])
    return int(text)


def run_on_cluster(
    execute: Callable[[Spec], Outcome],
    specs: Sequence[Spec],
    address: str,
    report: Callable[[int, int, float, bool], None] | None = None,
) -> list[Outcome]:
    """Every spec through ``execute`` on the cluster; the outcomes in the order of ``specs``."""
    try:
        dask: Any = importlib.import_module("distributed")  # untyped: used through Any
    except ImportError:
        raise ConfigError(
            [f"--scheduler {address}: needs dask.distributed, which the 'cluster' extra installs"]
        ) from None
    workers = local_workers(address)
    cluster: Any = None
    try:
        if workers is not None:
            cluster = dask.LocalCluster(
                n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None
            )
            client = dask.Client(cluster)
        else:
            client = dask.Client(address, timeout="30s")
    except (OSError, TimeoutError, ValueError) as exc:
        if cluster is not None:
            cluster.close()
        raise ConfigError([f"--scheduler {address}: cannot reach the scheduler: {exc}"]) from None
    try:
        futures = client.map(execute, list(specs), pure=False)
        position = {future.key: i for i, future in enumerate(futures)}
        outcomes: list[Any] = [None] * len(futures)
        for future in dask.as_completed(futures):
            i = position[future.key]
            outcomes[i] = future.result()
            if report is not None:
                kpi = getattr(outcomes[i], "kpi", None)
                units = kpi.units_done + kpi.warmup_units if kpi is not None else 0
                simulated_s = getattr(outcomes[i], "simulated_s", 0.0)
                report(getattr(outcomes[i], "index", i), units, simulated_s, True)
        return outcomes
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
