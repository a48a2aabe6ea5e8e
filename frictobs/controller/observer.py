"""The observer-based controller's matrices (eq. 10-12), built once.

* :func:`observer_matrix`: ``Ao = A + B N - L C`` of the controller's model, the matrix of the
  observer (12) with the feedback ``u = N xh`` inserted, ``xh' = Ao xh + L y`` (plus the
  compensation term, which enters the plant and the observer alike and so cancels in it);
* :func:`sampled_observer`: its zero-order hold over a sample with y held,
  ``xh_{k+1} = Phi xh_k + Gam y_k`` (:func:`frictobs.controller.zoh.zoh`);
* :func:`loop_blocks`: the continuous-time loop of plant and observer together, ``z = [x; xh]``,
  ``z' = [[A, B N], [L C, Ao]] z + [B; 0] (w - f)``, and the same loop while the plant is stuck.

Shapes as everywhere in frictobs: L (n, m), k (m,), N (1, n) with u = N x.
"""

from __future__ import annotations

import numpy as np

from frictobs.controller.zoh import zoh
from frictobs.errors import InputError
from frictobs.model.plant import Plant
from frictobs.model.problem import Gains

__all__ = ["loop_blocks", "observer_matrix", "sampled_observer", "sampled_observer_input"]


def observer_matrix(model: Plant, gains: Gains) -> np.ndarray:
    """``A + B N - L C`` of the controller's ``model`` (eq. 12 with u = N xh).

    Parameters
    ----------
    model : Plant
        The controller's model of the plant (its A, B, C).
    gains : Gains
        L, k and N; N must be set.
    """
    if gains.N is None:
        raise InputError("gains.N is None; the observer of eq. (12) with u = N xh needs the feedback gain N")
    return model.A + model.B @ gains.N - gains.L @ model.C


def sampled_observer(
    model: Plant, gains: Gains, Ts: float, *, explicit: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """(Phi, Gam): the observer over one sample period ``Ts`` [s] with the measurement held,
    the zero-order hold of (``A + B N - L C``, ``L``) (forward Euler with ``explicit``)."""
    return zoh(observer_matrix(model, gains), gains.L, Ts, explicit=explicit)


def sampled_observer_input(model: Plant, gains: Gains, Ts: float, *, explicit: bool = False) -> np.ndarray:
    """(n,) ``GamB``: the observer's response over one sample to a torque held through B, the
    zero-order hold of (``A + B N - L C``, ``B``). With a torque limit the observer is advanced by
    ``Phi xh + Gam y + GamB (sat(u) - u)``, so that it is fed the applied torque
    (:mod:`frictobs.controller.saturation`)."""
    return zoh(observer_matrix(model, gains), model.B, Ts, explicit=explicit)[1].ravel()


def loop_blocks(
    plant: Plant, model: Plant, gains: Gains, stuck: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The continuous-time loop in ``z = [x; xh]`` (2n states).

    Parameters
    ----------
    plant : Plant
        The simulated plant (its A, B, C).
    model : Plant
        The controller's model (the observer's A, B, C).
    gains : Gains
        L, k and N.
    stuck : (n, n) array
        The plant's dynamics while it is stuck (``E x' = 0``).

    Returns
    -------
    Az : (2n, 2n) array
        ``[[A, B N], [L C, A_m + B_m N - L C_m]]``.
    Bz : (2n, 1) array
        ``[B; 0]``: how the held compensation minus the friction force enters.
    Az_stuck : (2n, 2n) array
        ``[[stuck, 0], [L C, A_m + B_m N - L C_m]]``.
    """
    A, B, C = plant.A, plant.B, plant.C
    L, N = gains.L, gains.N
    Ao = observer_matrix(model, gains)
    n = A.shape[0]
    Az = np.block([[A, B @ N], [L @ C, Ao]])
    Bz = np.vstack([B, np.zeros((n, 1))])
    Ast = np.block([[stuck, np.zeros((n, n))], [L @ C, Ao]])
    return Az, Bz, Ast
