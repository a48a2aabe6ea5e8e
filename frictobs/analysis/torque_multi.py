"""Per-element torque limits and a p-element design: N for the limits, or the region of a given N.

For a :class:`~frictobs.synthesis.multi.MultiDesign` (p friction elements, p inputs, u in R^p),
per-element limits ``[lo_i, hi_i]`` and a start (the observer's ``xhat0`` and the plant's ``x0``,
a point or a box), :func:`feedback_for_limit_multi` chooses the fastest N (p x n: the largest
decay of ``V = xh'Q^-1 xh + e'S e``) whose proven peak torque of every element stays within its
limit from that start, or, for a given N (or the N that
:func:`~frictobs.synthesis.multi_feedback.place_multi` places at given poles), gives the largest
multiple of the start from which no element's torque provably reaches its limit and the proven
peak per element (the invariant-ellipsoid certificate of
:mod:`frictobs.synthesis.saturation_multi`). Every reported number is re-derived from (N, Q, S)
in numpy by :func:`frictobs.checks.torque.check_region_multi`.

The certificate is the continuous-time loop's (eq. 9-14 per element, with the compensation equal
to the observer's friction estimate, eq. 11); a sampled controller, and the simulator's ramp of
the compensation while an observer element sticks, are simulated, not covered by it. Below the
limits the loop is the unsaturated one, so the p-element Theorems 1 and 2
(:func:`~frictobs.checks.multi.theorem2_multi`) apply as they are. This is the p-element
counterpart of :mod:`frictobs.analysis.torque`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from frictobs._validate import as_vector
from frictobs.analysis.torque import compensation_bounds, start_vertices
from frictobs.checks.torque import MultiRegionCheck, check_region_multi
from frictobs.controller.saturation import torque_limits
from frictobs.errors import CertificateError, InputError, NumericalError, ShapeError

__all__ = ["MultiTorqueReport", "element_limits", "feedback_for_limit_multi"]

#: The decay a of the region LMI of a given N, as a fraction of min(decay of A + B N, beta): a
#: little decay, so that the numpy re-check (Weyl) has room (as for p = 1).
REGION_DECAY_FRACTION = 1e-3


def element_limits(max_torque: Any, p: int) -> tuple[tuple[float, float], ...]:
    """The p limits ``(lo_i, hi_i)`` [N m, or N for a linear element] of ``max_torque``: a number
    U > 0 (``[-U, U]`` for every element), or a sequence of p entries, each a number ``U_i`` or a
    pair ``[lo_i, hi_i]`` with ``lo_i < 0 < hi_i``; for p = 1 also the p = 1 pair ``[lo, hi]``.

    Raises
    ------
    InputError
        Anything else (the message names ``max_torque`` and what was received).
    """
    if isinstance(max_torque, (list, tuple, np.ndarray)) and not isinstance(max_torque, str):
        items = list(max_torque)
        if p == 1 and len(items) == 2 and all(np.ndim(v) == 0 for v in items):
            return (_limit(items, "max_torque"),)
        if len(items) != p:
            raise InputError(
                f"`max_torque` must be one number U for all {p} elements or one entry per element "
                f"(U_i or [lo_i, hi_i]), received {len(items)} entries: {max_torque!r}"
            )
        return tuple(_limit(v, f"max_torque[{i}]") for i, v in enumerate(items))
    return (_limit(max_torque, "max_torque"),) * p


def _limit(value: Any, name: str) -> tuple[float, float]:
    if value is None:
        raise InputError(f"`{name}` is needed: a number U > 0 or a pair [lo, hi], received None")
    got = torque_limits(value, name=name)
    assert got is not None
    return got


@dataclass(frozen=True)
class MultiTorqueReport:
    """Per-element torque limits, the certified region and the proven peaks of one N and start.

    Attributes
    ----------
    limits : tuple of (lo_i, hi_i)
        Each element's limit [N m, or N for a linear element].
    xhat0 : tuple
        Observer initial state.
    x0_vertices : tuple of tuples
        Corners of the plant's start set.
    N : tuple of tuples
        The feedback gain (p x n) the region is for.
    feedback : {"given", "placed at the given poles", "chosen for the limit"}
        Where N came from.
    Q, S : tuple of tuples
        The ellipsoid ``V = xh'Q^-1 xh + e'S e <= r0`` (:mod:`frictobs.synthesis.saturation_multi`).
    t : tuple of float
        The multipliers of ``S B = H' T`` (the solver's, repaired).
    check : MultiRegionCheck
        The numbers re-derived in numpy: the certified decay, the start level r0, the proven peak
        per element ``peak_bound`` and the region ``scale``.
    feedback_decay : float
        ``-max Re eig(A + B N)`` [1/s].
    unlimited_decay : float or None
        The same for the unlimited default N (poles ``-R/5 (1, 1.2, ...)``, R the design's pole
        radius) when N was chosen for the limit: the speed given up.
    solves : int
        SDP solves.
    force_units : tuple of str
        Each element's unit of torque or force ("N m", "N"; the limits' and peaks').
    """

    limits: tuple[tuple[float, float], ...]
    xhat0: tuple[float, ...]
    x0_vertices: tuple[tuple[float, ...], ...]
    N: tuple[tuple[float, ...], ...]
    feedback: str
    Q: tuple[tuple[float, ...], ...]
    S: tuple[tuple[float, ...], ...]
    t: tuple[float, ...]
    check: MultiRegionCheck
    feedback_decay: float
    unlimited_decay: float | None = None
    solves: int = 0
    force_units: tuple[str, ...] = ()

    @property
    def inside(self) -> bool:
        """The requested start is certified: no element's torque reaches its limit from it."""
        return self.check.passed

    @property
    def peak_bound(self) -> tuple[float, ...]:
        """The proven peak of each element's demanded torque or force from the start [N m, or N]."""
        return self.check.peak_bound

    def to_dict(self) -> dict[str, Any]:
        c = self.check
        return {
            "max_torque": [list(v) for v in self.limits], "xhat0": list(self.xhat0),
            "x0_vertices": [list(v) for v in self.x0_vertices], "N": [list(r) for r in self.N],
            "feedback": self.feedback, "Q": [list(r) for r in self.Q], "S": [list(r) for r in self.S],
            "t": list(self.t), "inside": self.inside, "region_scale": c.scale,
            "element_region_scale": list(c.element_scale), "peak_torque_bound": list(c.peak_bound),
            "start_level": c.start_level, "decay": c.decay, "feedback_decay": self.feedback_decay,
            "unlimited_decay": self.unlimited_decay, "recheck": c.to_dict(), "solves": self.solves,
            "scope": "continuous-time loop of eq. (9)-(14) per element below the limits, compensation = the "
            "observer's friction estimate; a sampled controller is simulated",
            **({"units": {"max_torque": list(self.force_units), "peak_torque_bound": list(self.force_units),
                          "decay": "1/s", "feedback_decay": "1/s", "unlimited_decay": "1/s"}}
               if self.force_units else {}),
        }  # fmt: skip


