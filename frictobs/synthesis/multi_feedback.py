"""The state feedback N (p x n) of Theorem 2 for p inputs, by pole placement.

With p friction elements the plant has p inputs (u enters through B, n x p, like the frictions),
and the controller is ``u = N xh + w`` with w the compensation per element. Theorem 2 needs
A + B N Hurwitz (:func:`frictobs.checks.multi.theorem2_multi`). :func:`place_multi` chooses N by
multi-input pole placement: ``scipy.signal.place_poles`` (the robust method of Tits and Yang,
which for p > 1 also uses the freedom left after the poles to make the closed-loop eigenvectors
well conditioned), sign convention u = N x (N = -K of ``place_poles``); the achieved poles are
compared with the requested ones and an inaccurate placement is refused.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from frictobs._validate import as_positive
from frictobs.checks.multi import theorem2_multi
from frictobs.errors import InfeasibleError, InputError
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
    """

    N: np.ndarray
    poles: np.ndarray
    achieved: np.ndarray
    placement_error: float

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON description (complex poles as [re, im] pairs)."""
        pair = lambda z: [[float(np.real(x)), float(np.imag(x))] for x in z]  # noqa: E731
        return {"N": self.N.tolist(), "poles": pair(self.poles), "achieved": pair(self.achieved),
                "placement_error": self.placement_error}  # fmt: skip


def default_poles_multi(n: int, bandwidth: float) -> np.ndarray:
    """Real poles -bandwidth (1, 1.2, 1.4, ...) [rad/s] (the p = 1 default's pattern)."""
    w = as_positive("bandwidth", bandwidth)
    return -w * (1.0 + 0.2 * np.arange(n))


def place_multi(plant: MultiPlant, poles: Any) -> MultiFeedback:
    """N (p x n) with eig(A + B N) = ``poles``, checked, and Theorem 2 re-checked.

    Parameters
    ----------
    plant : MultiPlant
        The plant (its B gives the p inputs).
    poles : n complex numbers
        Requested closed-loop poles, negative real parts, conjugate pairs together [rad/s]; a pole
        may repeat at most p times (``place_poles``' limit).

    Raises
    ------
    InputError
        Not a MultiPlant, or bad poles.
    InfeasibleError
        The placement failed or missed the poles by more than 1e-6 (relative).
    """
    if not isinstance(plant, MultiPlant):
        raise InputError(f"plant must be a frictobs MultiPlant, received {type(plant).__name__}")
    arr = _check_poles(poles, plant.n)
    from scipy.signal import place_poles

    try:
        with np.errstate(all="ignore"):
            N = -np.atleast_2d(place_poles(plant.A, plant.B, arr, method="YT").gain_matrix)
    except (ValueError, np.linalg.LinAlgError) as exc:
        raise InfeasibleError(
            f"pole placement for {plant.name!r} failed ({exc}); choose other poles"
        ) from None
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
    return MultiFeedback(N=N, poles=arr, achieved=achieved, placement_error=float(err))
