"""The torque limit and a design: the certified no-saturation region and the predicted peak torque.

For a design whose plant has a torque limit (``max_torque``) and a start (the observer's initial
state ``xhat0`` and the plant's start ``x0``, a point or a box), :func:`torque_report` gives
the largest multiple of that start from which the torque provably never reaches the limit,
and a proven bound on the peak torque from the start itself, for the design's N (the
invariant-ellipsoid certificate of :mod:`frictobs.synthesis.saturation`, re-derived by
:func:`frictobs.checks.torque.check_region`). :func:`design_for_limit` chooses N instead: the
fastest feedback (largest decay of ``V = xh'Q^-1 xh + e'S e``) whose bound stays below the
limit from the start.

The certificate is the continuous-time loop's (eq. 9-12, with the observer error's ellipsoid
chosen with Q); a sampled controller is simulated, not covered by it. Below the limit the loop
is the unsaturated one, so Theorems 1 and 2 apply as they are.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from frictobs._validate import as_vector
from frictobs.checks.torque import RegionCheck, check_region
from frictobs.errors import CertificateError, InputError
from frictobs.model.paper import FIG4_X0, FIG4_XHAT0
from frictobs.model.problem import Problem
from frictobs.model.units import ROTARY, Units

__all__ = ["TorqueReport", "compensation_bounds", "design_for_limit", "limited_design", "start_vertices",
           "torque_report"]  # fmt: skip


def compensation_bounds(friction: Any, gain: float = 1.0) -> tuple[float, float]:
    """``(c max(Fs+, Fs-), c max(|Fv+|, |Fv-|))``: ``|c F(v)| <= first + second |v|`` (eq. 11)."""
    fs = max(friction.static_limits)
    fv = max(abs(friction.positive.Fv), abs(friction.negative.Fv))
    return gain * fs, gain * fv


def start_vertices(n: int, x0: Any = None, x0_box: Any = None) -> np.ndarray:
    """The corners of the plant's start set: ``x0`` (default the Fig. 4 start for n = 2), or the
    box ``x0 +- x0_box`` (half widths, >= 0) around it; shape (q, n)."""
    if x0 is None:
        if n != 2:
            raise InputError(f"x0 is needed for a plant with n = {n} states (the default is Fig. 4's, n = 2)")
        x0 = FIG4_X0
    c = as_vector("x0", x0, n)
    if x0_box is None:
        return c.reshape(1, n)
    w = as_vector("x0_box", x0_box, n)
    if np.any(w < 0):
        raise InputError(f"x0_box holds half widths, each >= 0, received {w.tolist()}")
    return np.array([c + np.array(s) * w for s in itertools.product((-1.0, 1.0), repeat=n)])


@dataclass(frozen=True)
class TorqueReport:
    """The torque limit, the certified region and the predicted peak of one design and start.

    Attributes
    ----------
    limit : (lo, hi)
        The drive's limit [N m].
    xhat0 : tuple
        Observer initial state.
    x0_vertices : tuple of tuples
        Corners of the plant's start set.
    N : tuple
        The feedback gain the region is for.
    feedback : {"design", "chosen for the limit"}
        Whether N is the design's or chosen by :func:`design_for_limit`.
    Q, S : tuple of tuples
        The ellipsoid ``V = xh'Q^-1 xh + e'S e <= r0`` (:mod:`frictobs.synthesis.saturation`).
    check : RegionCheck
        The numbers re-derived in numpy: the certified decay, the start level r0, the peak bound
        ``peak_bound`` [N m] and the region ``scale`` (largest certified multiple of the start).
    feedback_decay : float
        ``-max Re eig(A + B N)`` [1/s].
    unlimited_decay : float or None
        The same for the design's own N when N was chosen for the limit (the speed given up).
    solves : int
        SDP solves.
    """

    limit: tuple[float, float]
    xhat0: tuple[float, ...]
    x0_vertices: tuple[tuple[float, ...], ...]
    N: tuple[float, ...]
    feedback: str
    Q: tuple[tuple[float, ...], ...]
    S: tuple[tuple[float, ...], ...]
    check: RegionCheck
    feedback_decay: float
    unlimited_decay: float | None = None
    solves: int = 0

    @property
    def inside(self) -> bool:
        """The requested start is certified: the torque never reaches the limit from it."""
        return self.check.passed

    def lines(self, *, units: Units = ROTARY) -> list[str]:
        """Readable lines, labelled as the synthesize and verify summaries (in ``units``)."""
        c, u = self.check, units
        lo, hi = self.limit
        start = (
            "x0 = " + str(list(self.x0_vertices[0]))
            if len(self.x0_vertices) == 1
            else (f"x0 in a box of {len(self.x0_vertices)} corners")
        )
        out = [
            f"  {u.force_noun + ' limit':<12} [{lo:g}, {hi:g}] {u.force}; start {start}, "
            f"xhat0 = {list(self.xhat0)}",
            f"    region     certified no-saturation region: {c.scale:.4g} x the start (V = xh'Q^-1 xh + "
            f"e'S e <= {c.start_level * c.scale**2:.4g}, decay {c.decay:.4g} 1/s; re-checked in numpy)"
            if c.valid
            else "    region     no certified region (the ellipsoid failed its numpy re-check)",
            f"    peak       predicted peak {u.force_noun} from the start <= {c.peak_bound:.4g} {u.force} "
            "(proven bound, "
            + ("inside the limit)" if self.inside else "BEYOND the limit: the start is outside the region)"),
            f"    feedback   N = {[float(f'{v:.4g}') for v in self.N]} ({self.feedback}); decay of A + B N "
            f"{self.feedback_decay:.4g} 1/s"
            + (
                "" if self.unlimited_decay is None else f" (unlimited design: {self.unlimited_decay:.4g} 1/s)"
            ),
        ]
        return out

    def to_dict(self) -> dict[str, Any]:
        c = self.check
        return {
            "max_torque": list(self.limit), "xhat0": list(self.xhat0),
            "x0_vertices": [list(v) for v in self.x0_vertices], "N": list(self.N), "feedback": self.feedback,
            "Q": [list(r) for r in self.Q], "S": [list(r) for r in self.S], "inside": self.inside,
            "region_scale": c.scale, "peak_torque_bound": c.peak_bound, "start_level": c.start_level,
            "decay": c.decay, "feedback_decay": self.feedback_decay, "unlimited_decay": self.unlimited_decay,
            "scope": "continuous-time loop of eq. (9)-(12) below the limit; a sampled one is simulated",
        }  # fmt: skip


def _data(design: Any, xhat0: np.ndarray, vertices: np.ndarray) -> Any:
    from frictobs.synthesis.saturation import TorqueData

    p = design.plant
    if p.max_torque is None:
        raise InputError(f"plant {p.name!r} has no torque limit: give `max_torque`")
    if p.friction is None:
        raise InputError(f"plant {p.name!r} has no friction model; the compensation's torque needs one")
    M, H = design.problem.error_matrices(design.gains)
    fs, fv = compensation_bounds(p.friction)
    return TorqueData(A=p.A, B=p.B, C=p.C, E=p.E, L=design.L, k=design.k, M=M, H=H.ravel(),
                      beta=_beta(design), xhat0=xhat0, e0=vertices - xhat0, Fs=fs, Fv=fv)  # fmt: skip


def _beta(design: Any) -> float:
    """The design's certified decay rate (a verification's: its certificate's, or its supremum)."""
    beta = getattr(design, "beta", None)
    if beta is None and getattr(design, "certificate", None) is not None:
        beta = design.certificate.beta
    if beta is None:
        beta = getattr(design, "beta_sup", None)
    return float(beta) if beta is not None and math.isfinite(beta) else math.inf


