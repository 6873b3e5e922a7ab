"""Dask plumbing: a client on a local cluster or a running scheduler, and fault-tolerant maps.

No process pool of our own: every task goes through :mod:`distributed`. A task that raises
(or whose worker dies) is reported with its key and does not lose the others' results.
"""

from __future__ import annotations

import logging
import os
import traceback
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any

__all__ = ["dask_client", "map_tasks"]


@contextmanager
def dask_client(
    scheduler: str | None = None,
    workers: int | None = None,
    *,
    processes: bool = True,
    client: Any = None,
) -> Iterator[Any]:
    """A :class:`distributed.Client`: the given one, one on ``scheduler``, or a local cluster.

    Parameters
    ----------
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://host:8786``).
    workers : int, optional
        Local cluster size (default: min(2, CPU count)), one thread per worker.
    processes : bool
        Local workers as processes (True) or threads in this process (False, for tests).
    client : distributed.Client, optional
        Use this client as is (not closed on exit).
    """
    from distributed import Client, LocalCluster

    if client is not None:
        yield client
        return
    if scheduler:
        c = Client(scheduler, timeout="20s")
        try:
            yield c
        finally:
            c.close()
        return
    n = workers or min(2, os.cpu_count() or 1)
    cluster = LocalCluster(
        n_workers=n,
        threads_per_worker=1,
        processes=processes,
        dashboard_address=":0",  # any free port: never collide with a running cluster
        silence_logs=logging.ERROR,
    )
    c = Client(cluster)
    if processes:
        c.run(_ignore_sigint)  # Ctrl-C reaches the whole process group: the parent stops them
    try:
        yield c
    except KeyboardInterrupt:
        # interrupted: the workers' connections close mid-task, which is no error to show
        logging.getLogger("distributed").setLevel(logging.CRITICAL + 1)
        raise
    finally:
        c.close()
        cluster.close()


def _ignore_sigint() -> None:
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)


def map_tasks(
    client: Any,
    fn: Callable[..., Any],
    items: Sequence[Any],
    *,
    shared: Any = None,
    key_prefix: str = "gpmform",
    on_done: Callable[[int, int], None] | None = None,
) -> list[dict[str, Any]]:
    """Run ``fn(shared, item)`` for every item on the cluster, collecting failures.

    Parameters
    ----------
    client : distributed.Client
    fn : callable
        ``fn(shared, item) -> result``.
    items : sequence
        One task each, in order.
    shared : any, optional
        Data every task needs (scattered to the workers once).
    on_done : callable, optional
        ``on_done(completed, total)`` after each task.

    Returns
    -------
    list of dict
        In the order of ``items``: ``{"ok": True, "result": ...}`` or ``{"ok": False,
        "error": "Type: message", "traceback": "..."}``.
    """
    from distributed import as_completed

    shared_f = client.scatter(shared, broadcast=True) if shared is not None else None
    futures = [
        client.submit(fn, shared_f, item, key=f"{key_prefix}-{i}", pure=False, retries=0)
        for i, item in enumerate(items)
    ]
    index = {f.key: i for i, f in enumerate(futures)}
    out: list[dict[str, Any]] = [{} for _ in items]
    done = 0
    for fut in as_completed(futures):
        i = index[fut.key]
        if fut.status == "finished":
            out[i] = {"ok": True, "result": fut.result()}
        else:
            exc = fut.exception()
            tb = fut.traceback()
            out[i] = {
                "ok": False,
                "error": f"{type(exc).__name__}: {exc}",
                "traceback": "".join(traceback.format_tb(tb)) if tb is not None else "",
            }
        fut.release()
        done += 1
        if on_done is not None:
            on_done(done, len(items))
    return out
