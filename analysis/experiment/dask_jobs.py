"""Jobs on a Dask cluster: the chunks of an experiment (:func:`run_dask`) and the tasks of
any other sweep (:func:`map_dask`), submitted as futures and collected as they complete.

This process still plans, locks, stores and counts every chunk (the workers get no store
path and write no file); on any exception, Ctrl-C included, the futures left are cancelled.
``distributed`` is imported only when a job is submitted.
"""

from __future__ import annotations

import uuid
from dataclasses import replace

from analysis.experiment.chunks import ChunkTask
from analysis.experiment.layout_cache import solve_layout_job
from analysis.experiment.processes import sigint_blocked

__all__ = ["dask_key", "run_dask", "map_dask", "cancel_all"]


def dask_key(*parts) -> str:
    """A unique Dask key that names the job (dashboard, logs)."""
    return "-".join(["swarmbarrier", *map(str, parts), uuid.uuid4().hex[:12]])


def run_dask(batch, ready: list[ChunkTask], unsolved: list, client) -> None:
    """Layout solves and chunks of one :class:`~analysis.experiment.execution.Round` as
    futures on ``client``'s cluster, collected with ``as_completed`` (a cell's chunks are
    added once its layout is back) and handed to ``batch`` as they complete."""
    from distributed import as_completed

    cfg = batch.cfg
    futures: dict = {}

    def submit(fn, *args, what, key, priority):
        fut = client.submit(fn, *args, key=key, pure=False, priority=priority)
        futures[fut] = what
        return fut

    def submit_chunk(task: ChunkTask):
        # the worker needs no store path; longest chunks first, as in the pool
        return submit(cfg.run_chunk, replace(task, path=None), what=task,
                      key=dask_key("chunk", task.algorithm.value, task.n, task.start),
                      priority=task.n * (task.stop - task.start))

    try:
        for a, n in unsolved:  # the NLPs first: their chunks wait for them
            submit(solve_layout_job, a, n, cfg.scenario, cfg.seed, what=(a, n),
                   key=dask_key("layout", a.value, n), priority=1 << 40)
        for task in ready:
            submit_chunk(task)
        done = as_completed(list(futures), loop=client.loop)
        for fut in done:
            what = futures.pop(fut)
            got = fut.result()
            if isinstance(what, ChunkTask):
                batch.finish(what, got)
                continue
            for task in batch.layout_done(what, got):
                done.add(submit_chunk(task))
    except BaseException:
        cancel_all(client, futures)
        raise


def map_dask(fn, tasks: list, client, done) -> None:
    """``done(i, fn(tasks[i]))`` for every task, ``fn`` run on ``client``'s cluster and
    ``done`` called here in completion order."""
    from distributed import as_completed

    name = getattr(fn, "__name__", "job")
    futures = {client.submit(fn, task, key=dask_key(name, i), pure=False): i
               for i, task in enumerate(tasks)}
    try:
        for fut in as_completed(list(futures), loop=client.loop):
            i = futures.pop(fut)
            done(i, fut.result())
    except BaseException:
        cancel_all(client, futures)
        raise


def cancel_all(client, futures: dict) -> None:
    """Cancel every Dask future still pending (Ctrl-C held back while it runs)."""
    with sigint_blocked():
        if futures:
            client.cancel(list(futures), force=True)
        futures.clear()
