"""The numbers of the paper, in one place (section V, Tables I and II, Fig. 4).

Everything that reproduces the paper (the arm preset, the CLI defaults, the simulation of
Fig. 4, the regression benchmarks and the tests) takes its numbers from here. Shapes follow
the API: k is a row over the m outputs, L is n x m, N is 1 x n.
"""

from __future__ import annotations

from frictobs.model.friction import FrictionModel, StribeckBranch

__all__ = [
    "ARM_FV_IN_A",
    "ARM_INERTIA",
    "ENCODER_COUNTS",
    "FIG4_T",
    "FIG4_X0",
    "FIG4_XHAT0",
    "HARDWARE_ERROR_COMPENSATED",
    "HARDWARE_ERROR_UNCOMPENSATED",
    "LAMBDA_MINUS",
    "LAMBDA_PLUS",
    "NOMINAL_K",
    "NOMINAL_L",
    "NOMINAL_N",
    "PAPER_LAMBDA",
    "SAMPLE_RATE",
    "TABLE_I",
    "TABLE_II_BOUND_MINUS",
    "TABLE_II_BOUND_PLUS",
]

#: Inertia of the arm, J [kg m^2/rad] (section V.A, from a Bode plot).
ARM_INERTIA = 0.026

#: Table I: asymmetric Stribeck friction of the arm (delta = 1), each branch with its full
#: viscous coefficient Fv [N m s/rad]; Fs, Fc [N m], vs [rad/s].
TABLE_I = FrictionModel.asymmetric(
    positive=StribeckBranch(Fs=0.57, Fc=0.39, vs=0.07, delta=1.0, Fv=0.082),
    negative=StribeckBranch(Fs=0.51, Fc=0.38, vs=0.08, delta=1.0, Fv=0.079),
)

#: Viscous coefficient the paper keeps in A, Fv- of Table I (section V.B) [N m s/rad].
ARM_FV_IN_A = 0.079

#: Slope bounds of the fitted Stribeck curves as printed (section V.A) [N m s/rad].
LAMBDA_PLUS = -2.572
LAMBDA_MINUS = -1.625
#: The sector constant the paper designs with: lambda = lambda+ = -2.572 [N m s/rad].
PAPER_LAMBDA = LAMBDA_PLUS

#: Table II: k and l1 must exceed these for x2 > 0 and x2 < 0 (two printed decimals) [1/s].
TABLE_II_BOUND_PLUS = 95.75
TABLE_II_BOUND_MINUS = 59.47

#: Nominal design variables of Table II: k (m = 1) [1/s], L (n x m) [1/s, 1/s^2],
#: N (1 x n) [N m/rad, N m s/rad].
NOMINAL_K: tuple[float, ...] = (98.0,)
NOMINAL_L: tuple[tuple[float, ...], ...] = ((100.0,), (80.0,))
NOMINAL_N: tuple[tuple[float, ...], ...] = ((-8.0, -0.9),)

#: Fig. 4 experiment: initial state x(0) [rad, rad/s], estimate xh(0), duration [s].
FIG4_X0: tuple[float, ...] = (-1.57, 0.0)
FIG4_XHAT0: tuple[float, ...] = (-1.5, 0.0)
FIG4_T = 10.0

#: The laboratory set-up: dSPACE sample rate [Hz] and encoder increments per motor revolution.
SAMPLE_RATE = 5000.0
ENCODER_COUNTS = 20000.0

#: Steady-state errors measured on the hardware (Fig. 4): without compensation more than
#: this, with compensation less than this [rad].
HARDWARE_ERROR_UNCOMPENSATED = 0.29
HARDWARE_ERROR_COMPENSATED = 1e-3
