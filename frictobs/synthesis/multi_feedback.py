"""The state feedback N (p x n) of Theorem 2 for p inputs, by pole placement.

With p friction elements the plant has p inputs (u enters through B, n x p, like the frictions),
and the controller is ``u = N xh + w`` with w the compensation per element. Theorem 2 needs
A + B N Hurwitz (:func:`frictobs.checks.multi.theorem2_multi`). :func:`place_multi` chooses N by
multi-input pole placement: ``scipy.signal.place_poles`` (the robust method of Tits and Yang,
which for p > 1 also uses the freedom left after the poles to make the closed-loop eigenvectors
well conditioned), sign convention u = N x (N = -K of ``place_poles``); the achieved poles are
compared with the requested ones and an inaccurate placement is refused.

**Elements without an actuator** (``plant.actuated``): N is placed for the pair (A, B_act), B_act
the actuated columns of B, and its rows of the unactuated elements are exactly zero (u_i = 0).
A pair (A, B_act) that is not controllable is refused with the reason. Theorem 2 (A + B N
Hurwitz) is then necessary but not the whole story: the unactuated frictions are not
compensated, and the loop's own certificate for them is
:func:`frictobs.synthesis.closed_loop_multi.closed_loop_certificate` (``certify=True`` attaches
it as :attr:`MultiFeedback.closed_loop`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from frictobs._validate import as_positive
from frictobs.checks.linsys import is_controllable
from frictobs.checks.multi import theorem2_multi
from frictobs.errors import InfeasibleError, InputError, StructureError
from frictobs.model.multi import MultiPlant
from frictobs.synthesis.feedback import PLACEMENT_RTOL, _check_poles, _placement_error

__all__ = ["MultiFeedback", "default_poles_multi", "place_multi"]


@dataclass(frozen=True, eq=False)
class MultiFeedback:
    """A state feedback for p inputs and its closed-loop poles.

    Attributes
    ----------
    N : (p, n) array
        u = N xh [N m per unit of x].
    poles : (n,) complex array
        The requested poles [rad/s].
    achieved : (n,) complex array
        eig(A + B N) as computed [rad/s].
    placement_error : float
        Largest relative distance between achieved and requested poles [-].
    closed_loop : ClosedLoopCertificate or None
        For a plant with unactuated elements placed with ``certify=True``: the closed-loop
        certificate for their frictions (:mod:`frictobs.synthesis.closed_loop_multi`).
    """

    N: np.ndarray
    poles: np.ndarray
    achieved: np.ndarray
    placement_error: float
    closed_loop: Any = None

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON description (complex poles as [re, im] pairs)."""
        pair = lambda z: [[float(np.real(x)), float(np.imag(x))] for x in z]  # noqa: E731
        out = {"N": self.N.tolist(), "poles": pair(self.poles), "achieved": pair(self.achieved),
               "placement_error": self.placement_error}  # fmt: skip
        if self.closed_loop is not None:
            out["closed_loop"] = self.closed_loop.to_dict()
        return out


def default_poles_multi(n: int, bandwidth: float) -> np.ndarray:
    """Real poles -bandwidth (1, 1.2, 1.4, ...) [rad/s] (the p = 1 default's pattern)."""
    w = as_positive("bandwidth", bandwidth)
    return -w * (1.0 + 0.2 * np.arange(n))


def place_multi(plant: MultiPlant, poles: Any, *, certify: bool = False) -> MultiFeedback:
    """N (p x n) with eig(A + B N) = ``poles``, checked, and Theorem 2 re-checked; for a plant with
    unactuated elements placed through the actuated columns of B only (module docstring).

    Parameters
    ----------
    plant : MultiPlant
        The plant (its B gives the p inputs).
    poles : n complex numbers
        Requested closed-loop poles, negative real parts, conjugate pairs together [rad/s]; a pole
        may repeat at most p_act times (``place_poles``' limit, p_act the actuated elements).
    certify : bool
        With unactuated elements: compute the closed-loop certificate for their frictions
        (an SDP bisection) and attach it as ``closed_loop``.

    Raises
    ------
    InputError
        Not a MultiPlant, or bad poles.
    InfeasibleError
        The placement failed or missed the poles by more than 1e-6 (relative).
    StructureError
        (A, B_act) is not controllable: no N through the actuated inputs places the poles.
    """
    if not isinstance(plant, MultiPlant):
        raise InputError(f"plant must be a frictobs MultiPlant, received {type(plant).__name__}")
    if not isinstance(certify, bool):
        raise InputError(f"certify must be True or False, received {certify!r}")
    arr = _check_poles(poles, plant.n)
    from scipy.signal import place_poles

    act = list(plant.actuated_indices)
    B_act = plant.B[:, act]
    if not plant.fully_actuated and not is_controllable(plant.A, B_act):
        off = [i + 1 for i in plant.unactuated_indices]
        raise StructureError(
            f"(A, B_act) of {plant.name!r} is not controllable from the actuated element(s) "
            f"{[i + 1 for i in act]} (element(s) {off} have no input): no N places the poles; "
            "actuate another element or change the plant"
        )
    try:
        with np.errstate(all="ignore"):
            N_act = -np.atleast_2d(place_poles(plant.A, B_act, arr, method="YT").gain_matrix)
    except (ValueError, np.linalg.LinAlgError) as exc:
        raise InfeasibleError(
            f"pole placement for {plant.name!r} failed ({exc}); choose other poles"
        ) from None
    N = np.zeros((plant.p, plant.n))
    N[act] = N_act
    err = _placement_error(plant.A, plant.B, N, arr)
    if not err <= PLACEMENT_RTOL:
        raise InfeasibleError(
            f"pole placement for {plant.name!r} is inaccurate: the achieved poles of A + B N miss the "
            f"requested ones by {100 * err:.3g} % (relative); choose slower poles or give N directly"
        )
    report = theorem2_multi(plant, N)
    if not report.passed:  # pragma: no cover - placed poles are in the open left half-plane
        raise InfeasibleError("the placed N fails Theorem 2: " + "; ".join(report.failures))
    N.setflags(write=False)
    achieved = np.linalg.eigvals(plant.A + plant.B @ N)
    loop = None
    if certify and not plant.fully_actuated:
        from frictobs.synthesis.closed_loop_multi import closed_loop_certificate

        loop = closed_loop_certificate(plant, N)
    return MultiFeedback(N=N, poles=arr, achieved=achieved, placement_error=float(err), closed_loop=loop)
