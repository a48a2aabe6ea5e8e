"""The accuracy cases: the paper's numbers, the named syntheses, and friction identification."""

from __future__ import annotations

from collections.abc import Callable

from frictobs.bench._model import AccuracyCase, Context
from frictobs.bench._plants import SYNTHESIS_PROBLEMS, arm_problem, design_cases
from frictobs.model.paper import (
    ARM_FV_IN_A,
    ARM_INERTIA,
    HARDWARE_ERROR_COMPENSATED,
    HARDWARE_ERROR_UNCOMPENSATED,
    LAMBDA_MINUS,
    LAMBDA_PLUS,
    NOMINAL_K,
    NOMINAL_L,
    NOMINAL_N,
    PAPER_LAMBDA,
    TABLE_II_BOUND_MINUS,
    TABLE_II_BOUND_PLUS,
)

__all__ = ["identification_cases", "paper_cases", "supremum_cases", "synthesis_cases"]

ARM_FV = ARM_FV_IN_A


# -- figures of the paper ----------------------------------------------------------------------
def _stribeck_part(side: str) -> float:
    """lambda of the Stribeck part (no viscous term) of one branch of Table I."""
    from frictobs.model.friction import FrictionModel, StribeckBranch
    from frictobs.model.paper import TABLE_I

    b = getattr(TABLE_I, side)
    return FrictionModel(
        StribeckBranch(Fs=b.Fs, Fc=b.Fc, vs=b.vs, delta=b.delta, form=b.form)
    ).sector_constant()


def _table_ii(i: int) -> float:
    from frictobs.checks.rules import table_ii_bounds

    return table_ii_bounds()[i]


def _lambda_numeric(ctx: Context) -> float:
    from frictobs.model.paper import TABLE_I

    return TABLE_I.sector_constant(method="numeric")


def _nominal(ctx: Context, l1: float = NOMINAL_L[0][0]):
    from frictobs.checks.verification import verify
    from frictobs.model.plant import rotating_arm

    def run():
        return verify(
            rotating_arm(),
            k=NOMINAL_K,
            L=[[l1], list(NOMINAL_L[1])],
            N=NOMINAL_N,
            lam=PAPER_LAMBDA,
            certificate=False,
        )

    return ctx.memo(("nominal", l1), run)


def _nominal_figure(attr: str, l1: float = NOMINAL_L[0][0]) -> Callable[[Context], float]:
    """``ctx -> float(verification.<attr>)`` of the nominal gains of Table II with this l1."""
    return lambda ctx: float(getattr(_nominal(ctx, l1), attr))


def _fig4_error(compensation: bool) -> Callable[[Context], float]:
    """``ctx -> steady-state error`` of the simulation of Fig. 4 (simulated once per run)."""

    def run():
        from frictobs.simulation import fig4

        return fig4(compensation=compensation).metrics

    return lambda ctx: ctx.memo(("fig4", compensation), run).steady_state_error


# -- friction identification -------------------------------------------------------------------
def _identification(ctx: Context, robust: bool):
    def run():
        from frictobs.identification import fit_friction, synthetic_experiment
        from frictobs.model.paper import TABLE_I

        if robust:
            v, tau = synthetic_experiment(TABLE_I, n_per_side=40, noise=0.005, outliers=4, seed=0)
            return fit_friction(v, tau, loss="soft_l1")
        v, tau = synthetic_experiment(TABLE_I, n_per_side=40, noise=0.005, seed=0)
        return fit_friction(v, tau)

    return ctx.memo(("fit", robust), run)


def _fitted_parameter(robust: bool, side: str, par: str) -> Callable[[Context], float]:
    """``ctx -> par`` of the fitted branch on ``side`` ("positive" or "negative")."""
    return lambda ctx: getattr(getattr(_identification(ctx, robust), side).branch, par)


def _fitted_lambda(robust: bool) -> Callable[[Context], float]:
    """``ctx -> lambda`` of the fitted model."""
    return lambda ctx: _identification(ctx, robust).sector_constant


#: Tolerances of the identification cases, about four standard deviations of the estimators
#: on this experiment (see :func:`frictobs.identification.fit_friction`, Notes).
_FIT_TOL = {"Fs": 0.012, "Fc": 0.012, "vs": 0.02, "Fv": 0.015}
_FIT_UNIT = {"Fs": "N m", "Fc": "N m", "vs": "rad/s", "Fv": "N m s/rad"}


