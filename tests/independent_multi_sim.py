"""A separately written time stepping of the closed loop with p set-valued frictions (no frictobs code).

The same backward-Euler scheme as the package's multi-friction simulation, written from its
description (x+ = x + h (A x+ + B (u - f)), f_i in F_i((E x+)_i); the observer likewise with
A - L C, the new measurement and its own friction estimate at z+ = E xh+ + K (y+ - C xh+)), but
with another solver for the p-dimensional inclusion v = a - W f, f_i in F_i(v_i): every stick /
slide pattern of the p elements is tried (the previous step's first), each by Newton's method on
the p unknowns (f_i of a stuck element, v_i of a sliding one), and the first consistent pattern
(stuck forces inside the stiction band, sliding velocities of the pattern's sign) is taken.
Friction is the symmetric Stribeck law of eq. (3) with delta = 1, written out here.

The compensation follows the documented rule: w_i = fh_i while the observer's element slides,
while it sticks w_i moves towards fh_i by min(1, 2 h rho(A - L C)) of the way, clipped to
[-Fs_i, Fs_i].
"""

from __future__ import annotations

import itertools
import math

import numpy as np


def stribeck(Fs: float, Fc: float, vs: float):
    """(g, g') of g(s) = Fc + (Fs - Fc) exp(-s / vs) for a speed s >= 0."""

    def g(s: float) -> tuple[float, float]:
        ex = math.exp(-s / vs)
        return Fc + (Fs - Fc) * ex, -(Fs - Fc) * ex / vs

    return g


def _newton(pattern, a, W, laws, start):
    """Solve v + W f = a with v_i = 0 (stuck, unknown f_i) or f_i = sign g_i(|v_i|) (sliding,
    unknown v_i) by Newton; returns (v, f) or None."""
    p = len(a)
    x = np.array(start, dtype=float)
    for _ in range(100):
        v = np.zeros(p)
        f = np.zeros(p)
        J = np.zeros((p, p))
        dfdx = np.zeros(p)
        for i, s in enumerate(pattern):
            if s == 0:
                f[i] = x[i]
                dfdx[i] = 1.0
            else:
                if s * x[i] <= 0:
                    x[i] = s * 1e-300
                g, dg = laws[i][0](abs(x[i]))
                v[i] = x[i]
                f[i] = s * g
                dfdx[i] = dg
        res = v + W @ f - a
        for i in range(p):
            for k in range(p):
                J[i, k] = W[i, k] * dfdx[k] + (1.0 if (i == k and pattern[k] != 0) else 0.0)
        dx = np.linalg.solve(J, res)
        x = x - dx
        for i, s in enumerate(pattern):  # stay on the pattern's side
            if s != 0 and s * x[i] <= 0:
                x[i] = 0.5 * (x[i] + dx[i])
        if np.max(np.abs(dx)) <= 1e-15 * max(1.0, np.max(np.abs(x))):
            break
    else:
        return None
    v = np.zeros(p)
    f = np.zeros(p)
    for i, s in enumerate(pattern):
        if s == 0:
            f[i] = x[i]
        else:
            v[i] = x[i]
            f[i] = s * laws[i][0](abs(x[i]))[0]
    return v, f


def solve_inclusion(a, W, laws, previous):
    """(v, f, pattern) of v = a - W f, f_i in F_i(v_i), trying ``previous`` first."""
    p = len(a)
    patterns = [previous] + [q for q in itertools.product((0, 1, -1), repeat=p) if q != previous]
    for pattern in patterns:
        start = [a[i] if s != 0 else 0.0 for i, s in enumerate(pattern)]
        got = _newton(pattern, a, W, laws, start)
        if got is None:
            continue
        v, f = got
        ok = True
        for i, s in enumerate(pattern):
            Fs = laws[i][1]
            if s == 0 and not (-Fs * (1 + 1e-12) <= f[i] <= Fs * (1 + 1e-12)):
                ok = False
            if s != 0 and not s * v[i] > 0:
                ok = False
        if ok:
            return v, f, pattern
    raise RuntimeError("no consistent stick/slip pattern")


def simulate(A, B, C, E, L, K, N, frictions, x0, xh0, *, t_end, dt, compensation):
    """States x_k, xh_k (k = 0..steps) and the plant's stuck step count per element.

    ``frictions``: (Fs, Fc, vs) per element.
    """
    n, p = B.shape
    laws = [(stribeck(*fr), fr[0]) for fr in frictions]
    I = np.eye(n)
    G = np.linalg.inv(I - dt * A)
    Go = np.linalg.inv(I - dt * (A - L @ C))
    H = E - K @ C
    Wp = dt * E @ G @ B
    Wo = dt * H @ Go @ B
    theta = min(1.0, dt * 2.0 * max(abs(np.linalg.eigvals(A - L @ C))))
    x = np.array(x0, dtype=float)
    xh = np.array(xh0, dtype=float)
    z = H @ xh + K @ (C @ x)
    fh = np.array([np.sign(zi) * laws[i][0](abs(zi))[0] if zi != 0 else 0.0 for i, zi in enumerate(z)])
    w = fh.copy()
    steps = round(t_end / dt)
    xs = [x.copy()]
    xhs = [xh.copy()]
    stuck = np.zeros(p, dtype=int)
    pat_p = tuple([0] * p)
    pat_o = tuple(int(np.sign(zi)) for zi in z)
    for _ in range(steps):
        if compensation:
            for i in range(p):
                if z[i] != 0:
                    w[i] = fh[i]
                else:
                    Fs = laws[i][1]
                    w[i] = min(max(w[i] + theta * (fh[i] - w[i]), -Fs), Fs)
            u = N @ xh + w
        else:
            u = N @ xh
        r = G @ (x + dt * B @ u)
        _, f, pat_p = solve_inclusion(E @ r, Wp, laws, pat_p)
        x = r - dt * G @ B @ f
        stuck += np.array([1 if s == 0 else 0 for s in pat_p])
        y = C @ x
        ro = Go @ (xh + dt * B @ u + dt * L @ y)
        z, fh, pat_o = solve_inclusion(H @ ro + K @ y, Wo, laws, pat_o)
        xh = ro - dt * Go @ B @ fh
        xs.append(x.copy())
        xhs.append(xh.copy())
    return np.array(xs), np.array(xhs), stuck
