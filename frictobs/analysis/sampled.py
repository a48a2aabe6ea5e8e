"""The design at a sample rate: the loop as a sampled controller implements it, and its check.

The certificate of Theorem 1 is for a continuous-time observer. A controller running at
``rate`` [Hz] measures y_k, holds u_k = N xh_k + F(z_k), z_k = E xh_k + k (y_k - C xh_k), over
the period Ts = 1 / rate, and updates the observer of eq. (12) discretised with zero-order hold
(y held): xh_{k+1} = Phi_o xh_k + Gam_o y_k with (Phi_o, Gam_o) the ZOH of
(A + B N - L C, L), exactly as the simulator's ``--rate`` mode does. With the friction replaced
by its sector slope, F(v) = lambda v (the loop transformation of Theorem 1 with the friction
increment set to zero), the loop is linear in xi = [x; xh]:

    x_{k+1}  = Phi_l x_k + Gam_l (N xh_k + lambda z_k),   (Phi_l, Gam_l) = ZOH(A - lambda B E, B)
    xh_{k+1} = Phi_o xh_k + Gam_o (C x_k + w_k)

(w_k: measurement noise), with the zero-order hold and the observer of :mod:`frictobs.controller`
(the simulator's and the exported controller's own). As Ts -> 0 its eigenvalues tend to exp(Ts eig M) and
exp(Ts eig(A + B N)): the matrices of Theorems 1 and 2.

:func:`sampled_check` separates what is proven from what is simulated:

* **proven** (eigenvalues): the spectral radius of this linear loop with the friction at its
  steepest slope lambda, and at its high-speed slope (the model's viscous Fv; 0, the
  friction-free loop, without a model). The second at or above 1 is the verdict **unstable**:
  where the friction is its linear part plus a bounded term, the loop grows. The first at or
  above 1 means the loop cannot settle where the friction's slope is lambda (the Stribeck
  region): it is not a divergence, the runs may hunt in a bounded limit cycle.
* **simulated** (:class:`SampledRuns`): the simulator at the rate with the plant's own friction,
  the encoder when given, from three starts; the verdict is then **diverges**, **hunts**
  (bounded: it passes, with a warning giving the amplitude and the torque reversals per
  second) or **ok** (they settle). Without a friction model, or at a rate too high to simulate,
  the linear loops decide: **ok** when both are stable, **undecided** when the loop at lambda
  grows.

When the verdict does not pass, ``passes_at`` is the lowest rate found at which the whole check
passes (tested there, not a proven threshold).

The decay rate of the sampled loop can lie well below the continuous one even at small
|poles| Ts: when the poles of M and of A + B N are close, the loop's eigenvalues are sensitive
to the perturbation that sampling is (the arm's default design keeps 60 % of its rate at 5 kHz,
a design with R = 24 about a third). :meth:`SampledCheck.describe` says so; it is not a failure.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from frictobs._validate import as_positive
from frictobs.analysis.growth import growth_of, rule_text
from frictobs.controller.discrete import DEFAULT_SCHEME
from frictobs.controller.observer import observer_matrix, sampled_observer
from frictobs.controller.zoh import zoh
from frictobs.errors import InputError
from frictobs.model.problem import Gains, Problem
from frictobs.model.units import ROTARY, Units, units_of

__all__ = ["SampledCheck", "SampledLoop", "SampledRuns", "loop_decay_rate", "sampled_check", "sampled_loop"]


@dataclass(frozen=True, eq=False)
class SampledLoop:
    """The linear sampled loop of the module docstring, state xi = [x; xh] (2n).

    Attributes
    ----------
    A : (2n, 2n) array
        xi_{k+1} = A xi_k + Bw w_k.
    Bw : (2n, m) array
        How the measurement noise w_k [rad] enters.
    Cs : (1, 2n) array
        s_k = E x_k - z_k = Cs xi_k - k w_k [rad/s].
    Ts : float
        Sample period [s].
    spectral_radius : float
        max |eig A| [-], from ``decay_rate`` (``exp(-decay_rate Ts)``).
    decay_rate : float
        -ln(max |eig A|) / Ts [1/s] (< 0: the loop grows), computed without forming 1 + O(Ts)
        (:func:`loop_decay_rate`), so that it stays accurate where rho rounds to 1.
    """

    A: np.ndarray
    Bw: np.ndarray
    Cs: np.ndarray
    Ts: float
    spectral_radius: float
    decay_rate: float


def _zoh_mean(A: np.ndarray, Ts: float) -> np.ndarray:
    """W / Ts with W = int_0^Ts exp(A t) dt, the mean of exp(A t) over the period (-> I as
    Ts -> 0): the upper right block of expm([[A Ts, I], [0, 0]]). Then exp(A Ts) - I = Ts A (W / Ts)
    and the ZOH input matrix is Ts (W / Ts) B, both without cancellation. W is the input matrix
    of the one ZOH (:func:`frictobs.controller.zoh.zoh`) for B = I."""
    return zoh(A, np.eye(A.shape[0]), Ts)[1] / Ts


def loop_decay_rate(G: np.ndarray, Ts: float) -> float:
    """-max_i ln|1 + Ts mu_i| / Ts [1/s] for the eigenvalues mu_i of G = (A_loop - I) / Ts:
    the decay rate of the sampled loop, with ln|1 + Ts mu|^2 = log1p(2 Ts Re mu + Ts^2 |mu|^2)
    evaluated without rounding 1 + Ts mu (accurate where the spectral radius rounds to 1)."""
    mu = np.linalg.eigvals(G)
    x = Ts * mu.real
    with np.errstate(divide="ignore", over="ignore"):  # an overflow is a loop growing past 1e154: -inf
        arg = 2.0 * x + (Ts * mu.real) ** 2 + (Ts * mu.imag) ** 2
        logs = 0.5 * np.log1p(np.maximum(arg, -1.0))
    return float(-np.max(logs) / Ts)


def sampled_loop(problem: Problem, gains: Gains, *, rate: float, friction_slope: float) -> SampledLoop:
    """The loop at ``rate`` [Hz] with the friction at slope ``friction_slope`` [N m s/rad]
    (the problem's lambda for the loop of Theorem 1, 0 for the friction-free loop)."""
    if gains.N is None:
        raise InputError("the sampled loop needs N (give `N` or `poles`, or a design)")
    rate = as_positive("rate", rate)
    Ts = 1.0 / rate
    p = problem.plant
    N, k = gains.N, gains.k.reshape(1, -1)
    lam = float(friction_slope)
    Phi_l, Gam_l = zoh(p.A - lam * p.B @ p.E, p.B, Ts)
    Phi_o, Gam_o = sampled_observer(p, gains, Ts)
    H = p.E - k @ p.C
    A = np.block([[Phi_l + lam * Gam_l @ k @ p.C, Gam_l @ (N + lam * H)], [Gam_o @ p.C, Phi_o]])
    Bw = np.vstack([lam * Gam_l @ k, Gam_o])
    Cs = np.hstack([H, -H])
    if not np.all(np.isfinite(A)):
        raise InputError(f"the sampled loop at {rate:g} Hz overflows (gains or rate too large)")
    # (A - I) / Ts, each block without the cancellation of exp(. Ts) - I (for the decay rate)
    L = gains.L
    A_l, A_o = p.A - lam * p.B @ p.E, observer_matrix(p, gains)
    W_l, W_o = _zoh_mean(A_l, Ts), _zoh_mean(A_o, Ts)
    WB = W_l @ p.B
    G = np.block([[A_l @ W_l + lam * WB @ k @ p.C, WB @ (N + lam * H)], [W_o @ L @ p.C, A_o @ W_o]])
    if not np.all(np.isfinite(G)):
        raise InputError(f"the sampled loop at {rate:g} Hz overflows (gains or rate too large)")
    decay = loop_decay_rate(G, Ts)
    rho = math.exp(-decay * Ts) if decay * Ts < 700 else 0.0
    return SampledLoop(A=A, Bw=Bw, Cs=Cs, Ts=Ts, spectral_radius=rho, decay_rate=decay)


Verdict = Literal["ok", "hunts", "diverges", "unstable", "undecided"]
Outcome = Literal["settles", "hunts", "diverges"]

#: The starts of the simulated runs: y(0) of the first output, as Fig. 4's -1.57 rad (the
#: estimate starts at 1.5 / 1.57 of the state, as Fig. 4's), a smaller and a tiny step.
START_OUTPUTS = (-1.57, 0.5, -0.05)
_XHAT_FRACTION = 1.5 / 1.57
#: A run is simulated over FIG4_T (10 s), shortened to at most this many samples (a run of
#: under 1 s is not simulated: the rate is too high to simulate, the linear checks decide).
MAX_SAMPLES = 1_000_000


@dataclass(frozen=True)
class SampledRuns:
    """What the simulator shows at the rate, from :data:`START_OUTPUTS` (simulated, not proven).

    The plant's own friction acts and is compensated (eq. 11), the controller is the sampled
    one of :mod:`frictobs.controller` at ``rate`` with the encoder (``quantize``) when given.

    Attributes
    ----------
    outcome : {"settles", "hunts", "diverges"}
        "diverges" if a run left the divergence bound, kept growing beyond max(2 times its start,
        a few counts) or ended past twice the largest start
        (:func:`frictobs.analysis.growth.growth_of`), "hunts" if a run hunts in its final window
        (:class:`frictobs.simulation.metrics.Hunting`: persistent torque reversals that move the
        position), "settles" otherwise.
    runs, diverged, hunting : int
        Runs simulated, runs that diverged or grew, runs that hunt (and did not grow).
    T : float
        Duration of each run [s].
    final_error : float
        Largest |y(T)| over the runs that did not diverge [rad] (inf if all diverged).
    quantum : float or None
        One encoder count [rad] (None: exact position).
    amplitude : float
        Largest half peak-to-peak of the measured y (the encoder's counts) in the final window
        of a hunting run [rad] (0: none hunts).
    reversals_per_second : float
        Most torque reversals per second in a final window [1/s].
    peak_torque : float
        Largest |u| over the runs [N m].
    """

    outcome: Outcome
    runs: int
    diverged: int
    hunting: int
    T: float
    final_error: float
    quantum: float | None
    amplitude: float
    reversals_per_second: float
    peak_torque: float
    unit_system: str = "rotary"  # the plant's system of units (frictobs.model.units)

    def _counts(self, value: float, units: Units = ROTARY) -> str:
        if self.quantum is None:
            return f"{value:.3g} {units.position}"
        return f"{value / self.quantum:.3g} count{'' if value == self.quantum else 's'}"

    def describe(self, *, units: Units | None = None) -> str:
        """One clause: simulated, how many runs, what they did (in ``units``, default its own)."""
        u = units_of(self.unit_system) if units is None else units
        head = f"simulated {self.runs} runs of {self.T:g} s"
        if self.unit_system != "rotary":  # the starts are the arm's angles, said in the axis's units
            head += " from y(0) = " + ", ".join(f"{y:g}" for y in START_OUTPUTS) + f" {u.position}"
        if self.outcome == "diverges":
            return f"{head}: {self.diverged} diverged (or {rule_text(encoder=self.quantum is not None)})"
        tail = (
            f"final error <= {self._counts(self.final_error, u)}, peak {u.force_noun} {self.peak_torque:.3g} "
            f"{u.force}"
        )
        if self.outcome == "hunts":
            return (
                f"{head}: {self.hunting} of them hunt in a bounded limit cycle "
                f"(+-{self._counts(self.amplitude, u)}, {self.reversals_per_second:.3g} {u.force_noun} "
                f"reversals per second), {tail}"
            )
        return f"{head}: all settle without hunting, {tail}"

    def to_dict(self) -> dict:
        out = {k: getattr(self, k) for k in self.__dataclass_fields__ if k != "unit_system"}
        u = units_of(self.unit_system)
        out["units"] = {"T": "s", "final_error": u.position, "quantum": u.position, "amplitude": u.position,
                        "reversals_per_second": "1/s", "peak_torque": u.force}  # fmt: skip
        if self.unit_system != "rotary":
            out["unit_system"] = self.unit_system
        return out


@dataclass(frozen=True)
class SampledCheck:
    """The design at a sample rate (module docstring).

    Attributes
    ----------
    rate : float
        [Hz].
    spectral_radius : float
        Of the linear sampled loop with the friction at its steepest slope lambda [-] (proven:
        an eigenvalue computation, :func:`loop_decay_rate`).
    spectral_radius_free : float
        Of the linear sampled loop with the friction at its high-speed slope (the friction
        model's viscous Fv, the larger radius of its two branches; 0 without a model: the
        friction-free loop) [-]. At or above 1, the loop is unstable: the verdict.
    sampled_rate, continuous_rate : float
        -ln(spectral_radius) / Ts and min(-max Re eig M, -max Re eig(A + B N)) [1/s].
    observer_poles_ts, controller_poles_ts : float
        max |eig M| Ts and max |eig(A + B N)| Ts [-] (above ~0.2 the sampled loop is far
        from the continuous one).
    verdict : {"ok", "hunts", "diverges", "unstable", "undecided"}
        "unstable": ``spectral_radius_free`` >= 1 (whatever the runs show, which are reported
        too). Otherwise the simulated ``runs`` decide:
        "diverges", "hunts" (bounded: passes, with a warning) or "ok" (they settle). Without
        runs (no friction model, or a rate too high to simulate), "ok" when both linear loops
        are stable, "undecided" when the loop at slope lambda grows.
    runs : SampledRuns or None
        The simulated runs (None: not simulated, ``not_simulated`` says why).
    not_simulated : str
        Why there are no runs ("" when there are).
    passes_at : float or None
        When the verdict does not pass: the lowest rate found at which the whole check (linear
        loops and simulated runs) passes, up to 1000 times ``rate`` [Hz]; a rate tested, not a
        proven threshold. None if none was found.
    scheme : str
        The controller's step of the runs ("zoh" or "implicit"; the linear loops are ZOH's).
    """

    rate: float
    spectral_radius: float
    spectral_radius_free: float
    sampled_rate: float
    continuous_rate: float
    observer_poles_ts: float
    controller_poles_ts: float
    verdict: Verdict
    runs: SampledRuns | None = None
    not_simulated: str = ""
    passes_at: float | None = None
    scheme: str = "zoh"

    @property
    def passed(self) -> bool:
        """ok, or bounded hunting (the runs stay bounded; the warning says how they hunt)."""
        return self.verdict in ("ok", "hunts")

    def describe(self, *, units: Units | None = None) -> str:
        """One line: what is proven (the linear loops), what is simulated, and if it fails what
        was tested to pass (in ``units``)."""
        rate = (
            f"decay {self.sampled_rate:.4g} 1/s sampled vs {self.continuous_rate:.4g} 1/s continuous"
            if self.sampled_rate >= 0
            else f"grows at {-self.sampled_rate:.4g} 1/s sampled (decays at {self.continuous_rate:.4g} 1/s "
            "continuous)"
        )
        head = (
            f"at {self.rate:g} Hz: linear sampled loop with the friction at its slope lambda: spectral "
            f"radius {self.spectral_radius:.6g}, {rate}; at its high-speed slope: "
            f"{self.spectral_radius_free:.6g}; |poles| Ts: observer {self.observer_poles_ts:.3g}, feedback "
            f"{self.controller_poles_ts:.3g}"
        )
        if self.scheme != "zoh":
            head = (
                f"at {self.rate:g} Hz, {self.scheme} scheme: its simulated runs decide (the linear loops "
                f"of the ZOH controller, radius {self.spectral_radius:.6g} at the slope lambda, do not "
                "describe it)"
            )
        elif self.verdict != "unstable" and self.spectral_radius >= 1.0:
            head += " (the loop cannot settle where the friction's slope is lambda)"
        elif 0 <= self.sampled_rate < 0.5 * self.continuous_rate:
            head += f" (sampling keeps {100 * self.sampled_rate / self.continuous_rate:.0f} % of the rate)"
        if self.verdict == "unstable":
            head += "; the loop is unstable at this rate"
        runs = (
            self.runs.describe(units=units)
            if self.runs is not None
            else f"not simulated: {self.not_simulated}"
        )
        head += "; " + runs
        if self.verdict == "unstable" and self.runs is not None and self.runs.outcome != "diverges":
            head += " (from these starts: the loop grows at large speeds, where the friction is linear)"
        if self.passed:
            return head
        if self.verdict == "undecided":
            head += "; the linear checks cannot decide" if self.scheme == "zoh" else "; nothing decides"
        fix = (
            f"the whole check passes at {self.passes_at:.4g} Hz (tested)"
            if self.passes_at is not None
            else "no rate tested up to 1000 times this one passes"
        )
        return f"{head}; {fix}"

    def to_dict(self) -> dict:
        out = {k: getattr(self, k) for k in self.__dataclass_fields__}
        out["runs"] = None if self.runs is None else self.runs.to_dict()
        out["passed"] = self.passed
        out["units"] = {"rate": "Hz", "sampled_rate": "1/s", "continuous_rate": "1/s", "passes_at": "Hz"}
        return out


def _fast_slopes(problem: Problem) -> tuple[float, ...]:
    """The friction's slopes at high speed: Fv of each branch of the model (0 without one)."""
    fr = problem.plant.friction
    if fr is None:
        return (0.0,)
    return tuple(sorted({float(fr.positive.Fv), float(fr.negative.Fv)}))


def _linear(problem: Problem, gains: Gains, rate: float) -> tuple[float, float, float]:
    """(radius at lambda, its decay rate [1/s], the largest radius at a high-speed slope)."""
    loop = sampled_loop(problem, gains, rate=rate, friction_slope=problem.lam)
    free = max(
        sampled_loop(problem, gains, rate=rate, friction_slope=slope).spectral_radius
        for slope in _fast_slopes(problem)
    )
    return loop.spectral_radius, loop.decay_rate, free


def _simulate(
    problem: Problem, gains: Gains, rate: float, quantize: float | None, gear_ratio: float, scheme: str
) -> tuple[SampledRuns | None, str]:
    """(the runs, "") or (None, why not)."""
    from frictobs.model.paper import FIG4_T
    from frictobs.simulation import Sampling, simulate

    plant = problem.plant
    if plant.friction is None:
        return None, "the plant has no friction model"
    T = min(FIG4_T, MAX_SAMPLES / rate)
    if T < 1.0:
        return None, f"{rate:g} Hz is too high to simulate 1 s within {MAX_SAMPLES:.0e} samples"
    sampling = Sampling(rate=rate, quantize=quantize, gear_ratio=gear_ratio, scheme=scheme, units=plant.units)
    d = np.linalg.pinv(plant.C[:1]).ravel()  # y(0) of the first output, the rest of the state at 0
    results = []
    for y0 in START_OUTPUTS:
        x0 = y0 * d
        results.append(simulate(plant, gains=gains, x0=x0, xhat0=_XHAT_FRACTION * x0, T=T, sampling=sampling))
    metrics = [r.metrics for r in results]
    q = sampling.quantum if quantize is not None else None
    big = max(abs(y) for y in START_OUTPUTS)
    grown = [
        r.metrics.diverged or growth_of(r.t, r.y, start=y0, largest_start=big, quantum=q).grew
        for r, y0 in zip(results, START_OUTPUTS, strict=True)
    ]
    diverged = sum(grown)
    settled = [m for m, g in zip(metrics, grown, strict=True) if not g]
    hunting = [m for m in settled if m.hunting.hunting]
    outcome: Outcome = "diverges" if diverged else ("hunts" if hunting else "settles")
    return SampledRuns(
        outcome=outcome,
        runs=len(metrics),
        diverged=diverged,
        hunting=len(hunting),
        T=float(results[0].setup.T),
        final_error=max((m.steady_state_error for m in settled), default=math.inf),
        quantum=sampling.quantum if quantize is not None else None,
        amplitude=max((m.hunting.amplitude_measured for m in hunting), default=0.0),
        reversals_per_second=max(m.hunting.torque_reversals / m.window for m in settled) if settled else 0.0,
        peak_torque=max(m.peak_torque for m in metrics),
        unit_system=plant.units,
    ), ""


def _verdict(
    problem: Problem, gains: Gains, rate: float, quantize: float | None, gear_ratio: float, simulate: bool,
    scheme: str = "zoh",
) -> tuple[tuple[float, float, float], Verdict, SampledRuns | None, str]:  # fmt: skip
    rho, decay, free = _linear(problem, gains, rate)
    if simulate:
        runs, why = _simulate(problem, gains, rate, quantize, gear_ratio, scheme)
    else:
        runs, why = None, "not asked"
    if scheme != "zoh":
        # the linear loops are those of the ZOH controller: the runs of this scheme decide
        verdict: Verdict = "undecided" if runs is None else _OUTCOME[runs.outcome]
        return (rho, decay, free), verdict, runs, why
    if not free < 1.0:
        verdict: Verdict = "unstable"
    elif runs is None:
        verdict = "ok" if rho < 1.0 else "undecided"
    else:
        verdict = _OUTCOME[runs.outcome]
    return (rho, decay, free), verdict, runs, why


_OUTCOME: dict[str, Verdict] = {"settles": "ok", "hunts": "hunts", "diverges": "diverges"}


def sampled_check(
    problem: Problem,
    gains: Gains,
    *,
    rate: float,
    quantize: float | None = None,
    gear_ratio: float = 1.0,
    simulate: bool = True,
    scheme: str = DEFAULT_SCHEME,
) -> SampledCheck:
    """Check the gains at ``rate`` [Hz] (module docstring).

    ``quantize`` [counts per revolution of the measured coordinate, times ``gear_ratio``] is
    the encoder of the simulated runs (None: exact position); ``simulate=False`` decides from
    the linear loops alone (the verdict is then "ok", "unstable" or "undecided"). ``scheme``
    is the controller's step (:data:`frictobs.controller.discrete.SCHEMES`): the linear loops
    are the ZOH controller's, so for another scheme its simulated runs alone decide
    ("undecided" without them; its own proven statement is the implicit certificate,
    :func:`frictobs.controller.implicit.implicit_certificate`).
    """
    from frictobs.controller.discrete import SCHEMES

    if scheme not in SCHEMES:
        raise InputError(f"scheme must be one of {list(SCHEMES)}, received {scheme!r}")
    rate = as_positive("rate", rate)
    if gains.N is None:
        raise InputError("the sampled-data check needs N (give `N` or `poles`, or a design)")
    (rho, decay, free), verdict, runs, why = _verdict(
        problem, gains, rate, quantize, gear_ratio, simulate, scheme
    )
    Ts = 1.0 / rate
    M, _ = problem.error_matrices(gains)
    p = problem.plant
    cont = min(
        -float(np.max(np.linalg.eigvals(M).real)), -float(np.max(np.linalg.eigvals(p.A + p.B @ gains.N).real))
    )
    obs = float(np.max(np.abs(np.linalg.eigvals(M)))) * Ts
    ctl = float(np.max(np.abs(np.linalg.eigvals(p.A + p.B @ gains.N)))) * Ts
    passes_at = None
    if verdict not in ("ok", "hunts"):
        passes_at = _passing_rate(problem, gains, rate, quantize, gear_ratio, simulate, scheme)
    return SampledCheck(
        rate=float(rate), spectral_radius=rho, spectral_radius_free=free, sampled_rate=decay,
        continuous_rate=cont, observer_poles_ts=obs, controller_poles_ts=ctl, verdict=verdict, runs=runs,
        not_simulated=why if runs is None else "", passes_at=passes_at, scheme=scheme,
    )  # fmt: skip


def _passing_rate(
    problem: Problem, gains: Gains, rate: float, quantize: float | None, gear_ratio: float, simulate: bool,
    scheme: str,
) -> float | None:  # fmt: skip
    """The lowest rate up to 1000 ``rate`` at which the whole check passes: a geometric
    bisection on the linear condition (the high-speed loop stable, and the loop at lambda too
    when it is all that decides), then the whole check there and at up to 11 rates 25 % apart above."""

    def linear_ok(r: float) -> bool:
        if scheme != "zoh":
            return True  # the ZOH loops do not describe this scheme: its runs decide
        rho, _, free = _linear(problem, gains, r)
        return free < 1.0 and (rho < 1.0 or simulate)

    top = 1000.0 * rate
    if not linear_ok(top):
        return None
    lo, hi = rate, top
    if linear_ok(lo):
        hi = lo
    else:
        for _ in range(40):
            mid = math.sqrt(lo * hi)
            lo, hi = (lo, mid) if linear_ok(mid) else (mid, hi)
            if hi / lo < 1.01:
                break
    # ``rate`` itself was checked by the caller and failed: not checked again
    candidate, tries = (hi, 12) if hi > rate else (1.25 * rate, 11)
    for _ in range(tries):  # rates 25 % apart above the linear one
        if candidate > top:
            break
        if _verdict(problem, gains, candidate, quantize, gear_ratio, simulate, scheme)[1] in ("ok", "hunts"):
            return candidate
        candidate *= 1.25
    return None
