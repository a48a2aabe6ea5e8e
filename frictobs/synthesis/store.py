"""A store of compiled LMIs: cvxpy's conic data as an affine map of the parameters, on disk.

The LMIs of :mod:`frictobs.synthesis.lmi` and :mod:`frictobs.synthesis.kyp` are DPP: the conic
data cvxpy hands to Clarabel (``A``, ``b``, ``c`` of ``min c'x : A x + s = b, s in K``) is
affine in the parameter values p. :func:`compiled` obtains that map once per structure with
cvxpy's public ``get_problem_data`` (the data at p = 0 and at every unit parameter, on the
union of their sparsity patterns), together with the cones, the linear maps from Clarabel's
primal vector x to the variables (symmetric variables recovered by cvxpy's own inversion) and
from its dual vector z to the constraints' multipliers (probed through cvxpy's
``unpack_results``). The map is trusted only after it reproduced ``get_problem_data`` and
``unpack_results`` at a seeded random parameter point; otherwise it is refused (None) and the
caller stays on cvxpy. :meth:`CompiledLMI.solve` then calls ``clarabel.DefaultSolver`` with
``A = map @ [p; 1]``, the cones and the default settings of cvxpy's Clarabel interface, and
reads the statuses as that interface does: no cvxpy import, no compilation, no
``get_problem_data`` per solve.

The maps are kept on disk (``<name>.npz`` with the arrays, ``<name>.json`` with the layout and
the npz's SHA-256, written together through :mod:`frictobs.io.atomic`) in the cache directory:
``FRICTOBS_CACHE_DIR`` if set, else the platform's user cache folder (``~/.cache/frictobs``).
The name hashes the store format, the structure, the builder's source file and compiled code,
and the versions of Python, frictobs, cvxpy and clarabel: any change of those is a new entry.
A file that cannot be read, is truncated, corrupt, of another version or inconsistent is
ignored (and rebuilt); an unwritable or missing folder means no disk store, never an error.
Nothing here is part of a certificate: every design is re-checked in numpy independently of
the solver.
"""

from __future__ import annotations

import hashlib
import io
import json
import marshal
import os
import sys
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["FORMAT", "STATUS_MAP", "CompiledLMI", "cache_dir", "compiled", "store_key"]

#: Version of the stored layout; a change makes every stored entry foreign.
FORMAT = 1

#: Clarabel's statuses as cvxpy's Clarabel interface maps them (checked against cvxpy's own map
#: when an entry is built: a different map refuses the store).
STATUS_MAP = {
    "Solved": "optimal",
    "PrimalInfeasible": "infeasible",
    "DualInfeasible": "unbounded",
    "AlmostSolved": "optimal_inaccurate",
    "AlmostPrimalInfeasible": "infeasible_inaccurate",
    "AlmostDualInfeasible": "unbounded_inaccurate",
    "MaxIterations": "user_limit",
    "MaxTime": "user_limit",
    "NumericalError": "solver_error",
    "InsufficientProgress": "solver_error",
    "Unsolved": "solver_error",
}

#: Relative agreement the map must show with cvxpy's data and unpacking at the random point.
_VALIDATE_RTOL = 1e-9
#: Errors that mean "this stored file cannot be used" (it is then ignored and rebuilt).
_UNREADABLE = (OSError, ValueError, KeyError, TypeError, IndexError, EOFError, zipfile.BadZipFile)


def cache_dir() -> Path:
    """The folder of the store: ``FRICTOBS_CACHE_DIR``, else the platform's user cache folder."""
    given = os.environ.get("FRICTOBS_CACHE_DIR")
    if given:
        return Path(given)
    home = Path.home()
    if sys.platform == "darwin":
        return home / "Library" / "Caches" / "frictobs"
    if sys.platform.startswith("win"):
        base = os.environ.get("LOCALAPPDATA")
        return (Path(base) if base else home / "AppData" / "Local") / "frictobs" / "Cache"
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else home / ".cache") / "frictobs"


