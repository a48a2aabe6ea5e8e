"""Closed-loop simulation with set-valued friction (eq. 9-12): Fig. 4, sampled data, metrics.

The loop is the plant (9) ``x' = A x - B F(E x) + B u``, ``y = C x``, the controller (10)
``u = N xh + F(v_hat, N xh)`` with ``v_hat = E xh + k (y - C xh)`` and the compensation term
of eq. (11) (``u = N xh`` without compensation), and the observer (12)
``xh' = (A + B N) xh + L (y - C xh)``. The compensator's friction model may differ from the
plant's (over- and under-compensation); by default it is the plant's.

Friction is set-valued (Remark 2): at v = 0 the force is any value in ``[-Fs-, Fs+]``, so the
plant really sticks, and solutions are Filippov solutions.

Integrator (time-stepping, implicit in the new velocity)
--------------------------------------------------------
Over one step of length h the inputs that are not part of the linear dynamics are held: the
compensation w (continuous mode) or the whole control u (sampled mode), and the friction
force f. The linear part is then advanced *exactly* by the matrix exponential (zero-order
hold discretisation),

    z+ = Phi z + Gam (w - f),   Phi = exp(A_z h),   Gam = int_0^h exp(A_z s) ds B_z,

with ``z = [x; xh]`` in continuous mode (plant and observer together, so ``N xh`` and
``L (y - C xh)`` act continuously) and ``z = x`` in sampled mode. The force f is taken at the
*end* of the step (implicit Euler for the friction, a Moreau-type time-stepping): with
``v~`` the velocity the step would reach without friction and ``gam = E_z Gam`` (= h E B to
first order), the new velocity solves

    v+ = v~ - gam f,   f in F(v+).

* Stick if ``-gam Fs- <= v~ <= gam Fs+``: ``v+ = 0`` and ``f = v~ / gam`` (the stiction force
  that keeps the plant at rest, inside the interval).
  While the plant stays stuck, the step uses the exact stuck dynamics instead,
  ``x' = (I - B E / (E B)) A x`` (the friction absorbs u), so that the velocity is zero
  through the whole step and the position does not creep.
* Otherwise slide on the branch of the sign of ``v~``: ``s + gam g(s) = |v~|`` for the speed
  ``s = |v+| > 0``, solved by Newton's method (started from the previous step's solution)
  safeguarded by bisection on the bracket ``[0, (|v~| - gam Fs) / (1 + gam lambda_b)]``; an
  iterate is accepted when the residual, or the quadratic error bound of the last Newton step
  (from the largest curvature of g), is at the rounding level of ``|v~|``. Iteration counts and
  any failure to converge are reported in the metrics.

The compensation w is a function of the *estimated* state; in continuous mode it is held
over the step at its value for the state predicted at the end of the step (free response plus
the previous step's held forces), the instant at which the friction force is taken, so that
plant friction and compensation change sign in the same step when the estimate is good.
(Taking w at the start of the step instead leaves, at every velocity reversal, an O(h) kick
in the observer error e = x - xh that the eq. (15) envelope of a fast design cannot absorb.)

The map ``v -> v + gam F(v)`` is strictly increasing, hence the new velocity unique, exactly
when ``1 + gam lambda_b > 0`` on both branches (lambda_b the branch's sector constant, eq. 5-7);
this is checked and an error names the largest admissible step. The scheme is exact for the
linear part, exact during sliding with Coulomb friction, and first order in h otherwise
(friction and compensation are held over a step); stick/slip switching needs no event
location, and sticking is exact: at rest the velocity is zero to the last bit, instead of
the spurious chattering of an explicit step.

Step control is by the fixed step ``dt`` (continuous mode) or the substeps ``ceil(Ts / dt)``
of the plant between two samples (sampled mode). The step convergence of a result can be
checked by halving ``dt``; the tests do so for the paper's Fig. 4 set-up.

Sampled-data mode
-----------------
With ``rate`` given, the controller and observer run at the sample times ``t_k = k / rate``:
the measurement ``y_k`` (true output plus optional Gaussian noise, then optionally quantised
to whole encoder counts, rounding to the nearest count) gives ``v_hat_k`` and ``u_k``, which is
held (zero-order hold) while the plant is integrated with the substeps above; the observer
(12) is advanced by its exact discretisation with ``y_k`` held, ``xh+ = exp(Ao Ts) xh +
int_0^Ts exp(Ao s) ds L y_k``, ``Ao = A + B N - L C``. No computation delay is modelled.
Quantisation: ``quantize`` counts per revolution of the measured coordinate times
``gear_ratio`` (motor revolutions per revolution of y; the paper's encoder has 2e4 counts per
*motor* revolution and does not give the transmission ratio, so the default ``gear_ratio=1``
treats the counts as per revolution of y, which is the coarsest reading). The quantum is
``2 pi / (quantize * gear_ratio)`` in units of y.

References
----------
Remark 2 and eq. (9)-(12), (15) of the paper; J.J. Moreau, "Unilateral contact and dry
friction in finite freedom dynamics" (1988) for the time-stepping idea.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from ._validate import as_finite, as_matrix, as_positive, as_vector
from .errors import InputError, PlantFileError, StructureError
from .friction import FrictionModel, StribeckBranch
from .plant import Plant

__all__ = [
    "DEFAULT_DT",
    "FIG4_X0",
    "FIG4_XHAT0",
    "NOMINAL_K",
    "NOMINAL_L",
    "NOMINAL_N",
    "BatchResult",
    "SimulationMetrics",
    "SimulationResult",
    "SimulationSetup",
    "envelope_caveat",
    "fig4",
    "perturbed_frictions",
    "simulate",
    "simulate_batch",
    "simulate_design",
]

#: Default integration step [s] (continuous mode; largest plant substep when sampled).
DEFAULT_DT = 1e-4
#: Nominal gains of Table II: k [1/s], L [1/s, 1/s^2], N [N m/rad, N m s/rad].
NOMINAL_K = (98.0,)
NOMINAL_L = (100.0, 80.0)
NOMINAL_N = (-8.0, -0.9)
#: Initial state and estimate of the Fig. 4 experiment [rad, rad/s].
FIG4_X0 = (-1.57, 0.0)
FIG4_XHAT0 = (-1.5, 0.0)

Backend = Literal["auto", "numba", "python"]
FrictionStep = Literal["implicit", "explicit"]


# -- results ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class SimulationMetrics:
    """Figures of merit of one closed-loop run (units of the arm: rad, rad/s, N m, s).

    Attributes
    ----------
    steady_state_error : float
        ``|y(T)|_inf``, distance of the true output from the set-point 0 at the end [rad].
    final_window_error : float
        ``max |y|_inf`` over the final window [rad].
    settling_time : float or None
        First sample time after which ``|y|_inf`` stays within ``band`` [s]; None if the
        output is outside the band at the end.
    band : float
        Settling band, ``settle_fraction * |y(0)|_inf`` [rad].
    at_rest : bool
        The plant is in the stick mode (v = 0) at the end.
    rest_time : float or None
        When at rest: time of the last slide-to-stick transition [s] (0 if it never moved).
    peak_torque, rms_torque : float
        ``max |u|`` and ``sqrt(mean u^2)`` of the applied input over [0, T] [N m].
    transitions, stick_events, slip_events : int
        Stick/slip transitions in total, slide-to-stick and stick-to-slide.
    limit_cycle : bool
        A persistent oscillation in the final window: at least 4 reversals of the sliding
        direction, a half peak-to-peak amplitude above ``oscillation_tol`` in the last half
        of the window, and no decay below half the amplitude of the first half.
    oscillation_amplitude : float
        Half peak-to-peak of y in the last half of the final window [rad].
    oscillation_period : float or None
        Mean period from the reversals of the sliding direction in the window [s].
    reversals_in_window, transitions_in_window : int
        Sliding-direction reversals and stick/slip transitions in the final window.
    window : float
        Length of the final window [s].
    envelope_ratio : float or None
        ``max_t |e(t)| / (alpha |e(0)| exp(-beta t) + atol)`` on the sample grid, e = x - xh
        (eq. 15), when alpha and beta were given; <= 1 means inside the envelope.
    envelope_ok : bool or None
        ``envelope_ratio <= 1``.
    envelope_time : float or None
        Time at which the ratio is largest [s].
    alpha, beta : float or None
        Envelope constants used (alpha [-], beta [1/s]).
    newton_max_iterations, newton_failures : int
        Most Newton iterations of one slide step; steps that missed the tolerance (0).
    steps : int
        Integration steps taken.
    diverged : bool
        The final state is not finite (unstable gains or a loop that blows up).
    """

    steady_state_error: float
    final_window_error: float
    settling_time: float | None
    band: float
    at_rest: bool
    rest_time: float | None
    peak_torque: float
    rms_torque: float
    transitions: int
    stick_events: int
    slip_events: int
    limit_cycle: bool
    oscillation_amplitude: float
    oscillation_period: float | None
    reversals_in_window: int
    transitions_in_window: int
    window: float
    envelope_ratio: float | None
    envelope_ok: bool | None
    envelope_time: float | None
    alpha: float | None
    beta: float | None
    newton_max_iterations: int
    newton_failures: int
    steps: int
    diverged: bool

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON dictionary (units as in the attribute list)."""
        return dict(self.__dict__)

    def summary(self) -> str:
        """A few human-readable lines."""
        if self.diverged:
            return "DIVERGED: the state is not finite at T (check that A + B N is Hurwitz)"
        lines = [
            f"steady-state error |y(T)|   {self.steady_state_error:.3e}",
            f"settling time ({self.band:.3g} band)  "
            + ("not settled" if self.settling_time is None else f"{self.settling_time:.4f} s"),
            "at rest                     "
            + (f"yes, since t = {self.rest_time:.4f} s" if self.at_rest else "no (sliding at T)"),
            f"peak / RMS torque           {self.peak_torque:.4f} / {self.rms_torque:.4f}",
            f"stick/slip transitions      {self.transitions} "
            f"({self.stick_events} stick, {self.slip_events} slip)",
            "limit cycle                 "
            + (
                f"YES, amplitude {self.oscillation_amplitude:.3e}"
                + ("" if self.oscillation_period is None else f", period {self.oscillation_period:.4g} s")
                if self.limit_cycle
                else f"no (amplitude {self.oscillation_amplitude:.3e} in the final window)"
            ),
        ]
        if self.envelope_ratio is not None:
            lines.append(
                f"observer envelope (eq. 15)  max |e|/bound = {self.envelope_ratio:.4f} "
                + ("inside" if self.envelope_ok else "VIOLATED")
                + f" (alpha {self.alpha:.4g}, beta {self.beta:.4g} 1/s)"
            )
        return "\n".join(lines)


