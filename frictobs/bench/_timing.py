"""Timing two paths fairly: interleaved repeats, and OpenBLAS pinned to one thread."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from frictobs.errors import InputError

__all__ = ["Timings", "single_threaded_blas", "time_interleaved"]


# -- interleaved timing ------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Timings:
    """Wall times and outputs of :func:`time_interleaved`.

    ``seconds[name][r][i]`` and ``outputs[name][r][i]``: repeat r, unit i, path ``name``.
    """

    names: tuple[str, ...]
    seconds: Mapping[str, list[list[float]]]
    outputs: Mapping[str, list[list[Any]]]

    def totals(self, name: str) -> list[float]:
        """Time of the whole workload of ``name`` in each repeat [s]."""
        return [sum(r) for r in self.seconds[name]]

    def median_total(self, name: str) -> float:
        """Median over the repeats of the workload time of ``name`` [s]."""
        return statistics.median(self.totals(name))


def time_interleaved(
    units: Sequence[Mapping[str, Callable[[], Any]]], *, repeats: int, warmup: int = 1
) -> Timings:
    """Time several paths on the same units, interleaved.

    Every unit maps path names to calls. In each repeat the units run one after the other,
    and for each unit all paths run back to back, in an order rotated by one every repeat, so
    that every path sees the same machine load. ``warmup`` untimed rounds come first (imports,
    JIT compilation, caches).
    """
    if not units:
        raise InputError("a speed case needs at least one unit")
    if repeats < 1:
        raise InputError(f"repeats must be >= 1, received {repeats}")
    names = tuple(units[0])
    for u in units:
        if tuple(u) != names:
            raise InputError(f"every unit needs the paths {names}, received {tuple(u)}")
    seconds: dict[str, list[list[float]]] = {n: [] for n in names}
    outputs: dict[str, list[list[Any]]] = {n: [] for n in names}
    for _ in range(warmup):
        for u in units:
            for n in names:
                u[n]()
    for r in range(repeats):
        order = names[r % len(names) :] + names[: r % len(names)]
        for n in names:
            seconds[n].append([])
            outputs[n].append([])
        for u in units:
            for n in order:
                t = time.perf_counter()
                out = u[n]()
                seconds[n][-1].append(time.perf_counter() - t)
                outputs[n][-1].append(out)
    return Timings(names=names, seconds=seconds, outputs=outputs)


# -- BLAS threads ------------------------------------------------------------------------------
_BLAS_THREAD_API = (
    ("openblas_set_num_threads", "openblas_get_num_threads"),
    ("openblas_set_num_threads64_", "openblas_get_num_threads64_"),
    ("scipy_openblas_set_num_threads64_", "scipy_openblas_get_num_threads64_"),
    ("scipy_openblas_set_num_threads", "scipy_openblas_get_num_threads"),
)


def _loaded_openblas() -> list[str]:
    """Files of the OpenBLAS libraries loaded in this process (Linux; empty elsewhere)."""
    try:
        with open("/proc/self/maps", encoding="utf-8") as f:
            names = {line.split()[-1] for line in f if len(line.split()) >= 6}
    except OSError:  # not Linux: nothing to pin, the speed cases run with the default threads
        return []
    return sorted(n for n in names if "openblas" in Path(n).name.lower())


@contextmanager
def single_threaded_blas() -> Iterator[int]:
    """Run with OpenBLAS (numpy's and scipy's) on one thread; yields how many were pinned.

    The matrices of frictobs are tiny, so BLAS threads bring nothing but waiting: when other
    processes load the cores, a 5x5 matrix exponential can take 10 ms instead of 0.1 ms,
    which made same-run ratios scatter by 5x. The previous thread counts are restored.
    """
    import ctypes

    restore = []
    for name in _loaded_openblas():
        try:
            lib = ctypes.CDLL(name)
        except OSError:  # a mapped file that cannot be opened again: leave it alone
            continue
        for set_name, get_name in _BLAS_THREAD_API:
            if hasattr(lib, set_name) and hasattr(lib, get_name):
                setter, before = getattr(lib, set_name), int(getattr(lib, get_name)())
                setter(1)
                restore.append((setter, before))
                break
    try:
        yield len(restore)
    finally:
        for setter, before in restore:
            setter(before)