class _CSC:
    """The attributes of a SciPy CSC matrix that Clarabel reads (no scipy.sparse import)."""

    format = "csc"
    has_canonical_format = True
    has_sorted_indices = True

    def __init__(self, data: np.ndarray, indices: np.ndarray, indptr: np.ndarray, shape: tuple) -> None:
        self.data = data
        self.indices = indices
        self.indptr = indptr
        self.shape = shape
        self.nnz = int(data.size)


@dataclass(frozen=True)
class _Param:
    name: str
    shape: tuple[int, ...]
    symmetric: bool

    @property
    def size(self) -> int:
        if self.symmetric:
            n = self.shape[0]
            return n * (n + 1) // 2
        return int(np.prod(self.shape, dtype=int))

    def vector(self, value: Any) -> np.ndarray:
        """The free entries of ``value`` (the upper triangle of a symmetric parameter)."""
        v = np.asarray(value, dtype=float)
        if v.size == 1 and not self.shape:
            return v.reshape(1)
        v = v.reshape(self.shape)
        if self.symmetric:
            return v[np.triu_indices(self.shape[0])]
        return v.ravel()

    def unit(self, j: int) -> np.ndarray:
        """The parameter value whose free entry j is 1 and every other entry 0."""
        if not self.shape:
            return np.array(1.0)
        out = np.zeros(self.shape)
        if self.symmetric:
            r, c = np.triu_indices(self.shape[0])
            out[r[j], c[j]] = out[c[j], r[j]] = 1.0
        else:
            out.flat[j] = 1.0
        return out


@dataclass(frozen=True)
class _Block:
    """A variable or a constraint's multiplier: ``name``, ``shape``, rows ``start:stop`` of its map."""

    name: str
    shape: tuple[int, ...]
    start: int
    stop: int


