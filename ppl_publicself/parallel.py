"""Independent, seeded tasks run in this process or on a Dask cluster.

A sweep (the simulated-observer study, ``compare``'s posteriors, a fit's grid, the seed-spread
benchmark) is a list of tasks, each a picklable function of its own arguments with its seeds
inside them. :func:`map_tasks` runs them

* here, one after another (``workers=None`` and ``scheduler=None``, the default; Dask is not
  imported),
* on a ``distributed.LocalCluster`` of ``workers`` processes on this machine (127.0.0.1, one
  thread each), or
* on an existing cluster (``scheduler="tcp://host:8786"``, or the path of a scheduler file
  written by ``dask scheduler --scheduler-file``),

and returns their results **in input order**. Since every task carries its seeds, the results
do not depend on the worker count or on which worker ran what: the output files are the same
bytes (tested). A worker that dies has its tasks run again elsewhere (Dask reschedules what a lost
worker held; ``retries`` more attempts are allowed for a task that raised); a progress bar counts
finished tasks; the dashboard link is printed when Dask's dashboard is available; Ctrl-C cancels
the tasks and closes the cluster, and the command's output writer leaves an earlier result as it
was.

>>> from ppl_publicself.parallel import map_tasks
>>> map_tasks(pow, [(2, 3), (3, 2)], star=True)
[8, 9]
"""

from __future__ import annotations

import contextlib
import os
import sys
from typing import Any, Callable, Iterable, Sequence

from .errors import InputError

__all__ = ["map_tasks", "check_cluster", "cluster_client", "client_for"]

#: most worker processes a local cluster may start
MAX_WORKERS = 256


def check_cluster(workers=None, scheduler=None, *, field_workers: str = "workers",
                  field_scheduler: str = "scheduler") -> tuple[int | None, str | None]:
    """``(workers, scheduler)`` checked: a whole number of local worker processes from 1 to
    256, or a scheduler address (``tcp://host:port``) or an existing scheduler file; not both."""
    if workers is not None and scheduler is not None:
        raise InputError(field_workers, workers, f"either {field_workers} (a local cluster of that many processes) or "
                         f"{field_scheduler} (an existing cluster), not both")
    if workers is not None:
        if isinstance(workers, bool) or not isinstance(workers, int) and not hasattr(workers, "__index__") \
                or not 1 <= int(workers) <= MAX_WORKERS:
            raise InputError(field_workers, workers, f"a whole number of worker processes from 1 to {MAX_WORKERS}")
        workers = int(workers)
    if scheduler is not None:
        text = str(scheduler).strip() if isinstance(scheduler, (str, os.PathLike)) else None
        if not text:
            raise InputError(field_scheduler, scheduler, "a scheduler address such as tcp://127.0.0.1:8786, or the path "
                             "of a scheduler file (dask scheduler --scheduler-file FILE)")
        if "://" not in text and not os.path.isfile(text):
            if ":" in text and text.rsplit(":", 1)[1].isdigit():
                text = "tcp://" + text
            else:
                raise InputError(field_scheduler, scheduler, "a scheduler address such as tcp://127.0.0.1:8786, or an "
                                 "existing scheduler file (no such file)")
        scheduler = text
    return workers, scheduler