# -- the cases ---------------------------------------------------------------------------------
def paper_cases() -> list[AccuracyCase]:
    """The numbers of the paper: lambda, Table II, the nominal gains, Fig. 4."""
    return [*_sector_cases(), *_nominal_cases(), *_fig4_cases()]


def _sector_cases() -> list[AccuracyCase]:
    """lambda+-, the numeric lambda of Table I and the Table II bounds."""
    from frictobs.model.paper import TABLE_I

    return [
        AccuracyCase(
            "paper.lambda_plus",
            lambda ctx: _stribeck_part("positive"),
            LAMBDA_PLUS,
            atol=1e-3,
            unit="N m s/rad",
            source="section V.A, lambda+ = -2.572 (three printed decimals)",
        ),
        AccuracyCase(
            "paper.lambda_minus",
            lambda ctx: _stribeck_part("negative"),
            LAMBDA_MINUS,
            atol=1e-3,
            unit="N m s/rad",
            source="section V.A, lambda- = -1.625",
        ),
        AccuracyCase(
            "paper.table_i.lambda_numeric",
            _lambda_numeric,
            TABLE_I.sector_constant(),
            rtol=1e-4,
            unit="N m s/rad",
            source="closed form eq. (6) of Table I, full viscous terms (numeric: model-agnostic minimum)",
        ),
        AccuracyCase(
            "paper.table_ii.bound_plus",
            lambda ctx: _table_ii(0),
            TABLE_II_BOUND_PLUS,
            atol=0.01,
            unit="1/s",
            source="Table II, k and l1 > 95.75 for x2 > 0 (two printed decimals)",
        ),
        AccuracyCase(
            "paper.table_ii.bound_minus",
            lambda ctx: _table_ii(1),
            TABLE_II_BOUND_MINUS,
            atol=0.01,
            unit="1/s",
            source="Table II, k and l1 > 59.47 for x2 < 0 (two printed decimals)",
        ),
    ]


def _nominal_cases() -> list[AccuracyCase]:
    """The paper's hand-tuned gains (section V.B)."""
    L1 = NOMINAL_L[0][0]
    lam_rob = -(ARM_FV + NOMINAL_K[0] * ARM_INERTIA)
    return [
        AccuracyCase(
            "paper.nominal.theorems_1_2",
            _nominal_figure("passed"),
            1.0,
            unit="pass",
            source="section V.B: k = 98, L = [100, 80]', N = [-8, -0.9] satisfy Theorems 1 and 2",
        ),
        AccuracyCase(
            "paper.nominal.beta_sup",
            _nominal_figure("beta_sup"),
            L1 - NOMINAL_K[0],
            rtol=1e-5,
            unit="1/s",
            source="T(s) has its zero at -(l1 - k): T(s - beta) is SPR iff beta < l1 - k = 2",
        ),
        AccuracyCase(
            "paper.nominal.lambda_robust",
            _nominal_figure("lambda_robust"),
            lam_rob,
            rtol=1e-5,
            unit="N m s/rad",
            source=f"k > -(lambda + Fv)/J solved for lambda: -(Fv + k J) = {lam_rob:.4g}",
        ),
        AccuracyCase(
            "paper.nominal.l1_97_rejected",
            _nominal_figure("passed", l1=97.0),
            0.0,
            unit="pass",
            source="k = 98, l1 = 97 meets the printed rule l1 > 95.75 but not l1 > k: not SPR",
        ),
    ]


def _fig4_cases() -> list[AccuracyCase]:
    """The Fig. 4 experiment, simulated with set-valued friction."""
    return [
        AccuracyCase(
            "paper.fig4.uncompensated",
            _fig4_error(False),
            HARDWARE_ERROR_UNCOMPENSATED,
            check="at_least",
            unit="rad",
            source="Fig. 4: without compensation the arm sticks with an error > 0.29 rad",
        ),
        AccuracyCase(
            "paper.fig4.uncompensated.value",
            _fig4_error(False),
            None,
            rtol=1e-3,
            unit="rad",
            source="simulation of Fig. 4 (set-valued friction, dt = 1e-4 s): the baseline's value",
        ),
        AccuracyCase(
            "paper.fig4.compensated",
            _fig4_error(True),
            HARDWARE_ERROR_COMPENSATED,
            check="at_most",
            unit="rad",
            source="Fig. 4: with compensation the error is below 1e-3 rad on the hardware",
        ),
        AccuracyCase(
            "paper.fig4.compensated.exact_model",
            _fig4_error(True),
            1e-9,
            check="at_most",
            unit="rad",
            source="the compensator cancels the friction exactly as modelled: zero error up to rounding",
        ),
    ]