def _start(design: Any, x0: Any, xhat0: Any, x0_box: Any) -> tuple[np.ndarray, np.ndarray]:
    n, p = design.plant.n, design.plant
    missing = [name for name, value in (("x0", x0), ("xhat0", xhat0)) if value is None]
    if p.units != "rotary" and missing:
        raise InputError(
            f"the start of the move is needed for the {p.unit.force_noun} limit of {p.name!r}, a linear "
            f"axis: the default (the Fig. 4 start) is the paper's arm's; give "
            f"{' and '.join(f'`{m}`' for m in missing)} ({n} numbers each, in {p.unit.position} and "
            f"{p.unit.velocity})"
        )
    vertices = start_vertices(n, x0, x0_box)
    if xhat0 is None:
        if n != 2:
            raise InputError(f"xhat0 is needed for a plant with n = {n} states")
        xhat0 = FIG4_XHAT0
    return vertices, as_vector("xhat0", xhat0, n)


def _report(design: Any, data: Any, pt: Any, vertices: np.ndarray, feedback: str, solves: int,
            unlimited: float | None) -> TorqueReport:  # fmt: skip
    p = design.plant
    lo, hi = p.max_torque
    chk = check_region(A=p.A, B=p.B, C=p.C, E=p.E, L=design.L, k=design.k, lam=design.lam, N=pt.N, Q=pt.Q,
                       S=pt.S, a=pt.a, xhat0=data.xhat0, x0_vertices=vertices, Fs=data.Fs, Fv=data.Fv,
                       lo=lo, hi=hi)  # fmt: skip
    N = np.asarray(pt.N, dtype=float).ravel()
    decay = -float(np.max(np.linalg.eigvals(p.A + p.B @ N.reshape(1, -1)).real))
    return TorqueReport(
        limit=(lo, hi), xhat0=tuple(data.xhat0.tolist()),
        x0_vertices=tuple(tuple(v) for v in vertices.tolist()),
        N=tuple(N.tolist()), feedback=feedback, Q=tuple(tuple(r) for r in pt.Q.tolist()),
        S=tuple(tuple(r) for r in pt.S.tolist()), check=chk,
        feedback_decay=decay, unlimited_decay=unlimited, solves=solves,
    )  # fmt: skip


