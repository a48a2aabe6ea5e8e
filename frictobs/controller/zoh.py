"""The one zero-order hold: a linear system over a step with its input held.

For x' = A x + B u with u held over a step of length h,

    x(h) = Phi x(0) + Gam u,   Phi = exp(A h),   Gam = int_0^h exp(A s) ds B,

both read from one matrix exponential of the augmented matrix [[A h, B h], [0, 0]]
(:func:`zoh`). The simulator's explicit demonstration step replaces them by forward Euler,
``Phi = I + A h`` and ``Gam = B h`` (``explicit=True``). :func:`transition` is the free
response alone (``exp(A h)`` or ``I + A h``), for the stuck dynamics of the simulator.

Everything that discretises (the simulator, :class:`~frictobs.controller.discrete.DiscreteController`,
the python-control bridge and the sampled-data check) calls these two functions, so the
numbers agree bit for bit.
"""

from __future__ import annotations

import numpy as np

__all__ = ["transition", "zoh"]


def zoh(A: np.ndarray, B: np.ndarray, h: float, *, explicit: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """(Phi, Gam) of x' = A x + B u over a step ``h`` [s] with u held.

    Parameters
    ----------
    A : (n, n) array
        System matrix.
    B : (n, p) array
        Input matrix.
    h : float
        Step length [s].
    explicit : bool, optional
        Forward Euler (``I + A h``, ``B h``) instead of the exact hold.

    Returns
    -------
    Phi : (n, n) array
        exp(A h) (or I + A h).
    Gam : (n, p) array
        int_0^h exp(A s) ds B (or B h).
    """
    if explicit:
        return np.eye(A.shape[0]) + A * h, B * h
    from scipy.linalg import expm

    n, p = A.shape[0], B.shape[1]
    aug = np.zeros((n + p, n + p))
    aug[:n, :n] = A * h
    aug[:n, n:] = B * h
    ex = expm(aug)
    return ex[:n, :n].copy(), ex[:n, n:].copy()


def transition(A: np.ndarray, h: float, *, explicit: bool = False) -> np.ndarray:
    """exp(A h) of x' = A x over a step ``h`` [s] (``I + A h`` with ``explicit``)."""
    if explicit:
        return np.eye(A.shape[0]) + A * h
    from scipy.linalg import expm

    return expm(A * h)
