"""A constant load torque as an observer state: the augmented plant and why Theorem 1 excludes it.

A load d acting like the input (``x' = A x + B (u + d) - B F(E x)``, ``Plant.load_torque``) is a
state with zero dynamics, d' = 0, entering through B:

    A_a = [[A, B], [0, 0]],   B_a = [B; 0],   C_a = [C, 0],   E_a = [E, 0],

(:func:`augment_load`; a :class:`~frictobs.model.plant.Plant` with ``load_state=True``). The
pair (C_a, A_a) is observable iff (C, A) is and ``[[A, B], [C, 0]]`` has full column rank (no
zero of C (sI - A)^-1 B at s = 0), which the plant checks. But the augmented pair is not in the
class of Theorem 1: for any observer gain L_a = [L; l_d], weighting k and sector constant
lambda, ``H_a = E_a - k C_a = [H, 0]`` and

    M_a = A_a - L_a C_a - lambda B_a H_a = [[M, B], [-l_d C, 0]],   so   M_a e_d = B_a

(e_d the load's unit vector: the load's column of M_a is the input column). For every
P = P' with B_a'P = H_a (eq. 18), ``e_d'(P M_a + M_a'P) e_d = 2 e_d'P B_a = 2 H_a e_d = 0``:
P M_a + M_a'P is never negative definite, and with the decay term the entry is 2 beta e_d'P e_d
> 0. No certificate exists at any decay rate; equivalently T_a(0) = H_a (-M_a)^-1 B_a = -H_a e_d
= 0 (Re T_a(j0) = 0: not SPR). The reason is physical: the friction increment and the load enter
the error dynamics through the same column, so a constant friction error is explained by the load
estimate, e_a = [0; phi], which the friction argument H_a e_a does not see (a plant stuck under a
load |d| < Fs looks, from its position, like one without). :func:`load_obstruction` says so in
the words of :class:`~frictobs.errors.InfeasibleError`.
"""

from __future__ import annotations

import numpy as np

from frictobs.errors import InputError
from frictobs.model.plant import Plant, as_plant

__all__ = ["augment_load", "load_column_identity", "load_obstruction"]


def augment_load(plant: Plant) -> Plant:
    """The plant augmented with a constant load state d' = 0 entering through B.

    Parameters
    ----------
    plant : Plant
        A plant of eq. (9) without a load state.

    Returns
    -------
    Plant
        ``A_a = [[A, B], [0, 0]]``, ``B_a = [B; 0]``, ``C_a = [C, 0]``, ``E_a = [E, 0]`` with
        ``load_state=True`` (n + 1 states; the last one is d [N m]); friction, torque limit and
        the simulated ``load_torque`` are kept.
    """
    p = as_plant("plant", plant)
    if p.load_state:
        raise InputError(f"plant {p.name!r} already has a load state; augment the plant without one")
    n, m = p.n, p.m
    A = np.block([[p.A, p.B], [np.zeros((1, n + 1))]])
    B = np.vstack([p.B, np.zeros((1, 1))])
    C = np.hstack([p.C, np.zeros((m, 1))])
    E = np.hstack([p.E, np.zeros((1, 1))])
    return Plant(A=A, B=B, C=C, E=E, friction=p.friction, name=f"{p.name} with a load state",
                 max_torque=p.max_torque, load_torque=p.load_torque, load_state=True)  # fmt: skip


def load_column_identity(A: np.ndarray, B: np.ndarray, C: np.ndarray, E: np.ndarray) -> bool:
    """Whether the last column of A is B and the last entries of B, C and E are zero: the
    structure that makes ``M_a e_d = B_a`` for every L, k and lambda (exact comparison)."""
    A, B, C, E = (np.asarray(a, dtype=float) for a in (A, B, C, E))
    return bool(
        np.array_equal(A[:, -1], B[:, 0]) and B[-1, 0] == 0.0 and not np.any(C[:, -1]) and E[0, -1] == 0.0
    )


def load_obstruction(plant: Plant) -> str:
    """Why no observer of the paper's class is certified for a plant with a load state.

    Parameters
    ----------
    plant : Plant
        A plant with ``load_state=True`` (:func:`augment_load`).

    Returns
    -------
    str
        The reason and what would be needed (the message of the
        :class:`~frictobs.errors.InfeasibleError` that synthesis raises).
    """
    p = as_plant("plant", plant)
    if not p.load_state:
        raise InputError(f"plant {p.name!r} has no load state; load_obstruction is for augment_load(plant)")
    return (
        f"no observer of Theorem 1 estimates a constant load on {p.name!r}: the load enters through B "
        "like the friction, so the load's column of M_a = A_a - L_a C_a - lambda B_a H_a is B_a for "
        "every L_a, k and lambda, and every P with B_a'P = H_a has e_d'(P M_a + M_a'P) e_d = 2 H_a e_d "
        "= 0 (H_a = E_a - k C_a is zero on the load): the KYP condition (eq. 18) fails at every decay "
        "rate, and T_a(0) = 0 (or M_a is singular): T_a is not SPR. A certificate would need a load "
        "that the friction channel cannot explain at rest: a load model with its own dynamics (d' = -sigma d removes this "
        "obstruction but allows beta < sigma at most, and is then not exact for a constant load) or a "
        "further measurement of the load; see the "
        "theory's section 'A constant load'. Simulate the load without estimating it with "
        "`frictobs simulate --load-torque D`"
    )