@dataclass(frozen=True)
class SimulationSetup:
    """What was simulated (for reports and the JSON of ``frictobs simulate``).

    Attributes
    ----------
    plant : str
        Plant name.
    mode : {"continuous", "sampled"}
    T : float
        Simulated time [s] (a whole number of steps or samples).
    dt : float
        Integration step of the plant [s].
    rate : float or None
        Controller/observer sample rate [Hz] (sampled mode).
    substeps : int
        Plant steps per sample (1 in continuous mode).
    quantize : float or None
        Encoder counts per revolution (of the motor when ``gear_ratio != 1``).
    gear_ratio : float
        Motor revolutions per revolution of y [-].
    quantum : float
        Resolution of the measured output [rad] (0: none).
    noise : float
        Standard deviation of the measurement noise [rad].
    seed : int or None
        Seed of the noise generator.
    compensation : bool
        Eq. (11) applied.
    compensator_matches_plant : bool
        The compensator's friction model equals the plant's.
    friction_step : {"implicit", "explicit"}
    L, k, N, x0, xhat0 : lists
        Gains and initial conditions.
    backend : {"numba", "python"}
    """

    plant: str
    mode: str
    T: float
    dt: float
    rate: float | None
    substeps: int
    quantize: float | None
    gear_ratio: float
    quantum: float
    noise: float
    seed: int | None
    compensation: bool
    compensator_matches_plant: bool
    friction_step: str
    L: list
    k: list
    N: list
    x0: list
    xhat0: list
    backend: str

    def to_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """Time series and metrics of one closed-loop run.

    Arrays are sampled at the outer steps ``t_k`` (every ``record_every``-th one and the
    last). ``u``, ``friction`` and ``mode`` describe the step that starts at ``t_k``.

    Attributes
    ----------
    t : (K,) array
        Time [s].
    x, xhat : (K, n) arrays
        Plant state and observer estimate (arm: [rad, rad/s]).
    y : (K, m) array
        True output C x [rad].
    u : (K,) array
        Applied input (eq. 10) [N m].
    friction : (K,) array
        Plant friction force, the selection of F(v) the solution uses (mean over the
        substeps of a sample) [N m].
    v_hat : (K,) array
        Argument of the compensation, E xh + k (y_meas - C xh) (eq. 10) [rad/s], as used for
        the step (continuous mode: at the predicted end of the step).
    mode : (K,) int8 array
        0 stick, +1 / -1 sliding with positive / negative velocity (last substep).
    metrics : SimulationMetrics
    setup : SimulationSetup
    E : (n,) array
        Velocity row of the plant (for :attr:`velocity`).
    C : (m, n) array
        Output matrix of the plant (for :attr:`y_hat`).
    """

    t: np.ndarray
    x: np.ndarray
    xhat: np.ndarray
    y: np.ndarray
    u: np.ndarray
    friction: np.ndarray
    v_hat: np.ndarray
    mode: np.ndarray
    metrics: SimulationMetrics
    setup: SimulationSetup
    E: np.ndarray = field(repr=False)
    C: np.ndarray = field(repr=False)

    @property
    def e(self) -> np.ndarray:
        """Observer error x - xh (eq. 13)."""
        return self.x - self.xhat

    @property
    def y_hat(self) -> np.ndarray:
        """Estimated output C xh [rad]."""
        return self.xhat @ self.C.T

    @property
    def velocity(self) -> np.ndarray:
        """Plant velocity E x [rad/s]."""
        return self.x @ self.E

    @property
    def velocity_hat(self) -> np.ndarray:
        """Estimated velocity E xh [rad/s]."""
        return self.xhat @ self.E

    def to_dict(self, *, series: bool = False) -> dict[str, Any]:
        """``{"setup": ..., "metrics": ...}``, with the time series as lists if ``series``."""
        out: dict[str, Any] = {"setup": self.setup.to_dict(), "metrics": self.metrics.to_dict()}
        if series:
            out["series"] = {
                "t": self.t.tolist(), "x": self.x.tolist(), "xhat": self.xhat.tolist(),
                "u": self.u.tolist(), "friction": self.friction.tolist(),
                "v_hat": self.v_hat.tolist(), "mode": self.mode.tolist(),
            }  # fmt: skip
        return out

    def csv_text(self) -> str:
        """The time series as CSV: t, x1.., xhat1.., y1.., u, friction, v_hat, mode."""
        n, m = self.x.shape[1], self.y.shape[1]
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(
            ["t"] + [f"x{i + 1}" for i in range(n)] + [f"xhat{i + 1}" for i in range(n)]
            + [f"y{i + 1}" for i in range(m)] + ["u", "friction", "v_hat", "mode"]
        )  # fmt: skip
        for i in range(self.t.size):
            w.writerow(
                [repr(float(self.t[i]))] + [repr(float(v)) for v in self.x[i]]
                + [repr(float(v)) for v in self.xhat[i]] + [repr(float(v)) for v in self.y[i]]
                + [repr(float(self.u[i])), repr(float(self.friction[i])), repr(float(self.v_hat[i])),
                   str(int(self.mode[i]))]
            )  # fmt: skip
        return buf.getvalue()

    def write_csv(self, path: str | Path) -> None:
        """Write :meth:`csv_text` to ``path``."""
        try:
            Path(path).write_text(self.csv_text(), encoding="utf-8")
        except OSError as exc:
            raise InputError(f"cannot write CSV file {str(path)!r}: {exc.strerror}") from None


