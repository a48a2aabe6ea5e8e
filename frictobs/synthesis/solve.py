"""Solving the LMIs of :mod:`frictobs.synthesis.lmi`, along three paths, with an explicit cache.

* ``"direct"`` (default): the conic data of the parametric problem as an affine map of the
  parameters, from the store of compiled LMIs (:mod:`frictobs.synthesis.store`: built once
  per structure from cvxpy's own data and validated against it, kept on disk); every solve
  forms ``A = map @ [p; 1]`` and calls Clarabel directly, and reads the variables and (when
  asked for) the multipliers through the stored linear maps: cvxpy is not imported when the
  store has the structure. When the store refuses a structure (cvxpy's data not reproduced),
  cvxpy compiles the problem once and every solve asks it for the conic data
  (``get_problem_data``) and calls Clarabel through ``solve_via_data``, reading the variables
  from the primal vector (a reader checked once against cvxpy's ``unpack_results``).
* ``"dpp"``: the same parameters, ``problem.solve`` (cvxpy's DPP cache).
* ``"rebuild"``: the problem is built and compiled again at every solve (the baseline).

A failed solve (``SolverError``, or a ``PanicException`` from Clarabel's Rust core, which
derives from ``BaseException``) is "no answer at this beta", never a crash and never
"infeasible": only a re-checked dual certificate (:mod:`frictobs.synthesis.bounds`) says that.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from frictobs.errors import InputError
from frictobs.synthesis import store
from frictobs.synthesis.lmi import (
    ConditioningLMI,
    Coordinates,
    MarginLMI,
    Structure,
    conditioning_lmi,
    conditioning_values,
    margin_lmi,
    margin_values,
)

__all__ = ["PATHS", "LMICache", "LMISolver", "SolvePath", "SolverPoint", "compiled_lmi"]

SolvePath = Literal["direct", "dpp", "rebuild"]
PATHS: tuple[str, ...] = ("direct", "dpp", "rebuild")
_OK = ("optimal", "optimal_inaccurate")


@dataclass(frozen=True, eq=False)
class SolverPoint:
    """Values of the LMI variables at a solve the solver called (nearly) optimal.

    ``objective`` is the margin s (margin LMI) or gamma (conditioning LMI).
    """

    P: np.ndarray
    Y: np.ndarray
    t: float
    kappa: np.ndarray
    objective: float
    status: str


def _solver_failure(exc: BaseException) -> bool:
    """True for errors that mean "this solve failed" (solver errors, Rust panics)."""
    return not isinstance(exc, (KeyboardInterrupt, SystemExit, GeneratorExit))


class LMICache:
    """Compiled parametric LMI problems, one per (kind, structure, solver).

    Pass one to :func:`frictobs.synthesis.observer.synthesize` (``cache=``) when designing for many
    plants of the same size (a gain search, a trade-off curve): the cvxpy compilation (tens of
    milliseconds) is then paid once per structure instead of once per synthesis. It is an
    explicit object, not module state; do not share one between threads.
    """

    def __init__(self) -> None:
        self._problems: dict[tuple, Any] = {}
        self.hits = 0
        self.misses = 0

    def get(self, kind: str, structure: Structure, solver: str, build: Callable[[Structure], Any]) -> Any:
        key = (kind, structure, solver)
        lmi = self._problems.get(key)
        if lmi is None:
            self.misses += 1
            lmi = build(structure)
            self._problems[key] = lmi
        else:
            self.hits += 1
        return lmi


_BUILDERS = {
    "margin": (margin_lmi, margin_values),
    "conditioning": (conditioning_lmi, conditioning_values),
}


class LMISolver:
    """Solves one kind of LMI ("margin" or "conditioning") for data of one structure.

    Parameters
    ----------
    kind : {"margin", "conditioning"}
    structure : Structure
        Sizes and limits (what fixes the compiled problem).
    path : {"direct", "dpp", "rebuild"}
        How each solve is carried out (module docstring).
    solver : str
        cvxpy solver name: "CLARABEL" (default) or "SCS" for comparison.
    cache : LMICache, optional
        Re-use compiled problems across solvers of the same structure.
    """

    def __init__(
        self,
        kind: str,
        structure: Structure,
        *,
        path: SolvePath = "direct",
        solver: str = "CLARABEL",
        cache: LMICache | None = None,
    ) -> None:
        if path not in PATHS:
            raise InputError(f"path must be one of {PATHS}, received {path!r}")
        if kind not in _BUILDERS:
            raise InputError(f"kind must be 'margin' or 'conditioning', received {kind!r}")
        self.kind = kind
        self.structure = structure
        self.path = path
        self.solver = solver
        self._build, self._values = _BUILDERS[kind]
        self.solves = 0
        self.failures = 0
        self.solve_seconds = 0.0
        self.compile_seconds = 0.0
        #: status of the last solve: a cvxpy status string, or "error" when the solver raised
        self.last_status = ""
        self._reader: _PrimalReader | None = None
        self._last: tuple | None = None
        self._lmi: MarginLMI | ConditioningLMI | None = None
        self._cache = cache
        #: the stored map of the "direct" path (None: cvxpy's data per solve, or another path)
        self.compiled: store.CompiledLMI | None = None
        if path != "rebuild":
            start = time.perf_counter()
            if path == "direct" and solver == "CLARABEL":
                self.compiled = compiled_lmi(kind, structure, cache=cache)
            if self.compiled is None:
                self._lmi = self._problem()
            self.compile_seconds += time.perf_counter() - start

    def _problem(self) -> MarginLMI | ConditioningLMI:
        if self._cache is None:
            return self._build(self.structure)
        return self._cache.get(self.kind, self.structure, self.solver, self._build)

    def solve(self, coords: Coordinates, beta: float, **options: float) -> SolverPoint | None:
        """Solve at decay rate ``beta`` [1/s] in ``coords``; None when not (nearly) optimal.

        The multipliers of the last solve are available from :meth:`last_duals`."""
        if coords.structure != self.structure:
            raise InputError(f"data of structure {coords.structure} given to a solver for {self.structure}")
        self.solves += 1
        start = time.perf_counter()
        try:
            with warnings.catch_warnings():
                # "Solution may be inaccurate": the independent re-check decides, not the status
                warnings.simplefilter("ignore", UserWarning)
                status, values = self._run(coords, beta / coords.w0, options)
        except BaseException as exc:
            if not _solver_failure(exc):
                raise
            self.failures += 1
            self.last_status = "error"
            return None
        finally:
            self.solve_seconds += time.perf_counter() - start
        self.last_status = status
        if status not in _OK or values is None or any(v is None for v in values):
            return None
        P, Y, t, kappa, obj = values
        return SolverPoint(
            P=np.array(P, dtype=float),
            Y=np.array(Y, dtype=float).reshape(self.structure.n, -1),
            t=float(np.asarray(t).item()),
            kappa=np.array(kappa, dtype=float).ravel(),
            objective=float(np.asarray(obj).item()),
            status=status,
        )

    def last_duals(self) -> dict[str, np.ndarray]:
        """Multipliers of the last solve by constraint name (margin LMI; empty if unavailable)."""
        if self._last is None:
            return {}
        if self._last[0] == "store":
            return self.compiled.multipliers(self._last[1]) if self._last[1] is not None else {}  # type: ignore[union-attr]
        lmi, raw = self._last[0], self._last[1]
        if raw is not None:
            chain, inverse = self._last[2], self._last[3]
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", UserWarning)
                    lmi.problem.unpack_results(raw, chain, inverse)
            except BaseException as exc:
                if not _solver_failure(exc):
                    raise
                return {}
            self._last = (lmi, None, None, None)
        out = {}
        for name, con in getattr(lmi, "constraints", {}).items():
            if con.dual_value is not None:
                out[name] = np.array(con.dual_value, dtype=float)
        return out

    # -- paths -----------------------------------------------------------------------------
    def _set(self, lmi: Any, coords: Coordinates, b: float, options: dict) -> None:
        for name, value in self._values(coords, **options).items():
            lmi.params[name].value = value
        lmi.beta.value = max(float(b), 0.0)

    def _run(self, coords: Coordinates, b: float, options: dict) -> tuple[str, list | None]:
        if self.compiled is not None:
            values = {**self._values(coords, **options), "beta": max(float(b), 0.0)}
            self._last = None
            status, x, z = self.compiled.solve(values)
            self._last = ("store", z)
            if status not in _OK or x is None:
                return status, None
            return status, self.compiled.values(x)
        if self.path == "rebuild":
            start = time.perf_counter()
            lmi = self._build(self.structure)
            self.compile_seconds += time.perf_counter() - start
        else:
            lmi = self._lmi
        self._set(lmi, coords, b, options)
        self._last = None
        if self.path != "direct":
            lmi.problem.solve(solver=self.solver, **self._opts())
            self._last = (lmi, None, None, None)
            return lmi.problem.status, [v.value for v in lmi.variables]
        data, chain, inverse = lmi.problem.get_problem_data(self.solver, solver_opts=self._opts())
        raw = chain.solve_via_data(lmi.problem, data, False, False, self._opts())
        if self._reader is None and self.solver == "CLARABEL":
            try:
                self._reader = _PrimalReader(chain, inverse, lmi.variables)
            except (KeyError, ValueError, IndexError, AttributeError, ImportError):
                self._reader = None  # an unfamiliar cvxpy layout: unpack_results it is
        reader = self._reader
        if reader is not None and reader.validated:
            self._last = (lmi, raw, chain, inverse)
            status = reader.status(raw)
            if status not in _OK:
                return status, None
            return status, reader.values(np.asarray(raw.x))
        lmi.problem.unpack_results(raw, chain, inverse)
        self._last = (lmi, None, None, None)
        values = [v.value for v in lmi.variables]
        if reader is not None and lmi.problem.status in _OK:
            # first use: the reader must reproduce cvxpy's own unpacking, else it is dropped
            reader.validate(reader.values(np.asarray(raw.x)), values)
            if not reader.validated:
                self._reader = None
        return lmi.problem.status, values

    def _opts(self) -> dict:
        if self.solver == "SCS":
            return {"eps_abs": 1e-9, "eps_rel": 1e-9, "max_iters": 20000}
        return {}


def _handles(lmi: MarginLMI | ConditioningLMI) -> dict:
    return {
        "problem": lmi.problem,
        "parameters": {**lmi.params, "beta": lmi.beta},
        "variables": lmi.variables,
        "constraints": dict(getattr(lmi, "constraints", {})),
    }


def compiled_lmi(
    kind: str, structure: Structure, *, cache: LMICache | None = None
) -> store.CompiledLMI | None:
    """The stored map of the margin or conditioning LMI of ``structure`` (built from cvxpy's
    compilation, shared through ``cache``, when the store lacks it); None when refused."""
    from frictobs.synthesis import lmi as lmi_module

    build = _BUILDERS[kind][0]

    def handles() -> dict:
        problem = build(structure) if cache is None else cache.get(kind, structure, "CLARABEL", build)
        return _handles(problem)

    key = (structure.n, structure.m, structure.disk, structure.kbound)
    return store.compiled(kind, key, source_file=lmi_module.__file__, handles=handles, builder=build)


class _PrimalReader:
    """Reads the LMI variables straight from Clarabel's primal vector x.

    cvxpy's ``unpack_results`` costs about 1 ms, more than Clarabel's solve of the arm's LMI.
    The variables' offsets in x come from cvxpy's own inverse data (matrix stuffing, and the
    symmetric-variable reduction, inverted with cvxpy's ``recover_value_for_leaf``). The
    reader is trusted only after it reproduced ``unpack_results`` on a first solve.
    """

    def __init__(self, chain: Any, inverse: Any, handles: list) -> None:
        from cvxpy.reductions.cvx_attr2constr import recover_value_for_leaf
        from cvxpy.reductions.solvers.conic_solvers.clarabel_conif import CLARABEL

        self._recover = recover_value_for_leaf
        self._status_map = dict(CLARABEL.STATUS_MAP)
        names = [type(r).__name__ for r in chain.reductions]
        stuffing = inverse[names.index("ConeMatrixStuffing")]
        id2new = inverse[names.index("CvxAttr2Constr")][0] if "CvxAttr2Constr" in names else {}
        self._plan = []
        for v in handles:
            new = id2new.get(v.id, v)
            offset = stuffing.var_offsets[new.id]  # KeyError: layout not understood
            shape = stuffing.var_shapes[new.id]
            self._plan.append((v, new is not v, offset, int(np.prod(shape)), shape))
        self.validated = False

    def status(self, raw: Any) -> str:
        return self._status_map.get(str(raw.status), "solver_error")

    def values(self, x: np.ndarray) -> list:
        out = []
        for v, reduced, offset, size, shape in self._plan:
            value = np.reshape(x[offset : offset + size], shape, order="F")
            out.append(self._recover(v, value) if reduced else value)
        return out

    def validate(self, mine: list, theirs: list) -> None:
        self.validated = all(
            b is not None and np.allclose(np.asarray(a, float), np.asarray(b, float), rtol=1e-12, atol=1e-14)
            for a, b in zip(mine, theirs, strict=True)
        )
