"""A second, deliberately separate implementation of the sampled-data time-stepping.

It shares no code with frictobs.simulation: plain numpy and scipy, the friction force from
``StribeckBranch.magnitude``, the sliding equation ``s + gam g(s) = |v~|`` by scipy's
``brentq`` instead of Newton's method, the quantiser and the observer written out. It follows
the algorithm the simulator documents (zero-order hold over a sample, plant substeps with the
friction implicit in the new velocity, the exact stuck dynamics while the plant stays stuck,
the observer's exact discretisation with the measurement held).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import expm
from scipy.optimize import brentq


def _zoh(A, B, h):
    n, p = A.shape[0], B.shape[1]
    M = np.zeros((n + p, n + p))
    M[:n, :n], M[:n, n:] = A * h, B * h
    ex = expm(M)
    return ex[:n, :n], ex[:n, n:]


def sampled_run(plant, L, k, N, x0, xh0, *, rate, substeps, samples, quantum=0.0):
    """x and xh at the sample times 0..samples (the simulator's ``Sampling(rate=...)`` mode)."""
    A, B, C, E = plant.A, plant.B, plant.C, plant.E.ravel()
    L, N, k = np.asarray(L, float), np.asarray(N, float).reshape(1, -1), np.asarray(k, float).ravel()
    Ts = 1.0 / rate
    h = Ts / substeps
    Phi, Gam = _zoh(A, B, h)
    Gam = Gam.ravel()
    EB = float(E @ B.ravel())
    Phis = expm((np.eye(len(E)) - np.outer(B.ravel(), E) / EB) @ A * h)
    Phio, Gamo = _zoh(A + B @ N - L @ C, L, Ts)
    gam = float(E @ Gam)
    F = plant.friction
    x, xh = np.array(x0, float), np.array(xh0, float)
    stuck = float(E @ x) == 0.0
    out_x, out_xh = [x.copy()], [xh.copy()]
    for _ in range(samples):
        y = C @ x
        if quantum:
            y = quantum * np.floor(y / quantum + 0.5)
        vh = float(E @ xh + k @ (y - C @ xh))
        un = float((N @ xh)[0])
        if vh > 0:
            w = F.positive.magnitude(vh)
        elif vh < 0:
            w = -F.negative.magnitude(-vh)
        else:
            w = min(max(un, -F.negative.Fs), F.positive.Fs)
        u = un + float(w)
        for _ in range(substeps):
            xt = Phi @ x + Gam * u
            vt = float(E @ xt)
            if -gam * F.negative.Fs <= vt <= gam * F.positive.Fs:
                x = Phis @ x if stuck else xt - Gam * (vt / gam)
                x = x - E * (float(E @ x) / float(E @ E))  # v = 0 exactly
                stuck = True
            else:
                br = F.positive if vt > 0 else F.negative
                a = abs(vt)
                s = brentq(
                    lambda s, br=br, a=a: s + gam * float(br.magnitude(s)) - a,
                    0.0,
                    a,
                    xtol=1e-300,
                    rtol=1e-15,
                )
                f = math.copysign(float(br.magnitude(s)), vt)
                x = xt - Gam * f
                stuck = False
        xh = Phio @ xh + Gamo @ y
        out_x.append(x.copy())
        out_xh.append(xh.copy())
    return np.array(out_x), np.array(out_xh)
