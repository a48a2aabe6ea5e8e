"""Where the chunks of a sweep run: in this process, in threads, or on a Dask cluster.

* ``inline`` (default): one chunk after another in this process, each through the compiled
  batch kernel on all cores (numba threads); imports no Dask.
* ``threads``: chunks side by side in a thread pool of one thread per core, one numba thread
  each.
* ``processes``: a ``dask.distributed.LocalCluster`` on this machine, one single-threaded
  worker process per core.
* ``tcp://HOST:PORT``: a running Dask cluster (``dask scheduler``, ``dask worker ADDRESS``);
  a worker lost mid-sweep costs only its chunks, which Dask runs again elsewhere.

Every chunk's result is keyed by its run range, so each run is present exactly once however
often a chunk had to be recomputed. On ``KeyboardInterrupt`` the outstanding chunks are
cancelled and the interrupt is re-raised.
"""

from __future__ import annotations

import contextlib
import os
import re
import threading
import time
from collections.abc import Callable, Sequence

import numpy as np

from frictobs.errors import InputError
from frictobs.sweep.task import SweepTask, run_chunk

__all__ = ["LOCAL_SCHEDULERS", "check_scheduler", "execute"]

LOCAL_SCHEDULERS = ("inline", "threads", "processes")
_ADDRESS = re.compile(r"^tcp://([A-Za-z0-9.\-]+|\[[0-9a-fA-F:]+\]):(\d{1,5})$")

#: ``on_chunk(start, stop, columns)``, called in the caller's thread as chunks complete.
OnChunk = Callable[[int, int, dict], None]


def check_scheduler(name: str) -> str:
    """``name`` if it is a scheduler (``inline``, ``threads``, ``processes``, ``tcp://HOST:PORT``)."""
    if name in LOCAL_SCHEDULERS:
        return name
    m = _ADDRESS.match(name) if isinstance(name, str) else None
    if m is None or not 1 <= int(m.group(2)) <= 65535:
        raise InputError(
            f"unknown scheduler {name!r}; use inline, threads, processes or the address of a running "
            "Dask scheduler, tcp://HOST:PORT (port 1..65535)"
        )
    return name


def _cores() -> int:
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1)


def execute(
    task: SweepTask,
    chunks: Sequence[tuple[int, int]],
    *,
    scheduler: str = "inline",
    on_chunk: OnChunk,
    workers: int | None = None,
) -> None:
    """Run every chunk of ``task`` on ``scheduler``; ``on_chunk`` receives each result once."""
    check_scheduler(scheduler)
    if scheduler == "inline":
        for a, b in chunks:
            on_chunk(a, b, run_chunk(task, a, b))
    elif scheduler == "threads":
        _threads(task, chunks, on_chunk, workers or _cores())
    else:
        _dask(task, chunks, on_chunk, scheduler, workers or _cores())


def _threads(task: SweepTask, chunks: Sequence[tuple[int, int]], on_chunk: OnChunk, workers: int) -> None:
    from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait

    import numba

    if not chunks:
        return
    cancel = threading.Event()
    a, b = chunks[0]  # the first chunk alone: compiles (or loads) the kernel and starts numba's threads
    on_chunk(a, b, run_chunk(task, a, b, threads=1))
    chunks = chunks[1:]
    # numba's workqueue layer cannot run parallel kernels from two threads at once
    try:
        layer = numba.threading_layer()
    except ValueError:  # no parallel kernel ran (the pure-Python backend): serialise to be safe
        layer = "none"
    lock = None if layer in ("omp", "tbb") else threading.Lock()

    def one(a: int, b: int) -> dict:
        if lock is None:
            return run_chunk(task, a, b, threads=1, cancel=cancel)
        with lock:
            return run_chunk(task, a, b, threads=1, cancel=cancel)

    pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="frictobs-sweep")
    futures = {pool.submit(one, a, b): (a, b) for a, b in chunks}
    try:
        pending = set(futures)
        while pending:
            done, pending = wait(pending, timeout=0.1, return_when=FIRST_COMPLETED)
            for f in done:
                a, b = futures[f]
                on_chunk(a, b, f.result())
    except BaseException:
        cancel.set()
        for f in futures:
            f.cancel()
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _dask(
    task: SweepTask, chunks: Sequence[tuple[int, int]], on_chunk: OnChunk, scheduler: str, workers: int
) -> None:
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise InputError(
            f"`scheduler` = {scheduler} needs dask.distributed: pip install 'dask[distributed]' "
            "(or use `scheduler` = inline or threads)"
        ) from None
    import logging

    logging.getLogger("distributed").setLevel(logging.CRITICAL)
    cluster, pids = None, {}
    if scheduler == "processes":
        cluster = LocalCluster(
            # the scheduler's HTTP server takes a free port (":0"), not 8787, which may be in use
            n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=":0",
            silence_logs=logging.CRITICAL,
        )  # fmt: skip
        client = Client(cluster)
        pids = client.run(os.getpid)  # this machine's worker processes, to stop them at once
    else:
        try:
            client = Client(scheduler, timeout="5s")
        except OSError as exc:
            raise InputError(
                f"cannot reach the Dask scheduler at {scheduler} ({exc}); start one with `dask scheduler` "
                "and workers with `dask worker ADDRESS`, or use `scheduler` = processes"
            ) from None
    token = f"{os.getpid()}-{np.random.SeedSequence().entropy:x}"[:40]
    futures = []
    try:
        futures = [
            client.submit(run_chunk, task, a, b, threads=1, key=f"frictobs-sweep-{token}-{a}-{b}", retries=2)
            for a, b in chunks
        ]
        span = {f.key: c for f, c in zip(futures, chunks, strict=True)}
        pending = list(futures)
        while pending:  # poll, so that Ctrl-C is seen within 0.05 s
            ready = [f for f in pending if f.done()]
            if not ready:
                time.sleep(0.05)
                continue
            keys = {f.key for f in ready}
            pending = [f for f in pending if f.key not in keys]
            for f in ready:
                a, b = span[f.key]
                on_chunk(a, b, f.result())
    except BaseException:
        _stop(client, cluster, futures, pids)
        raise
    client.close(timeout=10)
    if cluster is not None:
        cluster.close(timeout=10)


def _stop(client, cluster, futures, pids: dict) -> None:
    """Stop at once: cancel the outstanding chunks, kill this machine's worker processes, and
    leave the rest of the shut-down to a background thread (at most 1 s is waited for it)."""
    import signal

    if cluster is not None:
        cluster.shutdown_on_close = False  # distributed's exit handler would wait 10 s to close it
    for pid in pids.values():
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGKILL)

    def close() -> None:
        with contextlib.suppress(Exception):  # best effort: the process is exiting anyway
            if futures and not pids:
                client.cancel(futures, force=True)
            client.close(timeout=1)
            if cluster is not None:
                cluster.close(timeout=1)

    t = threading.Thread(target=close, daemon=True, name="frictobs-sweep-stop")
    t.start()
    t.join(1.0)