def _decay(A: np.ndarray, B: np.ndarray, N: np.ndarray) -> float:
    return -float(np.max(np.linalg.eigvals(A + B @ N).real))


def _data(design: Any, limits: Any, xhat0: np.ndarray, vertices: np.ndarray) -> Any:
    from frictobs.checks.multi import error_matrices
    from frictobs.synthesis.saturation_multi import MultiTorqueData

    plant = design.plant
    if plant.frictions is None:
        raise InputError(
            f"plant {plant.name!r} has no friction models; the compensation's torque needs one per element"
        )
    bounds = np.array([compensation_bounds(f) for f in plant.frictions])
    fs, fv = bounds[:, 0], bounds[:, 1]
    room = np.array([min(-lo, hi) for lo, hi in limits]) - fs
    if not np.all(room > 0.0):
        bad = [i + 1 for i in range(plant.p) if not room[i] > 0.0]
        units = plant.element_units
        raise InputError(
            f"`max_torque` of element(s) {bad} does not exceed the compensation's largest torque at rest, "
            f"max(Fs+, Fs-) = {', '.join(f'{fs[i - 1]:g} {units[i - 1].force}' for i in bad)}: the drive "
            "could not even cancel the static friction; give a larger limit"
        )
    M, H = error_matrices(plant, design.L, design.K)
    beta = float(design.beta) if math.isfinite(design.beta) else math.inf
    return MultiTorqueData(A=plant.A, B=plant.B, C=plant.C, E=plant.E, L=design.L, K=design.K, M=M, H=H,
                           beta=beta, xhat0=xhat0, e0=vertices - xhat0, Fs=fs, Fv=fv, room=room)  # fmt: skip