def torque_report(design: Any, *, x0: Any = None, xhat0: Any = None, x0_box: Any = None) -> TorqueReport:
    """The certified region and predicted peak torque of ``design``'s own N (module docstring).

    Parameters
    ----------
    design : Design or Verification
        With a feedback gain N and a plant with ``max_torque`` (any result with ``problem`` and
        ``gains``).
    x0, xhat0 : (n,) array_like, optional
        Plant and observer start (default the Fig. 4 experiment's for n = 2).
    x0_box : (n,) array_like, optional
        Half widths of a box of plant starts around ``x0``.
    """
    from frictobs.synthesis.saturation import region_lmi, solve_torque_lmi

    if design.N is None:
        raise InputError("the design has no feedback gain N")
    vertices, xh0 = _start(design, x0, xhat0, x0_box)
    data = _data(design, xh0, vertices)
    decay = -float(np.max(np.linalg.eigvals(design.plant.A + design.plant.B @ design.N).real))
    if not decay > 0.0:
        raise InputError(f"A + B N is not Hurwitz (decay {decay:.4g} 1/s): no no-saturation region exists")
    a = 1e-3 * min(decay, data.beta)  # a little decay: the numpy re-check needs room (Weyl)
    pt = solve_torque_lmi(region_lmi(data, design.N), a)
    if pt is None:
        from frictobs.errors import NumericalError

        raise NumericalError(
            "the region LMI found no answer (Clarabel); no no-saturation region is certified"
        )
    return _report(design, data, pt, vertices, "design", 1, None)


def design_for_limit(
    design: Any, *, x0: Any = None, xhat0: Any = None, x0_box: Any = None
) -> tuple[Any, TorqueReport]:
    """``design`` with N chosen for its plant's torque limit, and its report (module docstring).

    Raises
    ------
    InfeasibleError
        No N keeps the torque below the limit from the start.
    CertificateError
        The chosen ellipsoid fails its numpy re-check.
    """
    from frictobs.synthesis.saturation import feedback_for_limit, margin_of

    vertices, xh0 = _start(design, x0, xhat0, x0_box)
    data = _data(design, xh0, vertices)
    lo, hi = design.plant.max_torque
    p = design.plant

    def rechecked(pt: Any) -> bool:  # the solver's point counts only if numpy re-derives it
        return check_region(A=p.A, B=p.B, C=p.C, E=p.E, L=design.L, k=design.k, lam=design.lam, N=pt.N,
                            Q=pt.Q, S=pt.S, a=pt.a, xhat0=data.xhat0, x0_vertices=vertices, Fs=data.Fs,
                            Fv=data.Fv, lo=lo, hi=hi).passed  # fmt: skip

    pt, solves = feedback_for_limit(
        data, margin_of(lo, hi, data.Fs), a_max=data.beta, force=p.unit.force, accept=rechecked
    )
    unlimited = None
    if design.N is not None:
        unlimited = -float(np.max(np.linalg.eigvals(design.plant.A + design.plant.B @ design.N).real))
    report = _report(design, data, pt, vertices, "chosen for the limit", solves, unlimited)
    if not report.inside:
        raise CertificateError(
            "the feedback chosen for the torque limit fails its numpy re-check "
            f"(decay {report.check.decay:.3g}, "
            f"peak bound {report.check.peak_bound:.4g} {design.plant.unit.force}, region scale "
            f"{report.check.scale:.4g})"
        )
    gains = design.gains.with_N(pt.N)
    stats = replace(design.stats, feedback="torque-limit LMI")
    return replace(design, gains=gains, stats=stats), report


def limited_design(design: Any, max_torque: Any) -> Any:
    """``design`` with its plant's torque limit replaced (``U``, ``(lo, hi)``; None keeps it)."""
    if max_torque is None:
        return design
    prob = design.problem
    plant = prob.plant.with_max_torque(max_torque)
    return replace(design, problem=Problem(plant, prob.lam, prob.limits, prob.lambda_source))
