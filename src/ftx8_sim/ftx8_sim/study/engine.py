"""Where the runs of a study execute: Dask distributed (the default), or a plain process pool.

Dask distributed (``dask.distributed``): without ``scheduler`` a ``LocalCluster`` of ``workers``
single-threaded worker processes on this machine; with ``scheduler`` (``tcp://HOST:PORT``, or the
path of a ``dask scheduler --scheduler-file`` JSON) the study's client connects to a running
cluster and uses its workers (``workers`` is then ignored). Every run is one task; the nominal
config snapshot is scattered once to every worker, not sent with each task. Results come back as
they finish (:meth:`Engine.map_unordered`); their order is never used for anything but progress.

``backend="pool"``: a fork-based ``multiprocessing`` pool on this machine, the reference the engine's
overhead is measured against (``scripts/bench/bench_montecarlo.py``). ``warm`` (a function) runs once in
every Dask worker at the start (in the parent before a pool forks): the imports, and the compiled
code, are loaded before the first run.
"""
from __future__ import annotations

import logging
import multiprocessing as mp
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator

__all__ = ["Engine", "BACKENDS"]

BACKENDS = ("dask", "pool")

_POOL_CTX: Any = None
_POOL_FN: Callable | None = None


def _pool_init(fn, ctx):
    global _POOL_CTX, _POOL_FN
    _POOL_FN, _POOL_CTX = fn, ctx


def _pool_call(task):
    try:
        return task, _POOL_FN(task, _POOL_CTX), None
    except BaseException as exc:  # noqa: BLE001 - reported per task
        return task, None, exc


class Engine:
    """Context manager: ``with Engine(workers=2) as eng: for task, result, exc in eng.map_unordered(fn, tasks, ctx)``.

    ``result`` is ``fn(task, ctx)``; ``exc`` an exception the engine saw instead (a worker that died,
    a task that could not be sent), never raised, so one bad task does not stop the others.
    """

    def __init__(self, workers: int = 2, scheduler: str | None = None, backend: str = "dask",
                 key_prefix: str = "ftx8-run", warm: Callable[[], Any] | None = None):
        if backend not in BACKENDS:
            raise ValueError(f"backend {backend!r}: expected one of {list(BACKENDS)}")
        if scheduler is not None and backend != "dask":
            raise ValueError("a scheduler address needs the dask backend")
        if workers < 1:
            raise ValueError(f"workers = {workers!r}: must be >= 1")
        self.workers, self.scheduler, self.backend, self.key_prefix = workers, scheduler, backend, key_prefix
        self.warm = warm
        self.client = self.cluster = self.pool = None

    # ---------------------------------------------------------------------------------- start/stop
    def __enter__(self) -> "Engine":
        if self.backend == "pool":
            return self
        # dask/distributed (heavy) only for the dask backend: the process pool runs without them
        import dask.config
        from distributed import Client, LocalCluster

        if self.scheduler is None:
            # the workers' statistical profiler samples the running thread's stack every 10 ms: for
            # pure-Python runs it costs a large share of each run (bench_montecarlo.py), so it is off
            with dask.config.set({"distributed.worker.profile.enabled": False}):
                self.cluster = LocalCluster(n_workers=self.workers, threads_per_worker=1, processes=True,
                                            dashboard_address=":0", memory_limit=0, silence_logs=logging.ERROR)
            self.client = Client(self.cluster)
            self.client.wait_for_workers(self.workers, timeout=120)
        elif self.scheduler.endswith(".json") and Path(self.scheduler).is_file():
            self.client = Client(scheduler_file=self.scheduler, timeout="30s")
        else:
            self.client = Client(self.scheduler, timeout="30s")
        if self.warm is not None:  # imports (and compiled code) loaded in every worker before the clock of the runs
            self.client.run(self.warm)
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        if self.pool is not None:
            self.pool.terminate()
            self.pool.join()
            self.pool = None
        if self.client is not None:
            self.client.close()
            self.client = None
        if self.cluster is not None:
            self.cluster.close()
            self.cluster = None

    @property
    def n_workers(self) -> int:
        if self.client is None:
            return self.workers
        return len(self.client.scheduler_info(n_workers=-1)["workers"])

    def describe(self) -> str:
        if self.backend == "pool":
            return f"process pool, {self.workers} workers"
        where = f"scheduler {self.scheduler}" if self.scheduler else "LocalCluster"
        return f"Dask distributed, {where}, {self.n_workers} workers"

    # ---------------------------------------------------------------------------------------- map
    def map_unordered(self, fn: Callable, tasks: Iterable[dict], ctx: Any) -> Iterator[tuple[dict, Any, BaseException | None]]:
        tasks = list(tasks)
        if not tasks:
            return
        if self.backend == "pool":
            yield from self._map_pool(fn, tasks, ctx)
        else:
            yield from self._map_dask(fn, tasks, ctx)

    def _map_pool(self, fn, tasks, ctx):
        if self.warm is not None:  # forked workers inherit what the parent imported
            self.warm()
        self.pool = mp.get_context("fork").Pool(min(self.workers, len(tasks)), initializer=_pool_init,
                                                initargs=(fn, ctx))
        try:
            yield from self.pool.imap_unordered(_pool_call, tasks, chunksize=1)
            self.pool.close()
            self.pool.join()
        finally:
            if self.pool is not None:
                self.pool.terminate()
                self.pool.join()
                self.pool = None

    def _map_dask(self, fn, tasks, ctx):
        from distributed import as_completed  # lazily: see __enter__

        client = self.client
        ctx_f = client.scatter(ctx, broadcast=True, hash=False)
        futs = {}
        for t in tasks:
            f = client.submit(fn, t, ctx_f, key=f"{self.key_prefix}-{t['run']}", pure=False, retries=0)
            futs[f.key] = (f, t)
        try:
            for f in as_completed([f for f, _ in futs.values()]):
                t = futs.pop(f.key)[1]
                try:
                    res, exc = f.result(), None
                except BaseException as e:  # noqa: BLE001 - a dead worker, a pickling error: per task
                    if isinstance(e, KeyboardInterrupt):
                        raise
                    res, exc = None, e
                f.release()
                yield t, res, exc
        finally:
            if futs:
                client.cancel([f for f, _ in futs.values()], force=True)
