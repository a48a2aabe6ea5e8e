"""Closed-form design rule of the 1-DOF arm (section V.B), derived from the exact SPR conditions.

For the arm (eq. 27) with H = [-k, 1] and L = [l1, l2]', eq. (32) gives

    T(s) = (s + a) / (J (s^2 + b s + c)),
    a = l1 - k,   b = l1 + (lambda + Fv) / J,   c = l2 + (l1 (lambda + Fv) - lambda k) / J.

By Khalil's Lemma 6.1, T is SPR iff it is Hurwitz (b > 0, c > 0), Re T(jw) > 0 for all w and
lim w^2 Re T(jw) > 0. With eq. (33), Re T(jw) J |den|^2 = (b - a) w^2 + a c, so the conditions
are exactly

    k > -(lambda + Fv) / J,      (b - a > 0: the tail)
    l1 > k,                      (a > 0: Re T(0) > 0; with the first it implies b > 0)
    l2 > phi(k, l1) = (k lambda - l1 (lambda + Fv)) / J,   (c > 0)

and Theorem 1 also needs (M, B) controllable and (H, M) observable, i.e. no pole-zero
cancellation: den(-a) = c - a (b - a) != 0. The paper prints ``l1 > -(lambda + Fv)/J`` instead
of ``l1 > k``; that is necessary but not sufficient (k = 98, l1 = 97 satisfies the printed rule
and is not SPR). The Table II bounds 95.75 and 59.47 are -(lambda+ + Fv+)/J and
-(lambda- + Fv-)/J.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["ArmRule", "arm_rule", "table_ii_bounds"]


@dataclass(frozen=True)
class ArmRule:
    """The exact SPR rule of the arm for given J [kg m^2/rad], Fv [N m s/rad], lambda."""

    J: float
    Fv: float
    lam: float

    @property
    def k_min(self) -> float:
        """k and l1 must exceed this (Table II) [1/s]."""
        return -(self.lam + self.Fv) / self.J

    def phi(self, k: float, l1: float) -> float:
        """phi(k, l1) of Table II, the lower bound on l2 [1/s^2]."""
        return (k * self.lam - l1 * (self.lam + self.Fv)) / self.J

    def holds(self, k: float, l1: float, l2: float) -> bool:
        """True iff Theorem 1 holds for (k, l1, l2): SPR and minimal."""
        a = l1 - k
        b = l1 + (self.lam + self.Fv) / self.J
        c = l2 + (l1 * (self.lam + self.Fv) - self.lam * k) / self.J
        spr = (b - a) > 0 and a > 0 and c > 0
        minimal = c - a * (b - a) != 0
        return spr and minimal


def arm_rule(*, J: float, Fv: float, lam: float) -> ArmRule:
    """The exact rule for the arm with inertia J, viscous Fv in A and sector constant lambda."""
    return ArmRule(J=J, Fv=Fv, lam=lam)


def table_ii_bounds(*, J: float | None = None) -> tuple[float, float]:
    """(bound for x2 > 0, bound for x2 < 0) of Table II from Table I, each branch's own Fv
    (J default: the paper's 0.026)."""
    from frictobs.model.friction import FrictionModel, StribeckBranch
    from frictobs.model.paper import ARM_INERTIA, TABLE_I

    J = ARM_INERTIA if J is None else J
    out = []
    for b in (TABLE_I.positive, TABLE_I.negative):
        stribeck = FrictionModel(StribeckBranch(Fs=b.Fs, Fc=b.Fc, vs=b.vs, delta=b.delta, form=b.form))
        out.append(arm_rule(J=J, Fv=b.Fv, lam=stribeck.sector_constant()).k_min)
    return out[0], out[1]