@dataclass(frozen=True, eq=False)
class BatchResult:
    """Metrics of many runs that differ in the plant's friction (:func:`simulate_batch`).

    Attributes
    ----------
    frictions : tuple of FrictionModel
        Plant friction of each member.
    x_final, xhat_final : (B, n) arrays
        State and estimate at T.
    metrics : tuple of SimulationMetrics
        One per member.
    setup : SimulationSetup
        Common set-up (``plant`` names the nominal plant).
    """

    frictions: tuple[FrictionModel, ...]
    x_final: np.ndarray
    xhat_final: np.ndarray
    metrics: tuple[SimulationMetrics, ...]
    setup: SimulationSetup

    def __len__(self) -> int:
        return len(self.metrics)

    @property
    def steady_state_error(self) -> np.ndarray:
        """``|y(T)|_inf`` of every member [rad]."""
        return np.array([m.steady_state_error for m in self.metrics])

    @property
    def limit_cycle(self) -> np.ndarray:
        """Limit-cycle flag of every member."""
        return np.array([m.limit_cycle for m in self.metrics])

    def to_dict(self) -> dict[str, Any]:
        """Summary over members plus the per-member steady-state errors."""
        ess = self.steady_state_error
        return {
            "setup": self.setup.to_dict(),
            "members": len(self),
            "steady_state_error_max": float(ess.max()),
            "steady_state_error_median": float(np.median(ess)),
            "limit_cycles": int(self.limit_cycle.sum()),
            "steady_state_error": ess.tolist(),
        }