@dataclass(frozen=True, eq=False)
class CompiledLMI:
    """The conic data of one parametric LMI as an affine map of its parameters (module docs).

    Attributes
    ----------
    kind : str
        "margin", "conditioning" or "fixed_gain".
    params : tuple of _Param
        Parameters in the order of the map's columns (the last column is the constant).
    A_map, b_map, c_map : arrays
        nnz(A) x (np + 1), rows(A) x (np + 1) and cols(A) x (np + 1).
    indices, indptr : arrays
        The CSC pattern of A (union over the probes).
    zero, nonneg, soc, psd : the cone dimensions, in Clarabel's order (zero, nonneg, SOC, PSD).
    x_map, variables : the variables' values are ``x_map @ x`` (F order), blocks in order.
    z_map, duals : the constraints' multipliers are ``z_map @ z``, blocks by name.
    """

    kind: str
    params: tuple[_Param, ...]
    A_map: np.ndarray
    b_map: np.ndarray
    c_map: np.ndarray
    indices: np.ndarray
    indptr: np.ndarray
    zero: int
    nonneg: int
    soc: tuple[int, ...]
    psd: tuple[int, ...]
    x_map: np.ndarray
    variables: tuple[_Block, ...]
    z_map: np.ndarray
    duals: tuple[_Block, ...]

    @property
    def rows(self) -> int:
        return int(self.b_map.shape[0])

    @property
    def cols(self) -> int:
        return int(self.c_map.shape[0])

    def parameter_vector(self, values: dict[str, Any]) -> np.ndarray:
        """[p; 1]: the parameters' free entries in the map's order (KeyError: one missing)."""
        return np.concatenate([p.vector(values[p.name]) for p in self.params] + [np.ones(1)])

    def data(self, values: dict[str, Any]) -> tuple[_CSC, np.ndarray, np.ndarray]:
        """(A, b, c) at the parameter values."""
        p = self.parameter_vector(values)
        A = _CSC(self.A_map @ p, self.indices, self.indptr, (self.rows, self.cols))
        return A, self.b_map @ p, self.c_map @ p

    def solve(self, values: dict[str, Any]) -> tuple[str, np.ndarray | None, np.ndarray | None]:
        """(status as cvxpy names it, x, z) of Clarabel's solve at the parameter values.

        Raises whatever Clarabel raises (its Rust panics derive from BaseException); the
        caller treats that as a failed solve."""
        import clarabel

        A, b, c = self.data(values)
        n = self.cols
        P = _CSC(np.zeros(0), np.zeros(0, dtype=np.int64), np.zeros(n + 1, dtype=np.int64), (n, n))
        cones: list[Any] = []
        if self.zero:
            cones.append(clarabel.ZeroConeT(self.zero))
        if self.nonneg:
            cones.append(clarabel.NonnegativeConeT(self.nonneg))
        cones += [clarabel.SecondOrderConeT(d) for d in self.soc]
        cones += [clarabel.PSDTriangleConeT(d) for d in self.psd]
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        result = clarabel.DefaultSolver(P, c, A, b, cones, settings).solve()
        status = STATUS_MAP.get(str(result.status), "solver_error")
        x = None if result.x is None else np.asarray(result.x, dtype=float)
        z = None if result.z is None else np.asarray(result.z, dtype=float)
        return status, x, z

    def values(self, x: np.ndarray) -> list[np.ndarray]:
        """The variables' values (in their order) from Clarabel's primal vector."""
        flat = self.x_map @ x
        return [np.reshape(flat[v.start : v.stop], v.shape, order="F") for v in self.variables]

    def multipliers(self, z: np.ndarray) -> dict[str, np.ndarray]:
        """The constraints' multipliers by name from Clarabel's dual vector."""
        flat = self.z_map @ z
        return {d.name: np.reshape(flat[d.start : d.stop], d.shape, order="F") for d in self.duals}

    # -- disk -------------------------------------------------------------------------------
    def _arrays(self) -> dict[str, np.ndarray]:
        return {
            "A_map": self.A_map, "b_map": self.b_map, "c_map": self.c_map, "indices": self.indices,
            "indptr": self.indptr, "x_map": self.x_map, "z_map": self.z_map,
        }  # fmt: skip

    def _layout(self) -> dict[str, Any]:
        def blocks(bs: tuple[_Block, ...]) -> list:
            return [[b.name, list(b.shape), b.start, b.stop] for b in bs]

        return {
            "kind": self.kind,
            "params": [[p.name, list(p.shape), p.symmetric] for p in self.params],
            "zero": self.zero, "nonneg": self.nonneg, "soc": list(self.soc), "psd": list(self.psd),
            "variables": blocks(self.variables), "duals": blocks(self.duals),
        }  # fmt: skip


