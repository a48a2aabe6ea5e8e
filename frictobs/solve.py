"""Solving the LMIs of :mod:`frictobs.lmi` at a given decay rate, along three paths.

* ``"direct"`` (default): cvxpy compiles the problem once; since beta enters the conic data
  affinely, A(beta) = A0 + beta A1 is formed from two compilations and every bisection step
  calls Clarabel through cvxpy's ``solve_via_data`` at solver speed, reading the variables
  from the primal vector (checked once against cvxpy's ``unpack_results``).
* ``"dpp"``: beta is a cvxpy ``Parameter``; ``problem.solve`` re-applies it (DPP cache).
* ``"rebuild"``: the problem is built and compiled again at every step (the baseline).

A failed solve (``SolverError``, or a ``PanicException`` from Clarabel's Rust core, which
derives from ``BaseException``) is "not certified at this beta", never a crash.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass
from typing import Literal

import numpy as np

from .lmi import LMIProblem, ScaledData, build_lmi, set_data

__all__ = ["PATHS", "LMISolver", "SolverPoint"]

Path = Literal["direct", "dpp", "rebuild"]
PATHS: tuple[str, ...] = ("direct", "dpp", "rebuild")


@dataclass(frozen=True, eq=False)
class SolverPoint:
    """Values of the LMI variables at a solve that the solver called (nearly) optimal."""

    P: np.ndarray
    Y: np.ndarray
    t: float
    kappa: np.ndarray
    status: str


def _solver_failure(exc: BaseException) -> bool:
    """True for errors that mean "this solve failed" (solver errors, Rust panics)."""
    return not isinstance(exc, (KeyboardInterrupt, SystemExit, GeneratorExit))


class LMICache:
    """Compiled parametric LMI problems, one per structure (n, m, limits imposed, solver).

    Pass one to :func:`frictobs.synthesis.synthesize` (``cache=``) when designing for many
    plants of the same size, e.g. in a gain search: the cvxpy compilation (about 40 ms) is
    then paid once per structure instead of once per synthesis. The cache is an explicit
    object, not module state; do not share one between threads.
    """

    def __init__(self) -> None:
        self._problems: dict[tuple, LMIProblem] = {}
        self.hits = 0
        self.misses = 0

    def get(self, data: ScaledData, solver: str) -> LMIProblem:
        """A parametric problem for ``data``'s structure, holding ``data``'s values."""
        from .lmi import _structure

        key = (*_structure(data), solver)
        lmi = self._problems.get(key)
        if lmi is None:
            self.misses += 1
            lmi = build_lmi(data, parametric=True)
            self._problems[key] = lmi
            return lmi
        self.hits += 1
        return set_data(lmi, data)


class LMISolver:
    """Feasibility of the Theorem 1 LMIs at a decay rate beta, one compilation per instance.

    Parameters
    ----------
    data : ScaledData
        Problem data in internal units.
    path : {"direct", "dpp", "rebuild"}
        How each solve is carried out (see the module docstring).
    solver : str
        cvxpy solver name; ``"CLARABEL"`` (default) or ``"SCS"`` for comparison.
    cache : LMICache, optional
        Re-use compiled problems across solvers of the same structure.
    """

    def __init__(
        self,
        data: ScaledData,
        *,
        path: Path = "direct",
        solver: str = "CLARABEL",
        cache: LMICache | None = None,
    ) -> None:
        import cvxpy as cp

        if path not in PATHS:
            raise ValueError(f"path must be one of {PATHS}, received {path!r}")
        self.data = data
        self.path = path
        self.solver = solver
        self.solves = 0
        self.failures = 0
        self.solve_seconds = 0.0
        #: status of the last solve: a cvxpy status string, or "error" when the solver raised
        self.last_status = ""
        self._cp = cp
        self._lmi: LMIProblem | None = None
        if path in ("direct", "dpp"):
            self._lmi = build_lmi(data, parametric=True) if cache is None else cache.get(data, solver)
        self.compiles = 0
        self._prepare()

    def _prepare(self) -> None:
        """For the direct path: the conic data A(beta) = A0 + beta A1 of the current data."""
        if self.path != "direct":
            return
        lmi = self._lmi
        lmi.beta.value = 0.0
        d0, self._chain, self._inverse = lmi.problem.get_problem_data(self.solver, solver_opts=self._opts())
        lmi.beta.value = 1.0
        d1, _, _ = lmi.problem.get_problem_data(self.solver, solver_opts=self._opts())
        self.compiles += 1
        self._reader = None
        if self.solver == "CLARABEL":
            try:
                self._reader = _PrimalReader(self._chain, self._inverse, self._handles(lmi))
            except (KeyError, ValueError, IndexError, AttributeError, ImportError):
                self._reader = None  # an unfamiliar cvxpy layout: unpack_results it is
        self._data0 = d0
        self._A0 = d0["A"]
        self._A1 = d1["A"] - d0["A"]

    def set_data(self, data: ScaledData) -> None:
        """New problem data of the same structure (e.g. a better scaling): no recompilation
        on the compile-once paths, only new parameter values."""
        self.data = data
        if self._lmi is not None:
            self._lmi = set_data(self._lmi, data)
        self._prepare()

    def _opts(self) -> dict:
        if self.solver == "CLARABEL":
            return {}
        if self.solver == "SCS":
            return {"eps_abs": 1e-9, "eps_rel": 1e-9, "max_iters": 20000}
        return {}

    def solve(self, beta: float) -> SolverPoint | None:
        """Solve at decay rate ``beta`` (internal units); None when not (nearly) optimal."""
        self.solves += 1
        start = time.perf_counter()
        try:
            with warnings.catch_warnings():
                # "Solution may be inaccurate": the independent re-check decides, not the status
                warnings.simplefilter("ignore", UserWarning)
                status, values = self._run(beta)
        except BaseException as exc:
            if not _solver_failure(exc):
                raise
            self.failures += 1
            self.last_status = "error"
            return None
        finally:
            self.solve_seconds += time.perf_counter() - start
        self.last_status = status
        if status not in ("optimal", "optimal_inaccurate") or values is None or values[0] is None:
            return None
        P, Y, t, kappa = values
        return SolverPoint(
            P=np.array(P, dtype=float),
            Y=np.array(Y, dtype=float).reshape(self.data.Abar.shape[0], -1),
            t=float(np.asarray(t).item()),
            kappa=np.array(kappa, dtype=float).ravel(),
            status=status,
        )

    def _handles(self, lmi: LMIProblem) -> list:
        return [lmi.P, lmi.Y, lmi.t, lmi.kappa]

    def _unpacked(self, lmi: LMIProblem) -> tuple[str, list | None]:
        return lmi.problem.status, [h.value for h in self._handles(lmi)]

    def _run(self, beta: float) -> tuple[str, list | None]:
        """(cvxpy status, [P, Yt, t, kappa] values or None) of one solve."""
        if self.path == "direct":
            lmi = self._lmi
            data = dict(self._data0)
            data["A"] = self._A0 + beta * self._A1
            raw = self._chain.solve_via_data(lmi.problem, data, False, False, self._opts())
            if self._reader is not None:
                status = self._reader.status(raw)
                if status not in ("optimal", "optimal_inaccurate"):
                    return status, None
                values = self._reader.values(np.asarray(raw.x))
                if self._reader.validated:
                    return status, values
                # first use: the reader must reproduce cvxpy's own unpacking, else it is dropped
                lmi.problem.unpack_results(raw, self._chain, self._inverse)
                self._reader.validate(values, self._unpacked(lmi)[1])
                if not self._reader.validated:
                    self._reader = None
                return self._unpacked(lmi)
            lmi.problem.unpack_results(raw, self._chain, self._inverse)
            return self._unpacked(lmi)
        if self.path == "dpp":
            lmi = self._lmi
            lmi.beta.value = beta
        else:
            lmi = build_lmi(self.data, beta=beta)
        lmi.problem.solve(solver=self.solver, **self._opts())
        return self._unpacked(lmi)


class _PrimalReader:
    """Reads the LMI variables straight from Clarabel's primal vector x.

    cvxpy's ``unpack_results`` costs about 1 ms, more than Clarabel's solve of the arm's LMI.
    The variables' offsets in x come from cvxpy's own inverse data (matrix stuffing, and the
    symmetric-variable reduction, inverted with cvxpy's ``recover_value_for_leaf``). The
    reader is trusted only after it reproduced ``unpack_results`` on a first solve.
    """

    def __init__(self, chain, inverse, handles: list) -> None:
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

    def status(self, raw) -> str:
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