# -- preparation --------------------------------------------------------------------------
def _zoh(A: np.ndarray, B: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """exp(A h) and int_0^h exp(A s) ds B, from one exponential of the augmented matrix."""
    from scipy.linalg import expm

    n, p = A.shape[0], B.shape[1]
    aug = np.zeros((n + p, n + p))
    aug[:n, :n] = A * h
    aug[:n, n:] = B * h
    ex = expm(aug)
    return ex[:n, :n].copy(), ex[:n, n:].copy()


def _euler(A: np.ndarray, B: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Forward Euler: I + A h and B h (only for ``friction_step="explicit"``)."""
    return np.eye(A.shape[0]) + A * h, B * h


def _rows(model: FrictionModel) -> np.ndarray:
    """Friction rows [Fs, Fc, vs, delta, Fv, form] for the positive and negative branch."""

    def row(b: StribeckBranch) -> list[float]:
        return [b.Fs, b.Fc, b.vs, b.delta, b.Fv, 0.0 if b.form == "exp" else 1.0]

    return np.array([row(model.positive), row(model.negative)], dtype=float)


def _curvature(b: StribeckBranch) -> float:
    """max over s >= 0 of |g''(s)| of a branch [N m s^2/rad^2] (inf if unbounded at s = 0)."""
    if b.is_coulomb:
        return 0.0
    d = b.delta
    if d == 1.0:
        peak = 1.0 if b.form == "exp" else 2.0  # e^-u and 2 / (1 + u)^3 at u = 0
    elif d < 2.0:
        return math.inf  # u^(delta - 2) at u = 0
    else:
        u = np.linspace(0.0, 20.0, 40001)
        w, w1, w2 = u**d, d * u ** (d - 1.0), d * (d - 1.0) * u ** (d - 2.0)
        if b.form == "exp":
            s2 = np.exp(-w) * (w1 * w1 - w2)
        else:
            s2 = -w2 / (1.0 + w) ** 2 + 2.0 * w1 * w1 / (1.0 + w) ** 3
        peak = 1.5 * float(np.abs(s2).max())  # grid safety factor
    return (b.Fs - b.Fc) / b.vs**2 * peak


def _uniqueness(model: FrictionModel, gam: float, EB: float, what: str) -> np.ndarray:
    """Per branch: 1 + gam lambda_b (an error if <= 0) and the Newton acceptance constant."""
    out = np.empty((2, 2))
    for i, (side, b) in enumerate((("positive", model.positive), ("negative", model.negative))):
        lam = b.sector_constant()
        c = 1.0 + gam * lam
        if c <= 0.0:
            hmax = 1.0 / (EB * -lam)
            raise InputError(
                f"the step is too large for the implicit friction step of {what}: "
                f"1 + gam lambda = {c:.4g} <= 0 on the {side} branch (lambda = {lam:.4g}, "
                f"gam = {gam:.4g} ~ h E B), so the new velocity is not unique; use a plant step "
                f"below about {hmax:.3g} s (dt, or more substeps per sample)"
            )
        kb = gam * _curvature(b) / (2.0 * c)
        out[i, 0] = c
        out[i, 1] = math.inf if kb == 0.0 else 2.2e-16 / (4.0 * kb)
    return out


def _resolve_backend(backend: str) -> str:
    from ._simkernel import HAVE_NUMBA

    if backend not in ("auto", "numba", "python"):
        raise InputError(f"backend must be 'auto', 'numba' or 'python', received {backend!r}")
    if backend == "numba" and not HAVE_NUMBA:
        raise InputError("backend='numba' needs the numba package; install it or use backend='python'")
    if backend == "auto":
        return "numba" if HAVE_NUMBA else "python"
    return backend


@dataclass(frozen=True, eq=False)
class _Prepared:
    """Everything the kernel needs, built and checked once."""

    setup: SimulationSetup
    args_head: tuple  # K .. kv
    fr: np.ndarray
    crow: np.ndarray
    fc: np.ndarray
    comp_on: bool
    explicit: bool
    q: float
    noise: np.ndarray | None
    z0: np.ndarray
    window: float
    t_window: float
    t_half: float
    band: float
    env_on: bool
    alpha: float | None
    beta: float | None
    alpha_e0: float
    env_atol: float
    settle_fraction: float
    oscillation_tol: float
    K: int
    Ts: float
    gam: float
    EB: float
    C: np.ndarray
    n: int
    m: int


def _prepare(
    plant: Plant,
    *,
    L: Any,
    k: Any,
    N: Any,
    x0: Any,
    xhat0: Any,
    T: float,
    dt: float | None,
    rate: float | None,
    quantize: float | None,
    gear_ratio: float,
    noise: float,
    seed: int | None,
    compensation: bool,
    compensator: FrictionModel | None,
    friction_step: str,
    alpha: float | None,
    beta: float | None,
    window: float | None,
    settle_fraction: float,
    oscillation_tol: float,
    envelope_floor: float,
    backend: str,
) -> _Prepared:
    if not isinstance(plant, Plant):
        raise InputError(f"plant must be a frictobs Plant, received {type(plant).__name__}")
    if plant.friction is None:
        raise PlantFileError(
            f"plant {plant.name!r} has no friction model; simulation needs one (a [friction] table)"
        )
    if compensator is None:
        compensator = plant.friction
    if not isinstance(compensator, FrictionModel):
        raise InputError(f"compensator must be a FrictionModel or None, received {compensator!r}")
    n, m = plant.n, plant.m
    A, B, C, E = plant.A, plant.B, plant.C, plant.E
    L = as_matrix("L", L, (n, m))
    kv = as_vector("k", k, m)
    Nm = as_matrix("N", N, (1, n))
    x0 = np.zeros(n) if x0 is None else as_vector("x0", x0, n)
    xhat0 = np.zeros(n) if xhat0 is None else as_vector("xhat0", xhat0, n)
    T = as_positive("T", T)
    dt = DEFAULT_DT if dt is None else as_positive("dt", dt)
    noise = as_positive("noise", noise, allow_zero=True)
    gear_ratio = as_positive("gear_ratio", gear_ratio)
    settle_fraction = as_positive("settle_fraction", settle_fraction, allow_zero=True)
    oscillation_tol = as_positive("oscillation_tol", oscillation_tol, allow_zero=True)
    envelope_floor = as_positive("envelope_floor", envelope_floor, allow_zero=True)
    if friction_step not in ("implicit", "explicit"):
        raise InputError(f"friction_step must be 'implicit' or 'explicit', received {friction_step!r}")
    if seed is not None and not isinstance(seed, (int, np.integer)):
        raise InputError(f"seed must be an integer or None, received {seed!r}")
    backend = _resolve_backend(backend)
    EB = float((E @ B).item())
    if EB <= 0:
        raise StructureError(
            f"E B = {EB:.4g}: the friction must act on the velocity it depends on (E B > 0) "
            "for the plant to stick; check B and E"
        )
    q = 0.0
    if quantize is not None:
        quantize = as_positive("quantize", quantize)
        q = 2.0 * math.pi / (quantize * gear_ratio)
    if rate is None:
        if quantize is not None or noise > 0:
            raise InputError(
                "quantize and noise describe the sampled measurement; give a sample rate "
                "(rate=..., --rate HZ) to use them"
            )
        mode = "continuous"
        Ts = h = dt
        sub = 1
        Az = np.block([[A, B @ Nm], [L @ C, A + B @ Nm - L @ C]])
        Bz = np.vstack([B, np.zeros((n, 1))])
        Phi, Gam = _euler(Az, Bz, h) if friction_step == "explicit" else _zoh(Az, Bz, h)
        Ez = np.concatenate([E.ravel(), np.zeros(n)])
        Phio = np.zeros((n, n))
        Gamo = np.zeros((n, m))
    else:
        rate = as_positive("rate", rate)
        mode = "sampled"
        Ts = 1.0 / rate
        sub = max(1, math.ceil(Ts / dt - 1e-9))
        h = Ts / sub
        disc = _euler if friction_step == "explicit" else _zoh
        Phi, Gam = disc(A, B, h)
        Ez = E.ravel().copy()
        Phio, Gamo = disc(A + B @ Nm - L @ C, L, Ts)
    # stuck dynamics: E x' = 0 with the friction absorbing u, x' = (I - B E / (E B)) A x
    As = (np.eye(n) - B @ E / EB) @ A
    Ast = As if mode == "sampled" else np.block([[As, np.zeros((n, n))], [L @ C, A + B @ Nm - L @ C]])
    if friction_step == "explicit":
        Phis = np.eye(Ast.shape[0]) + Ast * h
    else:
        from scipy.linalg import expm

        Phis = expm(Ast * h)
    Gam = Gam.ravel()
    K = max(1, round(T / Ts))
    T_eff = K * Ts
    gam = float(Ez @ Gam)
    if gam <= 0:
        raise InputError(f"gam = E_z Gam = {gam:.4g} <= 0 for step {h:.3g} s; use a smaller dt")
    explicit = friction_step == "explicit"
    crow = _uniqueness(plant.friction, gam, EB, "the plant friction") if not explicit else np.ones((2, 2))
    if window is None:
        window = T_eff / 5.0
    window = as_positive("window", window)
    if window > T_eff:
        raise InputError(f"window must not exceed T = {T_eff:g} s, received {window:g}")
    t_window = T_eff - window
    y0 = np.abs(C @ x0).max()
    band = settle_fraction * float(y0)
    env_on = alpha is not None or beta is not None
    alpha_e0 = 0.0
    env_atol = 0.0
    if env_on:
        if alpha is None or beta is None:
            raise InputError("the envelope check (eq. 15) needs both alpha and beta")
        alpha = as_positive("alpha", alpha)
        beta = as_finite("beta", beta)
        e0 = float(np.linalg.norm(x0 - xhat0))
        scale = max(e0, float(np.abs(x0).max()), float(np.abs(xhat0).max()), 1e-300)
        alpha_e0 = alpha * e0
        env_atol = envelope_floor * scale
        if alpha_e0 + env_atol <= 0.0:
            env_atol = 1e-300
    noise_arr = None
    if noise > 0:
        noise_arr = noise * np.random.default_rng(seed).standard_normal((K + 1, m))
    setup = SimulationSetup(
        plant=plant.name, mode=mode, T=T_eff, dt=h, rate=rate, substeps=sub, quantize=quantize,
        gear_ratio=gear_ratio, quantum=q, noise=noise, seed=seed, compensation=bool(compensation),
        compensator_matches_plant=compensator == plant.friction, friction_step=friction_step,
        L=L.tolist(), k=kv.tolist(), N=Nm.ravel().tolist(), x0=x0.tolist(), xhat0=xhat0.tolist(),
        backend=backend,
    )  # fmt: skip
    head = (
        K, sub, h, Ts, np.ascontiguousarray(Phi), np.ascontiguousarray(Gam), np.ascontiguousarray(Ez),
        gam, np.ascontiguousarray(Phis), mode == "sampled", np.ascontiguousarray(Phio),
        np.ascontiguousarray(Gamo), (0,) * n, (0,) * m, (0,) * Phi.shape[0],
        np.ascontiguousarray(C), np.ascontiguousarray(E.ravel()), np.ascontiguousarray(Nm.ravel()),
        np.ascontiguousarray(kv),
    )  # fmt: skip
    return _Prepared(
        setup=setup, args_head=head, fr=_rows(plant.friction), crow=crow, fc=_rows(compensator),
        comp_on=bool(compensation), explicit=explicit, q=q, noise=noise_arr,
        z0=np.concatenate([x0, xhat0]), window=window, t_window=t_window,
        t_half=T_eff - 0.5 * window, band=band, env_on=env_on, alpha=alpha, beta=beta,
        alpha_e0=alpha_e0, env_atol=env_atol, settle_fraction=settle_fraction,
        oscillation_tol=oscillation_tol, K=K, Ts=Ts, gam=gam, EB=EB, C=C, n=n, m=m,
    )  # fmt: skip


def _fresh_stats() -> np.ndarray:
    from ._simkernel import NSTAT, STAT

    stats = np.zeros(NSTAT)
    for key in ("t_last_stick", "t_last_out", "w_t_first_rev", "w_t_last_rev"):
        stats[STAT[key]] = -1.0
    return stats


def _fresh_wmm(m: int) -> np.ndarray:
    wmm = np.empty((4, m))
    wmm[0::2] = np.inf
    wmm[1::2] = -np.inf
    return wmm


def _metrics(p: _Prepared, stats: np.ndarray, wmm: np.ndarray, z_final: np.ndarray) -> SimulationMetrics:
    from ._simkernel import STAT

    s = {key: float(stats[i]) for key, i in STAT.items()}
    T = p.K * p.Ts
    y_end = p.C @ z_final[: p.n]
    ess = float(np.abs(y_end).max())
    win = np.where(np.isfinite(wmm), wmm, np.nan)

    def half_amp(lo: np.ndarray, hi: np.ndarray) -> float:
        d = hi - lo
        return 0.0 if np.all(np.isnan(d)) else float(np.nanmax(d) / 2.0)

    amp1 = half_amp(win[0], win[1])
    amp2 = half_amp(win[2], win[3])
    peaks = np.abs(win).ravel()
    final_window_error = float(np.nanmax(peaks)) if np.any(np.isfinite(peaks)) else ess
    rev = int(s["w_reversals"])
    limit_cycle = rev >= 4 and amp2 > p.oscillation_tol and amp2 >= 0.5 * amp1
    period = None
    if rev >= 2:
        period = 2.0 * (s["w_t_last_rev"] - s["w_t_first_rev"]) / (rev - 1)
    t_out = s["t_last_out"]
    if t_out < 0:
        settling = 0.0
    elif t_out >= T - 0.5 * p.Ts:
        settling = None
    else:
        settling = t_out + p.Ts
    at_rest = int(s["final_mode"]) == 0
    rest_time = (max(s["t_last_stick"], 0.0)) if at_rest else None
    env_ratio = s["env_ratio"] if p.env_on else None
    return SimulationMetrics(
        steady_state_error=ess, final_window_error=final_window_error, settling_time=settling,
        band=p.band, at_rest=at_rest, rest_time=rest_time, peak_torque=s["peak_u"],
        rms_torque=math.sqrt(s["sum_u2"] / T), transitions=int(s["stick_events"] + s["slip_events"]),
        stick_events=int(s["stick_events"]), slip_events=int(s["slip_events"]),
        limit_cycle=bool(limit_cycle), oscillation_amplitude=amp2, oscillation_period=period,
        reversals_in_window=rev, transitions_in_window=int(s["w_transitions"]), window=p.window,
        envelope_ratio=env_ratio, envelope_ok=None if env_ratio is None else bool(env_ratio <= 1.0),
        envelope_time=s["env_t"] if p.env_on else None, alpha=p.alpha, beta=p.beta,
        newton_max_iterations=int(s["newton_max_it"]), newton_failures=int(s["newton_fails"]),
        steps=int(s["steps"]), diverged=not bool(np.all(np.isfinite(z_final))),
    )  # fmt: skip


# -- public API -----------------------------------------------------------------------------
def simulate(
    plant: Plant,
    *,
    L: Any,
    k: Any,
    N: Any,
    x0: Any = None,
    xhat0: Any = None,
    T: float = 10.0,
    dt: float | None = None,
    rate: float | None = None,
    quantize: float | None = None,
    gear_ratio: float = 1.0,
    noise: float = 0.0,
    seed: int | None = 0,
    compensation: bool = True,
    compensator: FrictionModel | None = None,
    friction_step: FrictionStep = "implicit",
    alpha: float | None = None,
    beta: float | None = None,
    window: float | None = None,
    settle_fraction: float = 0.02,
    oscillation_tol: float = 1e-6,
    envelope_floor: float = 1e-9,
    record_every: int = 1,
    backend: Backend = "auto",
) -> SimulationResult:
    """Simulate the closed loop of eq. (9)-(12) with set-valued friction.

    Parameters
    ----------
    plant : Plant
        Plant of eq. (9) with its friction model (the friction that acts).
    L : (n, m) array_like
        Observer gain of eq. (12).
    k : (m,) array_like
        Weighting in the compensator's velocity, eq. (10).
    N : (1, n) array_like
        State-feedback gain, eq. (10).
    x0, xhat0 : (n,) array_like, optional
        Initial state and estimate (default: the origin). Fig. 4: :data:`FIG4_X0`,
        :data:`FIG4_XHAT0`.
    T : float
        Simulated time [s], rounded to a whole number of steps (samples).
    dt : float, optional
        Plant integration step [s] (default :data:`DEFAULT_DT`); in sampled mode the largest
        substep, the sample period is divided into ``ceil(1 / (rate dt))`` equal substeps.
    rate : float, optional
        Sample rate of controller and observer [Hz] (sampled-data mode, zero-order hold);
        None: continuous-time controller and observer.
    quantize : float, optional
        Encoder counts per revolution (sampled mode); the quantum is
        ``2 pi / (quantize * gear_ratio)`` [rad].
    gear_ratio : float
        Revolutions of the encoder shaft per revolution of y (default 1: counts per
        revolution of y).
    noise : float
        Standard deviation of Gaussian measurement noise [rad] (sampled mode).
    seed : int or None
        Seed of the noise (default 0: reproducible).
    compensation : bool
        Apply the compensation term of eq. (11); False gives ``u = N xh`` with the same observer.
    compensator : FrictionModel, optional
        Friction model of the compensator (default: the plant's).
    friction_step : {"implicit", "explicit"}
        ``"implicit"`` (default) is the set-valued time-stepping above. ``"explicit"`` is the
        forward Euler method on the whole loop with the friction at the old velocity and
        sign(0) = 0 (no matrix exponential); it cannot stick and exists only to show the
        spurious oscillation such a step produces.
    alpha, beta : float, optional
        Constants of eq. (15) (alpha [-], beta [1/s]); when given, |e(t)| is checked against
        ``alpha |e(0)| exp(-beta t)`` at every sample. Theorem 1 guarantees the envelope for
        the continuous-time loop with the compensator's model equal to the plant's; with
        sampling, quantisation, noise or a different compensator the check is informative.
    window : float, optional
        Final window for the limit-cycle test and ``final_window_error`` [s]; default T/5.
    settle_fraction : float
        Settling band as a fraction of |y(0)|_inf (default 2 %).
    oscillation_tol : float
        Amplitude below which an oscillation is not reported as a limit cycle [rad].
    envelope_floor : float
        Absolute slack of the envelope check relative to max(|e(0)|, |x0|, |xh0|): below it
        the check is not informative (rounding) [-].
    record_every : int
        Record every ``record_every``-th sample (metrics always use every step).
    backend : {"auto", "numba", "python"}
        Compiled kernel or its pure-Python twin (same algorithm); "auto" prefers numba.

    Returns
    -------
    SimulationResult

    Raises
    ------
    InputError
        Bad shapes, non-finite or out-of-range options, or a step too large for the
        implicit friction step to be unique.
    """
    p = _prepare(
        plant, L=L, k=k, N=N, x0=x0, xhat0=xhat0, T=T, dt=dt, rate=rate, quantize=quantize,
        gear_ratio=gear_ratio, noise=noise, seed=seed, compensation=compensation,
        compensator=compensator, friction_step=friction_step, alpha=alpha, beta=beta, window=window,
        settle_fraction=settle_fraction, oscillation_tol=oscillation_tol,
        envelope_floor=envelope_floor, backend=backend,
    )  # fmt: skip
    if not isinstance(record_every, (int, np.integer)) or record_every < 1:
        raise InputError(f"record_every must be a positive integer, received {record_every!r}")
    from ._simkernel import get_run

    K, n, m = p.K, p.n, p.m
    stride = int(record_every)
    nrec = K // stride + 1 + (1 if K % stride else 0)
    rec_t = np.empty(nrec)
    rec_z = np.empty((nrec, 2 * n))
    rec_u = np.empty(nrec)
    rec_f = np.empty(nrec)
    rec_vh = np.empty(nrec)
    rec_mode = np.empty(nrec, dtype=np.int8)
    stats = _fresh_stats()
    wmm = _fresh_wmm(m)
    z = p.z0.copy()
    has_noise = p.noise is not None
    noise_arr = p.noise if has_noise else np.zeros((1, m))
    run = get_run(p.setup.backend)
    run(
        *p.args_head, p.fr, p.crow, p.comp_on, p.fc, p.explicit, p.q, noise_arr, has_noise, z,
        stride, rec_t, rec_z, rec_u, rec_f, rec_vh, rec_mode, True, p.t_window, p.t_half, p.band,
        p.env_on, p.alpha_e0, 0.0 if p.beta is None else p.beta, p.env_atol, stats, wmm,
    )  # fmt: skip
    x, xhat = rec_z[:, :n], rec_z[:, n:]
    return SimulationResult(
        t=rec_t, x=x, xhat=xhat, y=x @ p.C.T, u=rec_u, friction=rec_f, v_hat=rec_vh, mode=rec_mode,
        metrics=_metrics(p, stats, wmm, z), setup=p.setup, E=plant.E.ravel().copy(), C=p.C.copy(),
    )  # fmt: skip


def envelope_caveat(
    *,
    plant: Plant,
    compensator: FrictionModel | None,
    compensation: bool = True,
    rate: float | None = None,
    quantize: float | None = None,
    noise: float = 0.0,
) -> str:
    """Why the eq. (15) envelope does not apply to a simulation ("" when it does).

    Theorem 1 bounds the observer error for the continuous loop with exact position and the
    plant's own friction model in the compensator; sampling, quantisation, noise, a different
    compensator model or no compensation at all leave its assumptions.
    """
    reasons = []
    if rate is not None:
        reasons.append("sampled-data control")
    if quantize:
        reasons.append("quantised position")
    if noise:
        reasons.append("measurement noise")
    if not compensation:
        reasons.append("no compensation")
    if compensator is not None and compensator != plant.friction:
        reasons.append("the compensator's friction model differs from the plant's")
    return ", ".join(reasons)


def simulate_design(
    design: Any, *, plant: Plant | None = None, envelope: bool = True, **kwargs: Any
) -> SimulationResult:
    """Simulate a :class:`frictobs.design.Design` (the gains of ``frictobs synthesize``).

    The design's L, k and N are used, its plant's friction is the compensator's model, and
    (with ``envelope=True``) its certificate's alpha and beta are checked along the
    trajectory (eq. 15), when the envelope applies (see :func:`envelope_caveat`). ``plant``
    replaces the simulated plant (same n and m), for example
    one with perturbed friction; other keywords go to :func:`simulate` (``N`` overrides or
    supplies the feedback gain).
    """
    from .design import Design

    if not isinstance(design, Design):
        raise InputError(f"design must be a frictobs Design, received {type(design).__name__}")
    sim_plant = design.plant if plant is None else plant
    if not isinstance(sim_plant, Plant):
        raise InputError(f"plant must be a frictobs Plant, received {type(sim_plant).__name__}")
    if (sim_plant.n, sim_plant.m) != (design.plant.n, design.plant.m):
        raise InputError(
            f"the plant has n = {sim_plant.n}, m = {sim_plant.m} but the design is for "
            f"n = {design.plant.n}, m = {design.plant.m}"
        )
    N = kwargs.pop("N", None)
    if N is None:
        N = design.N
    if N is None:
        raise InputError("the design has no feedback gain N; give N=... (A + B N Hurwitz, Theorem 2)")
    kwargs.setdefault("compensator", design.plant.friction)
    caveat = envelope_caveat(
        plant=sim_plant, compensator=kwargs["compensator"], compensation=kwargs.get("compensation", True),
        rate=kwargs.get("rate"), quantize=kwargs.get("quantize"), noise=kwargs.get("noise", 0.0),
    )  # fmt: skip
    if envelope and not caveat:
        kwargs.setdefault("alpha", design.alpha)
        kwargs.setdefault("beta", design.beta)
    return simulate(sim_plant, L=design.L, k=design.k, N=N, **kwargs)


def fig4(*, compensation: bool = True, plant: Plant | None = None, **kwargs: Any) -> SimulationResult:
    """The paper's Fig. 4 set-up: the arm (eq. 27), Table II nominal gains, x0, xh0, T = 10 s.

    Keywords go to :func:`simulate` and override the defaults.
    """
    from .plant import rotating_arm

    opts: dict[str, Any] = {
        "L": NOMINAL_L, "k": NOMINAL_K, "N": NOMINAL_N, "x0": FIG4_X0, "xhat0": FIG4_XHAT0, "T": 10.0,
    }  # fmt: skip
    opts.update(kwargs)
    return simulate(rotating_arm() if plant is None else plant, compensation=compensation, **opts)


def perturbed_frictions(
    model: FrictionModel, count: int, *, spread: float = 0.1, seed: int = 0
) -> tuple[FrictionModel, ...]:
    """``count`` friction models with Fs, Fc and vs of each branch scaled by 1 + U(-spread, spread).

    Fc is capped at the perturbed Fs (a Stribeck curve needs Fs >= Fc); delta, Fv and the form
    are kept. Seeded: the same arguments give the same models.
    """
    if not isinstance(model, FrictionModel):
        raise InputError(f"model must be a FrictionModel, received {model!r}")
    if not isinstance(count, (int, np.integer)) or count < 1:
        raise InputError(f"count must be a positive integer, received {count!r}")
    spread = as_positive("spread", spread, allow_zero=True)
    if spread >= 1:
        raise InputError(f"spread must be below 1 (a relative perturbation), received {spread}")
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(int(count)):
        fac = 1.0 + spread * rng.uniform(-1.0, 1.0, size=(2, 3))
        branches = []
        for b, f in zip((model.positive, model.negative), fac, strict=True):
            Fs = b.Fs * f[0]
            branches.append(
                StribeckBranch(
                    Fs=Fs, Fc=min(b.Fc * f[1], Fs), vs=b.vs * f[2], delta=b.delta, Fv=b.Fv, form=b.form
                )
            )
        out.append(FrictionModel(branches[0], branches[1]))
    return tuple(out)


def simulate_batch(
    plant: Plant,
    frictions: Sequence[FrictionModel],
    *,
    L: Any,
    k: Any,
    N: Any,
    x0: Any = None,
    xhat0: Any = None,
    T: float = 10.0,
    dt: float | None = None,
    rate: float | None = None,
    quantize: float | None = None,
    gear_ratio: float = 1.0,
    compensation: bool = True,
    compensator: FrictionModel | None = None,
    friction_step: FrictionStep = "implicit",
    alpha: float | None = None,
    beta: float | None = None,
    window: float | None = None,
    settle_fraction: float = 0.02,
    oscillation_tol: float = 1e-6,
    envelope_floor: float = 1e-9,
    threads: int | None = None,
    backend: Backend = "auto",
) -> BatchResult:
    """Many runs of :func:`simulate` that differ only in the plant's friction, in parallel.

    Each member uses ``frictions[i]`` as the plant friction and the common compensator
    (default: ``plant.friction``, i.e. the nominal model: a robustness study of over- and
    under-compensation). No time series are kept. With numba the members run in parallel
    threads (``threads`` of them, default all cores); measurement noise is not offered here
    (loop over :func:`simulate` with different seeds).

    Returns
    -------
    BatchResult
    """
    frictions = tuple(frictions)
    if not frictions:
        raise InputError("frictions is empty; give at least one FrictionModel")
    for i, f in enumerate(frictions):
        if not isinstance(f, FrictionModel):
            raise InputError(f"frictions[{i}] must be a FrictionModel, received {f!r}")
    p = _prepare(
        plant, L=L, k=k, N=N, x0=x0, xhat0=xhat0, T=T, dt=dt, rate=rate, quantize=quantize,
        gear_ratio=gear_ratio, noise=0.0, seed=None, compensation=compensation,
        compensator=compensator, friction_step=friction_step, alpha=alpha, beta=beta, window=window,
        settle_fraction=settle_fraction, oscillation_tol=oscillation_tol,
        envelope_floor=envelope_floor, backend=backend,
    )  # fmt: skip
    nb, n, m = len(frictions), p.n, p.m
    frs = np.ascontiguousarray(np.stack([_rows(f) for f in frictions]))
    if p.explicit:
        crows = np.ones((nb, 2, 2))
    else:
        crows = np.stack([_uniqueness(f, p.gam, p.EB, f"member {i}") for i, f in enumerate(frictions)])
    stats = np.stack([_fresh_stats() for _ in range(nb)])
    wmm = np.stack([_fresh_wmm(m) for _ in range(nb)])
    zf = np.empty((nb, 2 * n))
    from ._simkernel import get_batch

    batch = get_batch(p.setup.backend)
    args = (
        *p.args_head, frs, crows, p.comp_on, p.fc, p.explicit, p.q, p.z0, p.t_window, p.t_half,
        p.band, p.env_on, p.alpha_e0, 0.0 if p.beta is None else p.beta, p.env_atol, zf, stats, wmm,
    )  # fmt: skip
    if threads is not None and p.setup.backend == "numba":
        import numba

        if not isinstance(threads, (int, np.integer)) or not 1 <= threads <= numba.config.NUMBA_NUM_THREADS:
            raise InputError(
                f"threads must be an integer in 1..{numba.config.NUMBA_NUM_THREADS}, received {threads!r}"
            )
        before = numba.get_num_threads()
        numba.set_num_threads(int(threads))
        try:
            batch(*args)
        finally:
            numba.set_num_threads(before)
    else:
        batch(*args)
    metrics = tuple(_metrics(p, stats[i], wmm[i], zf[i]) for i in range(nb))
    return BatchResult(
        frictions=frictions, x_final=zf[:, :n].copy(), xhat_final=zf[:, n:].copy(), metrics=metrics,
        setup=p.setup,
    )  # fmt: skip