@contextlib.contextmanager
def cluster_client(workers: int | None = None, scheduler: str | None = None, *, quiet: bool = False):
    """A ``distributed.Client`` on a new local cluster of ``workers`` processes (closed on exit)
    or on the cluster at ``scheduler``; prints the dashboard link where there is one."""
    import logging

    from distributed import Client, LocalCluster

    workers, scheduler = check_cluster(workers, scheduler)
    cluster = None
    try:
        if scheduler is not None:
            client = _connect(scheduler)
        else:
            import dask

            dash = ":0" if _has_dashboard() else None
            # Dask's default MALLOC_TRIM_THRESHOLD_=65536 makes glibc hand every freed block back at
            # once; the engines allocate and free many small tensors per step, which then run slower
            from .output import _interrupts_held

            # a Ctrl-C while the cluster starts is held and raised once it is up (Dask's start-up
            # could otherwise lose it, and the sweep would run on to the end)
            with _interrupts_held() as caught:
                with dask.config.set({"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None}):
                    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                                           dashboard_address=dash, silence_logs=logging.ERROR,
                                           worker_dashboard_address=None)
                client = Client(cluster)
            if caught:
                client.close()
                raise KeyboardInterrupt
        if not quiet:
            link = getattr(client, "dashboard_link", None) if _has_dashboard() else None
            where = f"{len(client.scheduler_info(n_workers=-1).get('workers', {}))} workers at {client.scheduler.address}"
            print(f"dask: {where}" + (f"; dashboard {link}" if link else " (pip install bokeh for the dashboard)"),
                  file=sys.stderr)
        try:
            yield client
        finally:
            client.close()
    finally:
        if cluster is not None:
            cluster.close()


@contextlib.contextmanager
def client_for(workers: int | None = None, scheduler: str | None = None, client=None, *, quiet: bool = False):
    """What a sweep runs on: ``client`` if one is given; else a client on a new local cluster of
    ``workers`` processes or on the cluster at ``scheduler`` (closed on exit); else ``None`` (this
    process). The settings are checked first."""
    workers, scheduler = check_cluster(workers, scheduler)
    if client is not None or (workers is None and scheduler is None):
        yield client
        return
    with cluster_client(workers, scheduler, quiet=quiet) as c:
        yield c


def _connect(scheduler: str, wait_s: float = 60.0):
    """A client on the cluster at ``scheduler`` (an address or a scheduler file) that has at
    least one worker (waited for up to ``wait_s``): a clear error otherwise, not a hang."""
    import json

    from distributed import Client

    how = "start one with `dask scheduler` and workers with `dask worker ADDRESS`"
    if os.path.isfile(scheduler):
        try:
            with open(scheduler, encoding="utf-8") as fh:
                address = json.load(fh)["address"]
            if not isinstance(address, str):
                raise TypeError(address)
        except (OSError, ValueError, KeyError, TypeError) as e:
            raise InputError("--scheduler", scheduler, f"a scheduler file as `dask scheduler --scheduler-file` writes "
                             f"(JSON with an address; this one: {type(e).__name__}: {e})") from None
    else:
        address = scheduler
    try:
        client = Client(address, timeout="20s")
    except (OSError, TimeoutError, ValueError) as e:
        raise InputError("--scheduler", scheduler, f"a running Dask scheduler ({type(e).__name__}: {e}); {how}") from None
    try:
        client.wait_for_workers(1, timeout=wait_s)
    except TimeoutError:
        client.close()
        raise InputError("--scheduler", scheduler, f"a cluster with workers: none joined within {wait_s:g} s; {how}") \
            from None
    return client


def _has_dashboard() -> bool:
    import importlib.util

    return importlib.util.find_spec("bokeh") is not None


def _call(fn, args, star):
    """One task, on one thread (as the engines run), in a worker or here."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        return fn(*args) if star else fn(args)
    finally:
        torch.set_num_threads(threads)


def map_tasks(fn: Callable, tasks: Iterable, *, workers: int | None = None, scheduler: str | None = None,
              client=None, star: bool = False, desc: str = "tasks", progress: bool = True,
              retries: int = 2, cost: Sequence[float] | None = None,
              on_done: Callable[[int, Any], None] | None = None) -> list[Any]:
    """``[fn(t) for t in tasks]`` (``fn(*t)`` with ``star=True``), in input order, here or on a
    Dask cluster (see the module's docstring). ``client``: an existing ``distributed.Client`` to
    use instead of ``workers``/``scheduler``. ``fn`` and the tasks must be picklable (a function
    defined at a module's top level, plain arguments); an exception raised by a task is raised
    here, after ``retries`` further attempts on a cluster. ``cost`` (one number per task, e.g. its
    steps) starts the costliest first on a cluster, so that a long task does not run alone at the
    end; it changes the order tasks run in, never the results or their order. ``on_done(i, result)``
    is called here as each task finishes (in the order they finish), e.g. to save what is done so
    far during a long sweep."""
    from tqdm.auto import tqdm

    tasks: Sequence = list(tasks)
    if cost is not None and len(cost) != len(tasks):
        raise InputError("cost", f"{len(cost)} numbers", f"one number per task ({len(tasks)})")
    with client_for(workers, scheduler, client, quiet=not progress) as client:
        if client is None:
            out = []
            for i, t in enumerate(tqdm(tasks, desc=desc, unit="task", disable=not progress, leave=False)):
                out.append(_call(fn, t, star))
                if on_done is not None:
                    on_done(i, out[-1])
            return out
        return _on_cluster(client, fn, tasks, star, desc, progress, retries, cost, on_done) if tasks else []


def _on_cluster(client, fn, tasks, star, desc, progress, retries, cost=None, on_done=None):
    import uuid

    from distributed import as_completed
    from tqdm.auto import tqdm

    run = uuid.uuid4().hex[:8]
    # Dask starts the tasks of higher priority first
    futures = [client.submit(_call, fn, t, star, key=f"{desc}-{run}-{i}", pure=False, retries=retries,
                             priority=0 if cost is None else cost[i])
               for i, t in enumerate(tasks)]
    index = {f.key: i for i, f in enumerate(futures)}
    got: dict = {}  # with on_done, each result is fetched once, as it finishes
    try:
        with tqdm(total=len(futures), desc=desc, unit="task", disable=not progress, leave=False) as bar:
            for f in as_completed(futures):
                if f.status == "error":
                    f.result()  # raises the task's own exception here
                if on_done is not None:
                    i = index[f.key]
                    got[i] = f.result()
                    on_done(i, got[i])
                bar.update(1)
        return [got[i] for i in range(len(futures))] if on_done is not None else client.gather(futures)
    except BaseException:
        client.cancel(futures, force=True)
        raise
