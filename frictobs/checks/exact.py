"""Exact decisions in rational arithmetic, for where float64 cannot decide.

Every double is a rational number, so a matrix given in floating point has an exact rational
value, and the questions frictobs asks of it have exact answers:

* **positive definiteness** of a symmetric matrix by its LDL' factorisation without pivoting
  (all pivots positive, i.e. all leading principal minors positive: Sylvester's criterion);
* **Hurwitz** (all roots of the characteristic polynomial in Re s < 0) by the Routh array;
  eigenvalues on the imaginary axis by gcd(p(s), p(-s)) and a Sturm count of its real roots;
* **roots in the disk** |s| < R by the Moebius map s = R (w + 1) / (w - 1), which takes the
  disk onto Re w < 0, followed by the Routh array;
* **SPR** of T(s) = H (sI - M)^-1 B (SISO, relative degree one; Khalil, Nonlinear Systems,
  Lemma 6.1): M Hurwitz, H B > 0, and r(x) = Re[num(j w) den(-j w)] (x = w^2) positive on
  x >= 0 with a positive leading coefficient of degree n - 1 (lim w^2 Re T(jw) > 0); the
  positivity by r(0) > 0 and a Sturm count of 0 roots in (0, inf).

The arithmetic is python-flint's (FLINT): ``fmpq`` rationals, ``fmpq_mat`` for the
characteristic polynomial, ``fmpq_poly`` for the polynomial algebra. Nothing here rounds.
"""

from __future__ import annotations

import math
from itertools import pairwise
from typing import Any, Literal

import numpy as np

from frictobs.errors import NonFiniteError

__all__ = [
    "disk_contains_roots",
    "hurwitz_poly",
    "matrix_hurwitz",
    "positive_definite",
    "rational",
    "rational_matrix",
    "real_roots_in",
    "spr",
]


def rational(x: Any) -> Any:
    """The exact rational value of a finite double (``flint.fmpq``)."""
    from flint import fmpq

    x = float(x)
    if not math.isfinite(x):
        raise NonFiniteError(f"exact arithmetic needs finite numbers, received {x!r}")
    num, den = x.as_integer_ratio()
    return fmpq(num, den)


def rational_matrix(A: Any) -> Any:
    """The exact rational value of a 2-D float array (``flint.fmpq_mat``)."""
    from flint import fmpq_mat

    A = np.atleast_2d(np.asarray(A, dtype=float))
    rows, cols = A.shape
    return fmpq_mat(rows, cols, [rational(v) for v in A.ravel()])


def _poly(coeffs: list) -> Any:
    from flint import fmpq_poly

    return fmpq_poly(coeffs)


def hurwitz_poly(p: Any) -> bool:
    """All roots of the rational polynomial ``p`` (degree >= 1) lie in Re s < 0 (Routh array).

    A Hurwitz polynomial has coefficients of one sign and a Routh array whose first column
    keeps that sign; a zero in the first column means a root on or right of the axis.
    """
    c = [p[i] for i in range(p.degree(), -1, -1)]  # highest power first
    if not c or p.degree() < 1:
        return False
    if c[0] < 0:
        c = [-x for x in c]
    if any(x <= 0 for x in c):
        return False
    row0, row1 = c[0::2], c[1::2]
    while row1:
        if row1[0] <= 0:
            return False
        ratio = row0[0] / row1[0]
        nxt = [row0[i + 1] - ratio * (row1[i + 1] if i + 1 < len(row1) else 0) for i in range(len(row0) - 1)]
        row0, row1 = row1, nxt
    return True


def _sign_changes(values: list) -> int:
    signs = [v > 0 for v in values if v != 0]
    return sum(1 for a, b in pairwise(signs) if a != b)


def _sturm(p: Any) -> list:
    seq = [p, p.derivative()]
    while seq[-1].degree() > 0:
        r = -(seq[-2] % seq[-1])
        if r.is_zero():
            break
        seq.append(r)
    return seq


def real_roots_in(p: Any, lo: Any = None, hi: Any = None) -> int:
    """Number of distinct real roots of ``p`` in (lo, hi] (None: -inf / +inf), Sturm's theorem."""
    if p.is_zero():
        raise ValueError("the zero polynomial has every number as a root")
    if p.degree() < 1:
        return 0
    seq = _sturm(p)

    def at(x: Any) -> int:
        if x is None:
            return -1
        return _sign_changes([q(x) for q in seq])

    def at_inf(sign: int) -> int:
        return _sign_changes([q.leading_coefficient() * (sign ** q.degree()) for q in seq])

    v_lo = at_inf(-1) if lo is None else at(lo)
    v_hi = at_inf(1) if hi is None else at(hi)
    return v_lo - v_hi