def synthesis_cases() -> list[AccuracyCase]:
    """``synthesis.<problem>.beta`` and ``.certified`` of every named synthesis problem."""
    out: list[AccuracyCase] = []
    for p in SYNTHESIS_PROBLEMS:
        out += design_cases(
            f"synthesis.{p.name}",
            ("design", p.name),
            p.build,
            reference=p.reference,
            # a closed form is a supremum: the design must reach 99 % of it and stay below it;
            # without one, the baseline's value within three bisection tolerances
            rtol=1e-2 if p.reference is not None else 3e-3,
            check="close",
            source=p.source,
            quick=p.quick,
            max_solves=10 if p.seed is None else None,
        )
    return out


def _normalised_beta(J: float) -> Callable[[Context], float]:
    """beta / R of the arm with inertia and friction scaled by J, disk R = 100 (a unit change)."""

    def compute(ctx: Context) -> float:
        from frictobs.synthesis.observer import synthesize

        pr = arm_problem(max_pole_radius=100.0, max_k=1000.0, J=J)
        return synthesize(pr, binding=False).beta / 100.0

    return compute


def _multi_output(ctx: Context) -> float:
    """beta / R of the arm measuring position and velocity (C = I, k a row of two)."""
    from frictobs.model.plant import Plant, rotating_arm
    from frictobs.synthesis.observer import synthesize

    arm = rotating_arm()
    p = Plant(A=arm.A, B=arm.B, C=[[1.0, 0.0], [0.0, 1.0]], E=arm.E, friction=arm.friction, name="arm, C = I")
    return synthesize(p, lam=PAPER_LAMBDA, max_pole_radius=100.0, max_k=1000.0, binding=False).beta / 100.0


def supremum_cases() -> list[AccuracyCase]:
    """The same problem in other units gives the same normalised decay rate; two outputs work."""
    out = [
        AccuracyCase(
            f"synthesis.units.J{J:g}",
            _normalised_beta(J),
            1.0,
            check="close",
            atol=1e-2,
            unit="beta/R",
            source="arm with J and friction scaled by this factor: the same problem, supremum R",
            quick=J in (1e-4, 1e3),
        )
        for J in (1e-4, 1e-2, 1.0, 1e3)
    ]
    out.append(
        AccuracyCase(
            "synthesis.arm.two_outputs",
            _multi_output,
            1.0,
            check="close",
            atol=1e-2,
            unit="beta/R",
            source="the arm with C = I (m = 2) under |s| < 100: supremum R",
        )
    )
    return out


def identification_cases() -> list[AccuracyCase]:
    """Table I fitted back from seeded synthetic data, without and with outliers."""
    from frictobs.model.paper import TABLE_I

    out = []
    for robust in (False, True):
        fitted_lambda = _fitted_lambda(robust)
        tag = "table_i_outliers" if robust else "table_i"
        what = "soft_l1 loss, 4 outliers of 0.3 N m" if robust else "linear loss (eq. 31)"
        for side, sign in (("positive", "+"), ("negative", "-")):
            for par, tol in _FIT_TOL.items():
                out.append(
                    AccuracyCase(
                        f"identification.{tag}.{par}{sign}",
                        _fitted_parameter(robust, side, par),
                        float(getattr(getattr(TABLE_I, side), par)),
                        atol=tol,
                        unit=_FIT_UNIT[par],
                        source=f"Table I; seeded data, {what}; tolerance about 4 standard deviations",
                        quick=not robust,
                    )
                )
        out.append(
            AccuracyCase(
                f"identification.{tag}.lambda",
                fitted_lambda,
                TABLE_I.sector_constant(),
                atol=0.5,
                unit="N m s/rad",
                source=f"lambda of Table I; seeded data, {what}; about 4 standard deviations",
                quick=not robust,
            )
        )
        out.append(
            AccuracyCase(
                f"identification.{tag}.lambda.value",
                fitted_lambda,
                None,
                atol=1e-4,
                unit="N m s/rad",
                source="the same seeded fit: the baseline's value",
                quick=not robust,
            )
        )
    return out
