"""Running a prepared simulation in chunks: noise per chunk, progress, interruption.

The compiled kernel does not look at signals while it runs, so a run is cut into chunks of
about :data:`CHUNK_WORK` integration steps (over all members): between two chunks Python
handles Ctrl-C (``KeyboardInterrupt``) and reports progress. Every quantity the loop carries
from one step to the next is in the kernel's arrays (``z``, ``carry``, ``stats``, ``ranges``),
and the measurement noise of a member is drawn from its own generator in sequence, so the
result does not depend on the chunking, bit for bit.
"""

from __future__ import annotations

import functools
import logging
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from frictobs.errors import InputError
from frictobs.simulation._layout import CA_DONE, Record, fresh_carry, fresh_ranges, fresh_stats
from frictobs.simulation._prepare import Prepared

__all__ = ["CHUNK_WORK", "COMPILE_NOTICE_AFTER", "KernelOutput", "Progress", "run"]

_log = logging.getLogger("frictobs")

#: Seconds after which a first call still loading or compiling the kernel is announced (INFO on
#: the ``frictobs`` logger; the commands show it with their progress).
COMPILE_NOTICE_AFTER = 1.0

#: Integration steps per chunk, summed over the members (about 0.04 s with numba).
CHUNK_WORK = 1 << 19

#: ``progress(done, total)``: integration steps done and in total, summed over the members.
Progress = Callable[[int, int], None]


@dataclass(frozen=True, eq=False)
class KernelOutput:
    """The kernel's arrays after a run, one row per member."""

    z: np.ndarray  # (B, 2n) final state [x; xh] (the state that left the bound if diverged)
    carry: np.ndarray
    stats: np.ndarray
    ranges: np.ndarray


def empty_record(n: int, m: int) -> Record:
    """A record that is off (batch runs)."""
    e1 = np.zeros(1)
    return Record(
        on=False, stride=1, t=e1, z=np.zeros((1, 2 * n)), u=e1, f=e1, vh=e1, ym=np.zeros((1, m)),
        mode=np.zeros(1, dtype=np.int8),
    )  # fmt: skip


#: [bytes] the most the recorded time series of one run may take (the recording budget that
#: ``max_samples`` sets is checked against it before anything is allocated).
MAX_RECORD_BYTES = 4 * 2**30


def record_bytes(n: int, m: int, count: int) -> int:
    """Bytes of the arrays of :func:`new_record`: t, u, f, vh (8 each), z (16 n), ym (8 m), mode (1)."""
    return int(count) * (8 * (4 + 2 * n + m) + 1)


def new_record(n: int, m: int, count: int, stride: int) -> Record:
    """Preallocated arrays for ``count`` recorded samples.

    Raises
    ------
    InputError
        The arrays would take more than :data:`MAX_RECORD_BYTES`, or cannot be allocated.
    """
    need = record_bytes(n, m, count)
    if need > MAX_RECORD_BYTES:
        raise InputError(
            f"recording {count} samples of {2 * n} states needs {need / 2**30:.3g} GiB, beyond the "
            f"recording budget of {MAX_RECORD_BYTES / 2**30:g} GiB; lower `max_samples` "
            f"to at most {MAX_RECORD_BYTES // record_bytes(n, m, 1)}"
        )
    try:
        return _allocate(n, m, count, stride)
    except MemoryError:
        raise InputError(
            f"cannot allocate the {need / 2**30:.3g} GiB that recording {count} samples needs; lower "
            "`max_samples`"
        ) from None


