"""Independent runs on dask.distributed: convergence studies and scene refinement levels.

    growthref converge --all [--quick] [--only NAME ...] [--workers N | --scheduler ADDR]
                       [--json PATH]

``run_studies(names, quick, scheduler=..., workers=...)`` runs each study as one task:
serially in this process when neither is given; on a ``LocalCluster`` of ``workers``
single-threaded worker processes with ``scheduler="local"`` (the default when ``workers``
is given); or on an existing cluster at ``scheduler="tcp://HOST:PORT"`` (started with
``dask scheduler`` and ``dask worker tcp://HOST:PORT --nthreads 1``, each worker with
``OMP_NUM_THREADS=1`` and this package installed). A task returns the study's JSON
record; the records do not depend on where a study ran (a study is deterministic and
single-threaded), which the test suite checks by running a set both ways. The order of
the records is the order of ``names``.
"""

from __future__ import annotations

import contextlib
import os
import time
from collections.abc import Iterable


def run_one_study(name: str, quick: bool) -> dict:
    """One study's record (``StudyResult.to_json``) with its wall time and the host that
    ran it (a dask task; also the serial path)."""
    import socket

    from verification.convergence import load_studies

    t0 = time.perf_counter()
    result = load_studies()[name].run(quick)
    rec = result.to_json()
    rec["run"] = {"wall_s": time.perf_counter() - t0, "host": socket.gethostname(),
                  "pid": os.getpid()}
    return rec


@contextlib.contextmanager
def client_for(scheduler: str | None, workers: int | None):
    """A dask Client for ``scheduler`` ("local" or an address), or None for serial."""
    if scheduler is None and workers is None:
        yield None
        return
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise RuntimeError("dask.distributed is not installed: pip install "
                           "'growthref[distributed]'") from None
    if scheduler in (None, "local"):
        n = int(workers or os.cpu_count() or 1)
        if n < 1:
            raise ValueError(f"workers must be >= 1, got {n}")
        env = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
        with LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                          dashboard_address=None, env=env) as cluster, \
                Client(cluster) as client:
            yield client
    else:
        with Client(scheduler) as client:
            yield client


def map_tasks(fn, jobs: list[tuple], *, scheduler: str | None = None,
              workers: int | None = None, keys: list[str] | None = None,
              done=None) -> tuple[list, dict]:
    """``[fn(*job) for job in jobs]``, serially here or as dask tasks (:func:`client_for`);
    ``done(i, result)`` is called as each job completes (in order when serial, as they
    finish on a cluster). Returns the results in the order of ``jobs`` and where they ran
    ({"scheduler", "workers"}). ``keys``: the tasks' names on the cluster."""
    results: dict[int, object] = {}
    with client_for(scheduler, workers) as client:
        if client is None:
            for i, job in enumerate(jobs):
                results[i] = fn(*job)
                if done:
                    done(i, results[i])
            where = {"scheduler": None, "workers": 1}
        else:
            from distributed import as_completed

            futures = {client.submit(fn, *job, pure=False,
                                     **({"key": keys[i]} if keys else {})): i
                       for i, job in enumerate(jobs)}
            for fut in as_completed(futures):
                i = futures[fut]
                results[i] = fut.result()
                if done:
                    done(i, results[i])
            where = {"scheduler": scheduler or "local",
                     "workers": len(client.scheduler_info()["workers"])}
    return [results[i] for i in range(len(jobs))], where


def run_studies(names: Iterable[str], quick: bool, *, scheduler: str | None = None,
                workers: int | None = None, progress=None) -> dict:
    """Run the studies (module docstring); returns {"studies": [records], "passed",
    "execution": {...}}. ``progress(name, record)`` is called as each completes."""
    names = list(names)
    t0 = time.perf_counter()
    records, where = map_tasks(
        run_one_study, [(n, quick) for n in names], scheduler=scheduler, workers=workers,
        keys=[f"study-{n}-{quick}" for n in names],
        done=(lambda i, rec: progress(names[i], rec)) if progress else None)
    return {"studies": records, "passed": all(r["passed"] for r in records),
            "execution": {**where, "wall_s": time.perf_counter() - t0}}


def comparable(record: dict) -> dict:
    """A study record without what legitimately differs between two runs (wall times,
    host, provenance time stamps)."""
    out = {k: v for k, v in record.items() if k not in ("run", "provenance")}
    out["levels"] = [{k: v for k, v in lv.items() if k != "wall_s"}
                     for lv in record.get("levels", [])]
    return out
