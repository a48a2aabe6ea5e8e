"""Measurement noise through the compensator of p friction elements: the noise gain gamma and
the per-element gains.

With y = C x + w (w m-dimensional), the compensation of eq. (11), element by element, evaluates
friction i at z_i = (E xh + K (y - C xh))_i, so the arguments z = E xh + K (y - C xh) (a
p-vector, K p x m) err from the true friction velocities v = E x by

    s = E x - z = (E - K C) e - K w = H e - K w,    e = x - xh.

The observer xh' = A xh + L (y - C xh) - B w_c + B u with the compensation w_c = F(z) and the
plant x' = A x - B F(E x) + B u give e' = (A - L C) e - B (F(E x) - F(z)) - L w. With each
friction at its sector slope (F(v) - F(z) = Lambda s, the loop transformation of Theorem 1,
eq. 13-14 with the monotone increment set to zero, as for p = 1),

    e' = (A - L C - B Lambda H) e - (L - B Lambda K) w = M e - L2 w,    L2 = L - B Lambda K,
    s  = H e - K w,

so w reaches s through the p x m transfer matrix

    T_w(s) = -H (sI - M)^-1 L2 - K        [units of v per unit of y].

M is the matrix whose decay the certificate proves (eq. 15: |e(t)| <= alpha |e(0)| e^-beta t), so
T_w is stable for every certified design. Two figures:

* the **noise gain** gamma = ||T_w||_inf = sup_w sigma_max(T_w(jw)) (>= sigma_max(K), the
  feedthrough), the worst amplification of a noise vector of unit 2-norm into the vector of the
  friction arguments' errors, bracketed as for p = 1 by
  :func:`frictobs.analysis.noise.hinf_norm`: gamma is attained at the returned frequency and
  ||T_w||_inf < ``upper`` is proven (a Hamiltonian with no eigenvalue within its rounding bound
  of the imaginary axis);
* the **per-element gains** gamma_i = ||T_w,i||_inf of row i of T_w (1 x m): the worst
  amplification of the noise into the argument of friction i alone, bracketed the same way. They
  say which friction the noise reaches; max_i gamma_i <= gamma <= sqrt(sum_i gamma_i^2).

For p = 1, T_w is the transfer function of :func:`frictobs.analysis.noise.noise_transfer` and
gamma is :func:`frictobs.analysis.noise.noise_gain`'s (the same matrices, the same bracketing).

Units (:mod:`frictobs.model.multi_units`): gamma in the elements' velocity per unit of y ("m/s
per m" on a linear plant, "rad/s per rad" on a rotary one), row i in element i's velocity per
unit of y; the frequency in 1/s on a linear plant, rad/s otherwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from frictobs._validate import as_matrix
from frictobs.analysis.noise import NoiseGain, hinf_norm
from frictobs.checks.multi import error_matrices
from frictobs.errors import InputError
from frictobs.model.multi import MultiPlant
from frictobs.model.multi_units import frequency_unit, noise_gain_unit

__all__ = ["MultiNoiseGain", "noise_gain_multi", "noise_transfer_multi"]


def noise_transfer_multi(
    plant: MultiPlant, L: np.ndarray, K: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(M, -L2, H, -K) of T_w(s) = -H (sI - M)^-1 L2 - K (module docstring): w (m,) to s (p,)."""
    M, H = error_matrices(plant, L, K)
    L2 = L - plant.B @ plant.Lambda @ K
    return M, -L2, H, -K


@dataclass(frozen=True)
class MultiNoiseGain:
    """The H-infinity norm of the p x m noise transfer T_w and of each of its rows (module docs).

    Attributes
    ----------
    gamma : float
        ||T_w||_inf [units of v per unit of y, rad/s per rad for angles], attained at
        ``frequency`` (or approached as w -> inf).
    frequency : float
        Where the peak is [rad/s, 1/s on a linear plant]; ``math.inf`` when the supremum is the
        feedthrough sigma_max(K).
    feedthrough : float
        sigma_max(K), a lower bound of gamma.
    upper : float
        Proven upper end: ||T_w||_inf < upper (normally gamma (1 + 2 rtol)).
    elements : tuple of NoiseGain
        Per element i: ||T_w,i||_inf of row i (its ``feedthrough`` |K_i|, its ``upper`` proven).
    unit : str
        The unit of gamma (:func:`frictobs.model.multi_units.noise_gain_unit`).
    element_units : tuple of str
        The unit of each gamma_i (empty: ``unit`` for every row).
    frequency_unit : str
        The unit of the frequencies ("rad/s", or "1/s" on a linear plant).
    """

    gamma: float
    frequency: float
    feedthrough: float
    upper: float
    elements: tuple[NoiseGain, ...]
    unit: str = "rad/s per rad"
    element_units: tuple[str, ...] = ()
    frequency_unit: str = "rad/s"

    @property
    def element_gains(self) -> tuple[float, ...]:
        """gamma_i of each element (row i of T_w)."""
        return tuple(e.gamma for e in self.elements)

    def to_dict(self) -> dict[str, Any]:
        return {
            "gamma": self.gamma,
            "frequency": None if math.isinf(self.frequency) else self.frequency,
            "feedthrough": self.feedthrough,
            "upper": self.upper,
            "elements": [
                {**e.to_dict(), "units": {"gamma": self.row_unit(i), "frequency": self.frequency_unit}}
                for i, e in enumerate(self.elements)
            ],
            "units": {"gamma": self.unit, "frequency": self.frequency_unit},
        }

    def row_unit(self, i: int) -> str:
        """The unit of gamma_i (row i of T_w, 0-based)."""
        return self.element_units[i] if self.element_units else self.unit


def noise_gain_multi(plant: MultiPlant, L: Any, K: Any, *, rtol: float = 1e-9) -> MultiNoiseGain:
    """gamma = ||T_w||_inf and the per-element gains of the gains L (n x m), K (p x m).

    Parameters
    ----------
    plant : MultiPlant
        The plant with its sector constants (Lambda enters M and L2).
    L, K : array_like
        Observer gains, (n, m) and (p, m); a :class:`~frictobs.synthesis.multi.MultiDesign`'s.
    rtol : float
        Relative width of each bracket (:func:`frictobs.analysis.noise.hinf_norm`).

    Returns
    -------
    MultiNoiseGain

    Raises
    ------
    InputError
        Bad plant or gains, or M not Hurwitz (no certificate can hold for such gains).
    NumericalError
        A bracket could not be found in double precision.
    """
    if not isinstance(plant, MultiPlant):
        raise InputError(f"plant must be a frictobs MultiPlant, received {type(plant).__name__}")
    L = as_matrix("L", L, (plant.n, plant.m))
    K = as_matrix("K", K, (plant.p, plant.m))
    M, Bw, H, Dw = noise_transfer_multi(plant, L, K)
    gamma, w, upper = hinf_norm(M, Bw, H, Dw, rtol=rtol)
    rows = []
    for i in range(plant.p):
        g, wi, ui = hinf_norm(M, Bw, H[i : i + 1], Dw[i : i + 1], rtol=rtol)
        rows.append(NoiseGain(gamma=g, frequency=wi, feedthrough=float(np.linalg.norm(Dw[i])), upper=ui))
    return MultiNoiseGain(
        gamma=gamma, frequency=w, feedthrough=float(np.linalg.norm(Dw, 2)), upper=upper, elements=tuple(rows),
        unit=noise_gain_unit(plant), element_units=tuple(noise_gain_unit(plant, i) for i in range(plant.p)),
        frequency_unit=frequency_unit(plant),
    )  # fmt: skip
