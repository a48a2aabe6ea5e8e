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
import itertools
import os
import re
import socket
import struct
import threading
import time
from collections.abc import Callable, Iterable

import numpy as np

from frictobs.errors import InputError
from frictobs.sweep.task import SweepTask, run_chunk

__all__ = ["CONNECT_TIMEOUT", "LOCAL_SCHEDULERS", "check_scheduler", "execute", "probe_scheduler"]

LOCAL_SCHEDULERS = ("inline", "threads", "processes")
_ADDRESS = re.compile(r"^tcp://([A-Za-z0-9.\-]+|\[[0-9a-fA-F:]+\]):(\d{1,5})$")

#: Chunks submitted ahead, per worker: enough to keep every worker busy.
_IN_FLIGHT = 4
#: [s] bound on reaching a ``tcp://`` scheduler: the TCP connect, its handshake, and a first worker.
CONNECT_TIMEOUT = 5.0
#: [bytes] the largest handshake a Dask scheduler is believed to send (it sends about 60).
_MAX_HANDSHAKE = 65536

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
    chunks: Iterable[tuple[int, int]],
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


def _threads(task: SweepTask, chunks: Iterable[tuple[int, int]], on_chunk: OnChunk, workers: int) -> None:
    from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait

    import numba

    spans = iter(chunks)  # taken one by one: a long sweep's chunks are never all in memory
    first = next(spans, None)
    if first is None:
        return
    cancel = threading.Event()
    a, b = first  # the first chunk alone: compiles (or loads) the kernel and starts numba's threads
    on_chunk(a, b, run_chunk(task, a, b, threads=1))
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
    futures: dict = {}
    try:
        while True:
            for a, b in itertools.islice(spans, _IN_FLIGHT * workers - len(futures)):
                futures[pool.submit(one, a, b)] = (a, b)
            if not futures:
                break
            done, _ = wait(futures, timeout=0.1, return_when=FIRST_COMPLETED)
            for f in done:
                a, b = futures.pop(f)
                on_chunk(a, b, f.result())
    except BaseException:
        cancel.set()
        for f in futures:
            f.cancel()
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _dask(
    task: SweepTask, chunks: Iterable[tuple[int, int]], on_chunk: OnChunk, scheduler: str, workers: int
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
        probe_scheduler(scheduler, timeout=CONNECT_TIMEOUT)
        try:
            client = Client(scheduler, timeout=f"{CONNECT_TIMEOUT}s")
        except OSError as exc:
            raise InputError(
                f"cannot reach the Dask scheduler at {scheduler} ({exc}); start one with `dask scheduler` "
                "and workers with `dask worker ADDRESS`, or use `scheduler` = processes"
            ) from None
        try:
            client.wait_for_workers(1, timeout=CONNECT_TIMEOUT)
        except (TimeoutError, OSError):
            client.close(timeout=1)
            raise InputError(
                f"the Dask scheduler at {scheduler} has no worker (none joined within "
                f"{CONNECT_TIMEOUT:g} s); start one with `dask worker {scheduler}`"
            ) from None
    token = f"{os.getpid()}-{np.random.SeedSequence().entropy:x}"[:40]
    futures: list = []
    span: dict = {}
    spans = iter(chunks)  # submitted a window at a time: the chunks are never all in memory
    window = _IN_FLIGHT * max(workers, len(client.scheduler_info().get("workers", ())))
    try:
        while True:
            for a, b in itertools.islice(spans, window - len(futures)):
                f = client.submit(
                    run_chunk, task, a, b, threads=1, key=f"frictobs-sweep-{token}-{a}-{b}", retries=2
                )
                futures.append(f)
                span[f.key] = (a, b)
            if not futures:
                break
            ready = [f for f in futures if f.done()]  # polled, so that Ctrl-C is seen within 0.05 s
            if not ready:
                time.sleep(0.05)
                continue
            keys = {f.key for f in ready}
            futures = [f for f in futures if f.key not in keys]
            for f in ready:
                a, b = span.pop(f.key)
                on_chunk(a, b, f.result())
    except BaseException:
        _stop(client, cluster, futures, pids)
        raise
    client.close(timeout=10)
    if cluster is not None:
        cluster.close(timeout=10)


def probe_scheduler(address: str, *, timeout: float = CONNECT_TIMEOUT) -> None:
    """Refuse ``address`` (``tcp://HOST:PORT``) unless a Dask peer answers there within ``timeout``.

    A Dask scheduler sends its handshake as soon as a connection is accepted: an 8-byte
    length, then frames whose first is a msgpack map with the keys ``python`` and
    ``compression``. This reads at most :data:`_MAX_HANDSHAKE` bytes, each socket operation
    bounded by ``timeout`` [s], so that a silent socket, an HTTP server or a server sending a
    banner is an :class:`InputError` instead of a hang or a huge allocation in
    ``dask.distributed``, which trusts the length it reads.

    Raises
    ------
    InputError
        Nothing listens there, nothing is sent within ``timeout``, or what is sent is not a
        Dask handshake.
    """
    check_scheduler(address)
    m = _ADDRESS.match(address)
    if m is None:
        raise InputError(f"address must be tcp://HOST:PORT, received {address!r}")
    host, port = m.group(1).strip("[]"), int(m.group(2))
    hint = "start one with the dask scheduler command (or use the `scheduler` processes)"

    def refuse(why: str) -> InputError:
        return InputError(f"no Dask scheduler at {address}: {why}; {hint}")

    try:
        sock = socket.create_connection((host, port), timeout=timeout)
    except TimeoutError:
        raise refuse(f"the TCP connection was not accepted within {timeout:g} s") from None
    except OSError as exc:
        why = exc.strerror or exc
        raise InputError(f"cannot reach the Dask scheduler at {address} ({why}); {hint}") from None
    try:
        sock.settimeout(timeout)
        size = struct.unpack("<Q", _recv_exactly(sock, 8))[0]
        if not 16 <= size <= _MAX_HANDSHAKE:
            raise refuse(f"the first message announces {size} bytes, not a Dask handshake")
        body = _recv_exactly(sock, size)
    except TimeoutError:
        raise refuse(f"nothing was received within {timeout:g} s of connecting") from None
    except (ConnectionError, EOFError) as exc:
        raise refuse(f"the connection was closed before a handshake ({exc})") from None
    except OSError as exc:
        raise refuse(f"reading the handshake failed ({exc.strerror or exc})") from None
    finally:
        sock.close()
    if not _is_handshake(body):
        raise refuse("what it sent is not a Dask handshake")


def _recv_exactly(sock: socket.socket, n: int) -> bytes:
    parts, got = [], 0
    while got < n:
        part = sock.recv(n - got)
        if not part:
            raise EOFError(f"{got} of {n} bytes received")
        parts.append(part)
        got += len(part)
    return b"".join(parts)


def _is_handshake(body: bytes) -> bool:
    """Whether ``body`` is Dask's framing (count, lengths, frames) of a msgpack map with the
    keys of ``Comm.handshake_info`` (``python``, ``compression``)."""
    import msgpack

    (count,) = struct.unpack_from("<Q", body)
    if not 1 <= count <= 64 or len(body) < 8 * (1 + count):
        return False
    lengths = struct.unpack_from(f"<{count}Q", body, 8)
    start = 8 * (1 + count)
    if start + sum(lengths) != len(body):
        return False
    try:
        msg = msgpack.unpackb(body[start : start + lengths[0]], raw=False, strict_map_key=False)
    except (ValueError, TypeError, msgpack.UnpackException):
        return False
    return isinstance(msg, dict) and "python" in msg and "compression" in msg


def _stop(client, cluster, futures, pids: dict) -> None:
    """Stop at once: cancel the outstanding chunks, kill this machine's worker processes, and
    leave the rest of the shut-down to a background thread (at most 1 s is waited for it)."""
    import signal

    if cluster is not None:
        cluster.shutdown_on_close = False  # distributed's exit handler would wait 10 s to close it
        for nanny in list(cluster.workers.values()):
            # a nanny restarts a worker that dies unless told that the cluster is closing; a
            # worker restarted since the start (a missed heartbeat on a loaded machine) has a
            # new pid, which is taken from its nanny
            close_gracefully = getattr(nanny, "close_gracefully", None)
            if close_gracefully is not None:
                close_gracefully()
            pid = getattr(nanny, "pid", None)
            if pid is not None:
                pids = {**pids, f"nanny-{pid}": pid}
    for pid in set(pids.values()):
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