def _re_im_on_axis(p: Any) -> tuple[Any, Any]:
    """Real polynomials R, I with p(j w) = R(w) + j I(w)."""
    re, im = [], []
    for i in range(p.degree() + 1):
        c = p[i]
        unit = i % 4  # j^i = 1, j, -1, -j
        re.append(c if unit == 0 else (-c if unit == 2 else 0))
        im.append(c if unit == 1 else (-c if unit == 3 else 0))
    return _poly(re), _poly(im)


def _reflect(p: Any) -> Any:
    """p(-s)."""
    return _poly([p[i] if i % 2 == 0 else -p[i] for i in range(p.degree() + 1)])


def matrix_hurwitz(A: Any) -> Literal["stable", "marginal", "unstable"]:
    """Exact stability of a float (or ``fmpq_mat``) matrix from its characteristic polynomial p:
    "stable" (Hurwitz), "marginal" (eigenvalues on the imaginary axis, none right of it) or
    "unstable" (an eigenvalue with Re > 0).

    The axis roots j w are common roots of p(s) and p(-s); h = gcd(p(s), p(-s)) holds them and
    the pairs (z, -z) of roots of p (one of which lies right of the axis). Without the roots of
    h, p must be Hurwitz; h without its roots at 0 is even, h(s) = u(s^2), and its roots all lie
    on the axis iff every root of u is real and negative (Sturm count = number of distinct roots).
    """
    Aq = A if hasattr(A, "charpoly") else rational_matrix(A)
    p = Aq.charpoly()
    if hurwitz_poly(p):
        return "stable"
    h = p.gcd(_reflect(p))
    if h.degree() < 1:
        return "unstable"
    rest = p
    while True:
        g = rest.gcd(h)
        if g.degree() < 1:
            break
        rest = rest // g
    if rest.degree() >= 1 and not hurwitz_poly(rest):
        return "unstable"
    s = _poly([0, 1])
    while h.degree() >= 1 and h[0] == 0:
        h = h // s
    if h.degree() >= 1:
        u = _poly([h[i] for i in range(0, h.degree() + 1, 2)])
        distinct = u // u.gcd(u.derivative())
        if real_roots_in(u, None, 0) != distinct.degree() or u(0) == 0:
            return "unstable"
    return "marginal"


def disk_contains_roots(p: Any, radius: Any) -> bool:
    """All roots of ``p`` lie in the open disk |s| < ``radius`` (a rational > 0): the Moebius
    map s = R (w + 1) / (w - 1) takes the disk onto Re w < 0; Routh on the image."""
    n = p.degree()
    R = radius if hasattr(radius, "denom") else rational(radius)
    wp1, wm1 = _poly([1, 1]), _poly([-1, 1])
    image = _poly([0])
    for i in range(n + 1):
        image += p[i] * R**i * wp1**i * wm1 ** (n - i)
    return image.degree() == n and hurwitz_poly(image)


def positive_definite(S: Any) -> bool:
    """The symmetric rational matrix ``S`` (``fmpq_mat``) is positive definite: LDL' without
    pivoting has only positive pivots (Sylvester's criterion). ``S`` must be exactly symmetric."""
    n = S.nrows()
    a = [[S[i, j] for j in range(n)] for i in range(n)]
    for i in range(n):
        for j in range(i):
            if a[i][j] != a[j][i]:
                raise ValueError("positive_definite needs an exactly symmetric matrix")
    for k in range(n):
        piv = a[k][k]
        if piv <= 0:
            return False
        for i in range(k + 1, n):
            f = a[i][k] / piv
            if f == 0:
                continue
            for j in range(k + 1, i + 1):
                a[i][j] -= f * a[j][k]
                a[j][i] = a[i][j]
    return True


def spr(M: Any, B: Any, H: Any) -> tuple[bool, str]:
    """Exact SPR test of T(s) = H (sI - M)^-1 B (``fmpq_mat`` M n x n, B n x 1, H 1 x n).

    Returns (decision, reason); the reason is empty when SPR (module docs)."""
    n = M.nrows()
    den = M.charpoly()
    num = (M - B * H).charpoly() - den  # H adj(sI - M) B = det(sI - M + B H) - det(sI - M)
    if not hurwitz_poly(den):
        return False, "M is not Hurwitz (exact Routh test)"
    hb = (H * B)[0, 0]
    if not hb > 0:
        return False, "H B is not positive"
    Rn, In = _re_im_on_axis(num)
    Rd, Id = _re_im_on_axis(den)
    q = Rn * Rd + In * Id  # Re[num(jw) conj(den(jw))], even in w
    r = _poly([q[i] for i in range(0, q.degree() + 1, 2)]) if not q.is_zero() else q
    if r.is_zero() or r.degree() != n - 1 or not r.leading_coefficient() > 0:
        return False, "lim w^2 Re T(jw) is not positive"
    if not r(0) > 0:
        return False, "Re T(0) is not positive"
    if real_roots_in(r, 0, None) > 0:
        return False, "Re T(jw) reaches zero (exact Sturm count)"
    return True, ""