def _allocate(n: int, m: int, count: int, stride: int) -> Record:
    """The record's arrays as C-contiguous views of one block of memory.

    One block rather than seven arrays: the allocator hands a freed block of that size back to
    the next run (or, from 4 MiB, numpy asks for huge pages), where seven separate arrays were
    returned to the system at every run and paid about one page fault per 4 KiB written by
    the next one, a cost of the order of the whole loop at 5 kHz.
    """
    widths = (1, 2 * n, 1, 1, 1, m)  # float64 columns of t, z, u, f, vh, ym
    sizes = [8 * count * w for w in widths] + [count]  # + mode (int8)
    offsets, total = [], 0
    for size in sizes:
        offsets.append(total)
        total += -(-size // 64) * 64  # each array starts on a 64-byte line
    block = np.empty(total + 64, dtype=np.uint8)
    start = -block.ctypes.data % 64

    def part(i: int, dtype: type, shape: tuple[int, ...]) -> np.ndarray:
        return block[start + offsets[i] : start + offsets[i] + sizes[i]].view(dtype).reshape(shape)

    return Record(
        on=True, stride=stride, t=part(0, np.float64, (count,)), z=part(1, np.float64, (count, 2 * n)),
        u=part(2, np.float64, (count,)), f=part(3, np.float64, (count,)), vh=part(4, np.float64, (count,)),
        ym=part(5, np.float64, (count, m)), mode=part(6, np.int8, (count,)),
    )  # fmt: skip


def _needs_first_call(kernel: object) -> bool:
    """Whether ``kernel`` is a numba dispatcher that has not been compiled (or loaded from
    numba's cache) in this process yet."""
    return getattr(kernel, "overloads", None) is not None and not kernel.overloads


def _interruptible(call: Callable[[], None]) -> None:
    """Run ``call`` (a kernel's first call: numba compiles it, or loads it from its cache) in a
    worker thread while this thread waits, so that Ctrl-C and SIGTERM are handled at once: the
    compiler runs C++ code that returns to the interpreter only every few seconds. Announce a
    first call that takes longer than :data:`COMPILE_NOTICE_AFTER` seconds."""
    if threading.current_thread() is not threading.main_thread():
        try:
            call()  # signals are handled by the main thread only: nothing to gain
        except OSError as exc:
            if _from_numba_cache(exc):
                raise _cache_error(exc) from None
            raise
        return
    import numba

    threads = numba.get_num_threads()  # thread-local: the worker uses the caller's setting
    failure: list[BaseException] = []

    def target() -> None:
        numba.set_num_threads(threads)
        try:
            call()
        except BaseException as exc:  # handed to the calling thread, raised there
            failure.append(exc)

    worker = threading.Thread(target=target, name="frictobs-kernel-compile", daemon=True)
    worker.start()
    worker.join(COMPILE_NOTICE_AFTER)
    if worker.is_alive():
        _log.info("compiling the simulation kernel (once after install, then cached; up to a minute)")
    while worker.is_alive():
        worker.join(0.05)
    if failure:
        exc = failure[0]
        if isinstance(exc, OSError) and _from_numba_cache(exc):
            raise _cache_error(exc) from None
        raise exc


def _from_numba_cache(exc: BaseException) -> bool:
    """Whether ``exc`` was raised while numba wrote its cache of the kernel (a full disk, a
    file-size limit): the kernel itself compiled."""
    tb = exc.__traceback__
    while tb is not None:
        if tb.tb_frame.f_code.co_filename.replace("\\", "/").endswith("numba/core/caching.py"):
            return True
        tb = tb.tb_next
    return False


def _cache_error(exc: OSError) -> InputError:
    return InputError(
        f"numba could not write its cache of the simulation kernel ({exc.strerror or exc}); free "
        "disk space, or set NUMBA_CACHE_DIR to a writable folder with room"
    )


def run(
    p: Prepared,
    *,
    seeds: Sequence[object],
    noise: float,
    record: Record | None = None,
    progress: Progress | None = None,
    chunk_work: int | None = None,
) -> KernelOutput:
    """Run every member of ``p`` from ``p.z0`` (one member with ``record``: the single-run kernel).

    ``seeds[i]`` seeds member i's noise generator (``numpy.random.default_rng``) when
    ``noise > 0``; ``progress`` is called after every chunk.
    """
    from frictobs.simulation._kernel import kernels

    if progress is not None and not callable(progress):
        raise InputError(f"progress must be a callable progress(done, total) or None, received {progress!r}")
    B = p.members.gam.size
    loop, K, sub, m = p.loop, p.loop.K, p.loop.sub, p.m
    zs = np.ascontiguousarray(np.tile(p.z0, (B, 1)))
    carry = fresh_carry(B, p.mode0, p.bound0)
    stats = fresh_stats(B)
    ranges = fresh_ranges(B, m)
    kern = kernels(p.backend)
    single = record is not None
    rec = record if single else empty_record(p.n, m)
    rngs = [np.random.default_rng(s) for s in seeds] if noise > 0 else []
    per_chunk = max(1, (CHUNK_WORK if chunk_work is None else chunk_work) // (B * sub))
    total = B * K * sub
    k0 = 0
    while k0 <= K:
        k1 = min(K + 1, k0 + per_chunk)
        if rngs:
            buf = np.stack([noise * g.standard_normal((k1 - k0, m)) for g in rngs])
        else:
            buf = np.zeros((B, 1, m))
        common = (buf, zs, carry, stats, ranges, rec, p.watch, k0, k1)
        if single:
            kernel, args = kern.run_chunk, (loop, *p.dims, p.members, 0, *common)
        else:
            kernel, args = kern.batch_chunk, (loop, *p.dims, p.members, *common)
        if _needs_first_call(kernel):
            _interruptible(functools.partial(kernel, *args))
        else:
            kernel(*args)
        k0 = k1
        if progress is not None:
            progress(B * min(k0, K) * sub, total)
        if np.all(carry[:, CA_DONE] != 0.0):  # every member diverged
            break
    return KernelOutput(z=zs, carry=carry, stats=stats, ranges=ranges)
