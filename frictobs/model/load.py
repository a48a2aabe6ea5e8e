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

from frictobs._validate import as_positive
from frictobs.errors import InputError
from frictobs.model.plant import Plant, as_plant
from frictobs.model.problem import Gains

__all__ = [
    "augment_load",
    "default_load_rate",
    "load_estimator_gains",
    "load_obstruction",
]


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
                 max_torque=p.max_torque, load_torque=p.load_torque, load_state=True,
                 units=p.units)  # fmt: skip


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
        "that the friction channel cannot explain at rest: a load model with its own dynamics "
        "(d' = -sigma d removes this obstruction but allows beta < sigma at most, and is then not "
        "exact for a constant load) or a further measurement of the load (docs/theory.md, 'A constant "
        "load'). The estimating observer can be simulated, uncertified, with the gains of "
        "frictobs.model.load.load_estimator_gains"
    )


def default_load_rate(plant: Plant, gains: Gains) -> float:
    """A quarter of the slowest decay rate of A + B N [1/s]: a load estimate slower than the
    regulator (the default of :func:`load_estimator_gains`)."""
    if gains.N is None:
        raise InputError(
            "the gains have no feedback gain N; the load estimate's default rate follows A + B N"
        )
    return 0.25 * float(np.min(-np.linalg.eigvals(plant.A + plant.B @ gains.N).real))


def load_estimator_gains(plant: Plant, gains: Gains, *, rate: float | None = None) -> Gains:
    """The gains of the observer with a load state for ``plant``, from the gains of its own observer.

    The augmented observer keeps L and k and adds ``l_d = W / G(-W)``, ``G(s) = C (sI - A +
    L C)^-1 B``, W the rate: the characteristic polynomial of A_a - L_a C_a is ``s p(s) + l_d p(s)
    G(s)`` (p that of A - L C), so -W is one of its roots, exactly (the others move with l_d: they
    are not placed); the controller cancels the estimate, ``u = N xh - d_hat + (eq. 11)``:
    ``N_a = [N, -1]`` (N acts on the plant's states only). These gains are outside Theorem 1 for every
    choice (:func:`load_obstruction`): they are for simulation, not certified.

    Parameters
    ----------
    plant : Plant
        The plant without a load state (one output).
    gains : Gains
        L (n x 1), k and N of its observer-based controller.
    rate : float, optional
        W [1/s], the pole -W of A_a - L_a C_a; default :func:`default_load_rate`.

    Returns
    -------
    Gains
        ``L_a = [L; l_d]`` ((n + 1) x 1), the same k, ``N_a = [N, -1]``.
    """
    p = as_plant("plant", plant)
    if p.load_state:
        raise InputError(f"plant {p.name!r} already has a load state; give the plant without one")
    if p.m != 1:
        raise InputError(f"the load estimate is built for one output; {p.name!r} has m = {p.m}")
    if gains.L.shape != (p.n, 1) or gains.N is None or gains.N.shape != (1, p.n):
        raise InputError(
            f"gains with L {gains.L.shape} and N {None if gains.N is None else gains.N.shape} do not fit "
            f"{p.name!r}: L ({p.n}, 1) and N (1, {p.n}) are needed"
        )
    w = default_load_rate(p, gains) if rate is None else as_positive("load rate", rate)
    S = -w * np.eye(p.n) - p.A + gains.L @ p.C
    with np.errstate(all="ignore"):
        Gw = float((p.C @ np.linalg.solve(S, p.B)).item()) if np.linalg.cond(S) < 1e12 else np.nan
    if not np.isfinite(Gw) or Gw == 0.0:
        raise InputError(
            f"C (sI - A + L C)^-1 B of {p.name!r} is {Gw:g} at s = -{w:g}: the load pole cannot be put "
            "there with this observer; give another load rate"
        )
    L = np.vstack([gains.L, [[w / Gw]]])
    N = np.hstack([gains.N, [[-1.0]]])
    return Gains(L=L, k=gains.k, N=N)
