"""An independent numpy implementation of the implicit (backward-Euler, set-valued) step.

Shares no code with frictobs: the Stribeck branches are written out from their parameters,
the backward-Euler matrices come from ``numpy.linalg.inv`` (frictobs uses an LU solve), and the
scalar inclusion ``v = a - b f, f in F(v)`` is solved by vectorised bisection on ``v`` itself
(frictobs: safeguarded Newton on ``|v|``). Every function takes arrays of many cases at once.
"""

from __future__ import annotations

import numpy as np


def branch_g(s, Fs, Fc, vs, delta, Fv, form):
    """g(s) = Fc + (Fs - Fc) shape((s / vs)**delta) + Fv s for s >= 0 (eq. 3 or 4)."""
    u = np.power(np.asarray(s, dtype=float) / vs, delta)
    shape = np.exp(-u) if form == "exp" else 1.0 / (1.0 + u)
    return Fc + (Fs - Fc) * shape + Fv * s


def friction_value(v, pos, neg):
    """F(v) for v != 0 (``pos``/``neg`` dicts of Fs, Fc, vs, delta, Fv, form); 0 at v = 0."""
    v = np.asarray(v, dtype=float)
    out = np.zeros_like(v)
    p, n = v > 0, v < 0
    out[p] = branch_g(v[p], **pos)
    out[n] = -branch_g(-v[n], **neg)
    return out


def solve_inclusion(a, b, pos, neg, iterations=200):
    """(v, f) with v = a - b f, f in F(v): stick (v = 0, f = a / b) when -b Fs- <= a <= b Fs+,
    else the root of v + b F(v) = a on the side of sign(a), by bisection (the root is unique
    when 1 + b lambda > 0, which the caller guarantees)."""
    a = np.asarray(a, dtype=float)
    b = np.broadcast_to(np.asarray(b, dtype=float), a.shape)
    v = np.zeros_like(a)
    f = a / b
    stick = (a <= b * pos["Fs"]) & (a >= -b * neg["Fs"])
    slide = ~stick
    sgn = np.sign(a[slide])
    aa = np.abs(a[slide])
    bb = b[slide]
    lo = np.zeros_like(aa)
    hi = aa.copy()  # s + b g(s) >= s at s = |a| since g >= 0: the root lies in [0, |a|]
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        g = np.where(sgn > 0, branch_g(mid, **pos), branch_g(mid, **neg))
        over = mid + bb * g - aa > 0
        hi = np.where(over, mid, hi)
        lo = np.where(over, lo, mid)
    s = 0.5 * (lo + hi)
    v[slide] = sgn * s
    f[slide] = sgn * np.where(sgn > 0, branch_g(s, **pos), branch_g(s, **neg))
    return v, f, stick


def observer_step(A, B, C, E, L, k, h, xh, y, u_prev, pos, neg):
    """The implicit observer step for many cases: xh (K, n), y (K, m), u_prev (K,)."""
    n = A.shape[0]
    G = np.linalg.inv(np.eye(n) - h * (A - L @ C))
    H = E.ravel() - np.asarray(k, dtype=float) @ C
    GB = h * G @ B.ravel()
    r = xh @ G.T + np.outer(u_prev, GB) + y @ (h * G @ L).T
    a = r @ H + y @ np.asarray(k, dtype=float)
    b = float(H @ GB)
    v, f, stick = solve_inclusion(a, b, pos, neg)
    return r - np.outer(f, GB), v, f, stick


def plant_step(A, B, E, h, x, u_prev, pos, neg):
    """The plant x' = A x + B (u - f), f in F(E x), by the same backward Euler (many cases)."""
    n = A.shape[0]
    Gp = np.linalg.inv(np.eye(n) - h * A)
    GB = h * Gp @ B.ravel()
    r = x @ Gp.T + np.outer(u_prev, GB)
    a = r @ E.ravel()
    b = float(E.ravel() @ GB)
    v, f, stick = solve_inclusion(a, b, pos, neg)
    return r - np.outer(f, GB), v, f, stick


def stuck_rate(A, C, L, h, factor=2.0):
    """theta = min(1, h omega), omega = factor times the largest |eigenvalue| of A - L C."""
    return min(1.0, h * factor * float(np.max(np.abs(np.linalg.eigvals(A - L @ C)))))


def compensation(f, v, u_prev, xh_prev, N, theta, c, pos, neg):
    """The applied compensation w (many cases): c f where v != 0; where v = 0 the held one,
    w_prev = u_prev - N xh_prev, moved by theta towards c f and kept in c [-Fs-, Fs+]."""
    w_prev = np.asarray(u_prev, dtype=float) - np.asarray(xh_prev, dtype=float) @ np.asarray(N).ravel()
    stuck = np.clip(w_prev + theta * (c * f - w_prev), -c * neg["Fs"], c * pos["Fs"])
    return np.where(v == 0.0, stuck, c * f)


def branches(model):
    """The branch parameter dicts of a frictobs FrictionModel (numbers only)."""

    def d(br):
        return {"Fs": br.Fs, "Fc": br.Fc, "vs": br.vs, "delta": br.delta, "Fv": br.Fv, "form": br.form}

    return d(model.positive), d(model.negative)