def _from_disk(layout: dict, arrays: dict[str, np.ndarray]) -> CompiledLMI:
    """A CompiledLMI from its stored parts, every size checked (ValueError when inconsistent)."""

    def blocks(rows: list, total: int) -> tuple[_Block, ...]:
        out, at = [], 0
        for name, shape, start, stop in rows:
            shape = tuple(int(s) for s in shape)
            if int(start) != at or int(stop) - int(start) != int(np.prod(shape, dtype=int)):
                raise ValueError("a block of the stored map does not fit")
            out.append(_Block(str(name), shape, int(start), int(stop)))
            at = int(stop)
        if at != total:
            raise ValueError("the stored blocks do not cover the map")
        return tuple(out)

    params = tuple(
        _Param(str(n), tuple(int(s) for s in shape), bool(sym)) for n, shape, sym in layout["params"]
    )
    width = sum(p.size for p in params) + 1
    A_map, b_map, c_map = (np.asarray(arrays[k], dtype=float) for k in ("A_map", "b_map", "c_map"))
    indices, indptr = np.asarray(arrays["indices"]), np.asarray(arrays["indptr"])
    x_map, z_map = np.asarray(arrays["x_map"], dtype=float), np.asarray(arrays["z_map"], dtype=float)
    rows, cols = b_map.shape[0], c_map.shape[0]
    zero, nonneg = int(layout["zero"]), int(layout["nonneg"])
    soc = tuple(int(d) for d in layout["soc"])
    psd = tuple(int(d) for d in layout["psd"])
    ok = (
        A_map.ndim == b_map.ndim == c_map.ndim == 2
        and A_map.shape[1] == b_map.shape[1] == c_map.shape[1] == width
        and indptr.shape == (cols + 1,)
        and int(indptr[0]) == 0
        and int(indptr[-1]) == A_map.shape[0] == indices.size
        and bool(np.all(np.diff(indptr) >= 0))
        and (indices.size == 0 or (int(indices.min()) >= 0 and int(indices.max()) < rows))
        and zero + nonneg + sum(soc) + sum(d * (d + 1) // 2 for d in psd) == rows
        and x_map.ndim == 2
        and x_map.shape[1] == cols
        and z_map.ndim == 2
        and z_map.shape[1] == rows
        and bool(np.all(np.isfinite(A_map)) and np.all(np.isfinite(b_map)) and np.all(np.isfinite(c_map)))
    )
    if not ok:
        raise ValueError("the stored map is inconsistent")
    return CompiledLMI(
        kind=str(layout["kind"]), params=params, A_map=A_map, b_map=b_map, c_map=c_map,
        indices=indices.astype(np.int64), indptr=indptr.astype(np.int64), zero=zero, nonneg=nonneg,
        soc=soc, psd=psd, x_map=x_map, variables=blocks(layout["variables"], x_map.shape[0]),
        z_map=z_map, duals=blocks(layout["duals"], z_map.shape[0]),
    )  # fmt: skip


# -- the key -----------------------------------------------------------------------------------
_VERSIONS: dict[str, str] = {}


def _versions() -> dict[str, str]:
    """Versions of frictobs, cvxpy and clarabel (read from their metadata, not by importing)."""
    if not _VERSIONS:
        from importlib.metadata import PackageNotFoundError, version

        for name in ("frictobs", "cvxpy", "clarabel"):
            try:
                _VERSIONS[name] = version(name)
            except PackageNotFoundError:
                _VERSIONS[name] = "none"
    return _VERSIONS


_SOURCES: dict[str, str] = {}


def _source_digest(source_file: str) -> str:
    digest = _SOURCES.get(source_file)
    if digest is None:
        digest = hashlib.sha256(Path(source_file).read_bytes()).hexdigest()
        _SOURCES[source_file] = digest
    return digest


def _code_digest(builder: Callable | None) -> str:
    """The builder's own compiled code (so that a builder replaced at run time, a patched LMI,
    never reads the map of another), with the Python version that marshals it."""
    if builder is None:
        return ""
    code = getattr(builder, "__code__", None)
    if code is None:
        return repr(builder)
    return sys.version + ":" + hashlib.sha256(marshal.dumps(code)).hexdigest()


def store_key(kind: str, structure: tuple, source_file: str, builder: Callable | None = None) -> str:
    """The hash naming one entry: format, kind, structure, the builder's source file and code,
    versions."""
    text = json.dumps(
        {"format": FORMAT, "kind": kind, "structure": list(structure), "source": _source_digest(source_file),
         "builder": _code_digest(builder), "versions": _versions()},
        sort_keys=True,
    )  # fmt: skip
    return hashlib.sha256(text.encode()).hexdigest()


def _name(kind: str, structure: tuple, key: str) -> str:
    return f"{kind}-" + "-".join(str(int(v)) for v in structure) + f"-{key[:20]}"


def _read(folder: Path, name: str, key: str) -> CompiledLMI | None:
    """The stored entry, or None when absent or not to be trusted (module docs)."""
    try:
        meta = json.loads((folder / f"{name}.json").read_text())
        blob = (folder / f"{name}.npz").read_bytes()
        if not isinstance(meta, dict) or meta.get("format") != FORMAT or meta.get("key") != key:
            return None
        if meta.get("npz_sha256") != hashlib.sha256(blob).hexdigest():
            return None
        with np.load(io.BytesIO(blob), allow_pickle=False) as npz:
            arrays = {k: npz[k] for k in npz.files}
        return _from_disk(meta["layout"], arrays)
    except _UNREADABLE:
        return None


def _write(folder: Path, name: str, key: str, lmi: CompiledLMI) -> bool:
    """Write the entry (both files together, atomically); False when the folder is not usable."""
    from frictobs.errors import FrictobsError
    from frictobs.io.atomic import own_transaction, write_bytes, write_text

    buffer = io.BytesIO()
    np.savez(buffer, **lmi._arrays())
    blob = buffer.getvalue()
    meta = {
        "format": FORMAT,
        "key": key,
        "versions": _versions(),
        "npz_sha256": hashlib.sha256(blob).hexdigest(),
        "layout": lmi._layout(),
    }
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with own_transaction():
            write_bytes(folder / f"{name}.npz", blob, what="LMI store file")
            write_text(folder / f"{name}.json", json.dumps(meta), what="LMI store file")
    except (OSError, FrictobsError):
        return False
    return True


# -- building a map from cvxpy -----------------------------------------------------------------
def _probe_data(problem: Any) -> tuple[Any, Any, Any, Any]:
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        data, chain, inverse = problem.get_problem_data("CLARABEL", solver_opts={})
    return data, chain, inverse, data["dims"]


def _coo(A: Any) -> dict[tuple[int, int], float]:
    A = A.tocoo()
    out: dict[tuple[int, int], float] = {}
    for r, c, v in zip(A.row.tolist(), A.col.tolist(), A.data.tolist(), strict=True):
        out[(r, c)] = out.get((r, c), 0.0) + v
    return out


class _Fake:
    """A solver result for cvxpy's Clarabel interface: status, x, z (probing the linear maps)."""

    def __init__(self, x: np.ndarray, z: np.ndarray) -> None:
        self.status = "Solved"
        self.x = x.tolist()
        self.z = z.tolist()
        self.s = np.zeros_like(z).tolist()
        self.obj_val = 0.0
        self.obj_val_dual = 0.0
        self.solve_time = 0.0
        self.iterations = 0


def _unpacked(
    problem: Any, chain: Any, inverse: Any, x: np.ndarray, z: np.ndarray, handles: list, cons: dict
):
    problem.unpack_results(_Fake(x, z), chain, inverse)
    values = [np.asarray(v.value, dtype=float) for v in handles]
    duals = {k: np.asarray(c.dual_value, dtype=float) for k, c in cons.items()}
    return values, duals


def _build(kind: str, handles: dict) -> CompiledLMI | None:
    """Probe cvxpy for the map of one compiled problem and validate it (module docs); None when
    cvxpy's data or unpacking cannot be reproduced so."""
    from cvxpy.reductions.solvers.conic_solvers.clarabel_conif import CLARABEL

    if {k: str(v) for k, v in CLARABEL.STATUS_MAP.items()} != STATUS_MAP:
        return None
    problem, parameters = handles["problem"], handles["parameters"]
    variables, constraints = handles["variables"], handles["constraints"]
    params = tuple(
        _Param(name, tuple(int(s) for s in par.shape), bool(par.attributes.get("symmetric", False)))
        for name, par in parameters.items()
    )

    def assign(vector: np.ndarray) -> dict[str, np.ndarray]:
        at, values = 0, {}
        for p in params:
            chunk = vector[at : at + p.size]
            at += p.size
            if not p.shape:
                value = np.array(float(chunk[0]))
            elif p.symmetric:
                value = np.zeros(p.shape)
                value[np.triu_indices(p.shape[0])] = chunk
                value = value + np.triu(value, 1).T
            else:
                value = chunk.reshape(p.shape)
            parameters[p.name].value = value
            values[p.name] = value
        return values

    width = sum(p.size for p in params)
    assign(np.zeros(width))
    data0, chain, inverse, dims = _probe_data(problem)
    if getattr(dims, "exp", 0) or getattr(dims, "p3d", ()) or getattr(dims, "pnd", ()) or "P" in data0:
        return None  # cones or a quadratic objective the store does not carry
    rows, cols = data0["A"].shape
    probes = [(_coo(data0["A"]), np.asarray(data0["b"], float), np.asarray(data0["c"], float))]
    for j in range(width):
        e = np.zeros(width)
        e[j] = 1.0
        assign(e)
        d, _, _, dj = _probe_data(problem)
        if d["A"].shape != (rows, cols) or dj.zero != dims.zero or list(dj.psd) != list(dims.psd):
            return None
        probes.append((_coo(d["A"]), np.asarray(d["b"], float), np.asarray(d["c"], float)))
    pattern = sorted({rc for a, _, _ in probes for rc in a}, key=lambda rc: (rc[1], rc[0]))
    index = {rc: i for i, rc in enumerate(pattern)}
    A_map = np.zeros((len(pattern), width + 1))
    b_map = np.zeros((rows, width + 1))
    c_map = np.zeros((cols, width + 1))
    a0, b0, c0 = probes[0]
    for rc, v in a0.items():
        A_map[index[rc], width] = v
    b_map[:, width], c_map[:, width] = b0, c0
    for j, (a, b, c) in enumerate(probes[1:]):
        col = np.zeros(len(pattern))
        for rc, v in a.items():
            col[index[rc]] = v
        A_map[:, j] = col - A_map[:, width]
        b_map[:, j] = b - b0
        c_map[:, j] = c - c0
    indices = np.array([r for r, _ in pattern], dtype=np.int64)
    indptr = np.searchsorted(np.array([c for _, c in pattern], dtype=np.int64), np.arange(cols + 1))
    # the linear maps x -> variables and z -> multipliers, one unit probe each
    sizes = [int(np.prod(v.shape, dtype=int)) for v in variables]
    dual_shapes = {k: tuple(int(s) for s in c.shape) for k, c in constraints.items()}
    x_map = np.zeros((sum(sizes), cols))
    z_map = np.zeros((sum(int(np.prod(s, dtype=int)) for s in dual_shapes.values()), rows))
    for k in range(max(rows, cols)):
        x = np.zeros(cols)
        z = np.zeros(rows)
        if k < cols:
            x[k] = 1.0
        if k < rows:
            z[k] = 1.0
        vals, duals = _unpacked(problem, chain, inverse, x, z, variables, constraints)
        if k < cols:
            x_map[:, k] = np.concatenate([np.ravel(v, order="F") for v in vals])
        if k < rows and duals:
            z_map[:, k] = np.concatenate([np.ravel(duals[name], order="F") for name in dual_shapes])
    var_blocks, at = [], 0
    for v, size in zip(variables, sizes, strict=True):
        var_blocks.append(_Block(v.name(), tuple(int(s) for s in v.shape), at, at + size))
        at += size
    dual_blocks, at = [], 0
    for name, shape in dual_shapes.items():
        size = int(np.prod(shape, dtype=int))
        dual_blocks.append(_Block(name, shape, at, at + size))
        at += size
    lmi = CompiledLMI(
        kind=kind, params=params, A_map=A_map, b_map=b_map, c_map=c_map, indices=indices,
        indptr=indptr.astype(np.int64), zero=int(dims.zero), nonneg=int(dims.nonneg),
        soc=tuple(int(d) for d in dims.soc), psd=tuple(int(d) for d in dims.psd), x_map=x_map,
        variables=tuple(var_blocks), z_map=z_map, duals=tuple(dual_blocks),
    )  # fmt: skip
    return lmi if _validates(lmi, problem, params, assign, variables, constraints) else None


def _close(a: np.ndarray, b: np.ndarray) -> bool:
    a, b = np.asarray(a, float), np.asarray(b, float)
    scale = max(float(np.max(np.abs(b))) if b.size else 0.0, 1.0)
    return a.shape == b.shape and bool(np.all(np.abs(a - b) <= _VALIDATE_RTOL * scale))


def _validates(
    lmi: CompiledLMI, problem: Any, params: tuple, assign: Callable, variables: list, cons: dict
) -> bool:
    """The map against cvxpy at a seeded random parameter point and random x, z."""
    rng = np.random.default_rng(20240518)
    point = rng.standard_normal(sum(p.size for p in params))
    at = 0
    for p in params:  # a nonneg parameter (beta) gets a positive value
        if not p.shape:
            point[at] = abs(point[at]) + 0.5
        at += p.size
    values = assign(point)
    data, chain, inverse, dims = _probe_data(problem)
    A, b, c = lmi.data(values)
    dense = np.zeros((lmi.rows, lmi.cols))
    for j in range(lmi.cols):
        dense[A.indices[A.indptr[j] : A.indptr[j + 1]], j] = A.data[A.indptr[j] : A.indptr[j + 1]]
    if not (
        _close(dense, data["A"].toarray())
        and _close(b, data["b"])
        and _close(c, data["c"])
        and int(dims.zero) == lmi.zero
        and int(dims.nonneg) == lmi.nonneg
    ):
        return False
    x = rng.standard_normal(lmi.cols)
    z = rng.standard_normal(lmi.rows)
    theirs, duals = _unpacked(problem, chain, inverse, x, z, variables, cons)
    mine = lmi.values(x)
    if not all(_close(m, t) for m, t in zip(mine, theirs, strict=True)):
        return False
    got = lmi.multipliers(z)
    return set(got) == set(duals) and all(_close(got[k], duals[k]) for k in duals)


# -- the entry point ---------------------------------------------------------------------------
#: Entries this process has read or built, by (folder, key); None: refused (stay on cvxpy).
_MEMORY: dict[tuple[str, str], CompiledLMI | None] = {}


def compiled(
    kind: str,
    structure: tuple,
    *,
    source_file: str,
    handles: Callable[[], dict],
    builder: Callable | None = None,
) -> CompiledLMI | None:
    """The compiled map of one (kind, structure): from this process, the disk store, or built.

    Parameters
    ----------
    kind : str
        Which LMI ("margin", "conditioning", "fixed_gain").
    structure : tuple of int
        What fixes its shape (sizes, which limits).
    source_file : str
        The file of the LMI's builder (its content is part of the key).
    builder : callable, optional
        The function that builds the LMI (its compiled code is part of the key).
    handles : callable
        Builds (or returns the already compiled) cvxpy problem, called only when the entry must
        be built: a dict with ``problem``, ``parameters`` (name -> cvxpy Parameter, the
        decay rate included), ``variables`` (list, in the order of the solver's values) and
        ``constraints`` (name -> constraint whose multipliers are wanted).

    Returns
    -------
    CompiledLMI or None
        None when cvxpy's data could not be reproduced by an affine map (stay on cvxpy).
    """
    key = store_key(kind, structure, source_file, builder)
    folder = cache_dir()
    memo = (str(folder), key)
    if memo in _MEMORY:
        return _MEMORY[memo]
    name = _name(kind, structure, key)
    lmi = _read(folder, name, key)
    if lmi is None or lmi.kind != kind:
        try:
            lmi = _build(kind, handles())
        except (ValueError, KeyError, TypeError, IndexError, AttributeError, ImportError):
            lmi = None  # an unfamiliar cvxpy layout: the store is refused, cvxpy solves
        if lmi is not None:
            _write(folder, name, key, lmi)
    _MEMORY[memo] = lmi
    return lmi