def _check(design: Any, data: Any, limits: Any, vertices: np.ndarray, pt: Any) -> MultiRegionCheck:
    p = design.plant
    return check_region_multi(
        A=p.A, B=p.B, C=p.C, E=p.E, L=design.L, K=design.K, lambdas=p.lambdas, N=pt.N, Q=pt.Q, S=pt.S,
        a=pt.a, xhat0=data.xhat0, x0_vertices=vertices, Fs=data.Fs, Fv=data.Fv,
        lo=[v[0] for v in limits], hi=[v[1] for v in limits],
    )  # fmt: skip


def _gain(N: Any, p: int, n: int) -> np.ndarray:
    from frictobs.synthesis.multi_feedback import MultiFeedback

    if isinstance(N, MultiFeedback):
        N = N.N
    try:
        arr = np.array(N, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"`N` must be a ({p}, {n}) array of numbers, received {N!r}") from None
    if arr.shape != (p, n) or not np.all(np.isfinite(arr)):
        raise ShapeError(f"`N` must be a finite ({p}, {n}) array (one row per element), received shape "
                         f"{arr.shape}")  # fmt: skip
    return arr


def feedback_for_limit_multi(
    design: Any,
    *,
    max_torque: Any,
    x0: Any = None,
    x0_box: Any = None,
    xhat0: Any = None,
    poles: Any = None,
    N: Any = None,
) -> MultiTorqueReport:
    """N for per-element torque limits, or the region of a given N (module docstring).

    Parameters
    ----------
    design : MultiDesign
        A certified p-element observer (:func:`~frictobs.synthesis.multi.synthesize_multi` or
        :func:`~frictobs.synthesis.multi.verify_multi`); its plant must carry ``frictions``.
    max_torque : float or sequence
        The limits: U for every element, or one entry per element, ``U_i`` or ``[lo_i, hi_i]``
        (:func:`element_limits`) [N m, or N for a linear element].
    x0 : (n,) array_like
        The plant's start (needed: the Fig. 4 default is the arm's).
    x0_box : (n,) array_like, optional
        Half widths of a box of plant starts around ``x0``.
    xhat0 : (n,) array_like
        The observer's start.
    poles : n complex numbers, optional
        The region of the N that :func:`~frictobs.synthesis.multi_feedback.place_multi` places
        there, instead of choosing N.
    N : (p, n) array_like or MultiFeedback, optional
        The region of this N (not with ``poles``).

    Returns
    -------
    MultiTorqueReport
        ``feedback`` "chosen for the limit" (then ``inside`` holds), "placed at the given poles" or
        "given" (``inside`` says whether the start lies in the region).

    Raises
    ------
    InfeasibleError
        No N was found that keeps every element's proven peak within its limit from the start.
    CertificateError
        The chosen ellipsoid fails its numpy re-check.
    NumericalError
        The region LMI of a given N found no answer.
    InputError
        Not a MultiDesign, no friction models, bad limits, start, poles or N, or A + B N of a given
        N not Hurwitz.
    """
    from frictobs.synthesis.multi import MultiDesign
    from frictobs.synthesis.multi_feedback import default_poles_multi, place_multi
    from frictobs.synthesis.saturation_multi import (
        feedback_for_limit_multi_lmi,
        region_lmi_multi,
        solve_torque_lmi_multi,
    )

    if not isinstance(design, MultiDesign):
        raise InputError(f"design must be a MultiDesign (synthesize_multi), received {type(design).__name__}")
    plant = design.plant
    n, p = plant.n, plant.p
    if not plant.fully_actuated:
        off = [i + 1 for i in plant.unactuated_indices]
        raise InputError(
            f"the torque limits of {plant.name!r} are not supported with unactuated elements (element(s) "
            f"{off} have no input; the invariant-ellipsoid LMIs are derived for a plant whose every element "
            "has an actuator): "
            "simulate with `max_torque` to see the peak torques (simulated, not proven)"
        )
    limits = element_limits(max_torque, p)
    missing = [name for name, value in (("x0", x0), ("xhat0", xhat0)) if value is None]
    if missing:
        raise InputError(
            f"the start of the move is needed for the torque limits of {plant.name!r}: give "
            f"{' and '.join(f'`{m}`' for m in missing)} ({n} numbers each)"
        )
    if poles is not None and N is not None:
        raise InputError("give `poles` or `N`, not both (the region is that of one feedback gain)")
    vertices = start_vertices(n, x0, x0_box)
    xh0 = as_vector("xhat0", xhat0, n)
    data = _data(design, limits, xh0, vertices)

    def report(pt: Any, feedback: str, solves: int, unlimited: float | None) -> MultiTorqueReport:
        chk = _check(design, data, limits, vertices, pt)
        return MultiTorqueReport(
            limits=limits, xhat0=tuple(xh0.tolist()), x0_vertices=tuple(tuple(v) for v in vertices.tolist()),
            N=tuple(tuple(r) for r in np.asarray(pt.N).tolist()), feedback=feedback,
            Q=tuple(tuple(r) for r in pt.Q.tolist()), S=tuple(tuple(r) for r in pt.S.tolist()),
            t=tuple(pt.t.tolist()), check=chk, feedback_decay=_decay(plant.A, plant.B, np.asarray(pt.N)),
            unlimited_decay=unlimited, solves=solves, force_units=tuple(u.force for u in plant.element_units),
        )  # fmt: skip

    if poles is not None or N is not None:
        if poles is not None:
            gain, feedback = place_multi(plant, poles).N, "placed at the given poles"
        else:
            gain, feedback = _gain(N, p, n), "given"
        decay = _decay(plant.A, plant.B, gain)
        if not decay > 0.0:
            raise InputError(
                f"A + B N is not Hurwitz (decay {decay:.4g} 1/s): no no-saturation region exists; give "
                "another `N`"
            )
        a = REGION_DECAY_FRACTION * min(decay, data.beta)
        pt = solve_torque_lmi_multi(region_lmi_multi(data, gain), a)
        if pt is None:
            raise NumericalError(
                "the region LMI found no answer (Clarabel); no no-saturation region is certified"
            )
        return report(pt, feedback, 1, None)

    def rechecked(pt: Any) -> bool:  # a solver point counts only if numpy re-derives it
        return _check(design, data, limits, vertices, pt).passed

    force = plant.element_units[0].force if len({u.force for u in plant.element_units}) == 1 else "N m or N"
    pt, solves = feedback_for_limit_multi_lmi(data, a_max=data.beta, force=force, accept=rechecked)
    unlimited = None
    if design.max_pole_radius is not None:
        default = place_multi(plant, default_poles_multi(n, design.max_pole_radius / 5.0)).N
        unlimited = _decay(plant.A, plant.B, default)
    out = report(pt, "chosen for the limit", solves, unlimited)
    if not out.inside:
        c = out.check
        raise CertificateError(
            "the feedback chosen for the torque limits fails its numpy re-check (decay "
            f"{c.decay:.3g}, peak bounds {[float(f'{v:.4g}') for v in c.peak_bound]}, region scale "
            f"{c.scale:.4g})"
        )
    return out
