"""Decay rate against what it costs: the trade-off curve of the synthesis, and its knee.

A faster observer (larger beta) needs larger gains: a larger overshoot constant alpha, a larger
noise gain gamma and noise RMS, larger L, a larger torque in the Fig. 4 experiment. Each point
of :func:`tradeoff` is one certified design, synthesised under a pole radius R (a list, or
``points`` radii log-spaced up to ``max_pole_radius``) or under a noise-gain limit G
(:func:`frictobs.analysis.noise_limit.synthesize_noise_limited`), all with one compiled LMI
(:class:`~frictobs.synthesis.solve.LMICache`). For each: beta, alpha, the certified 1 % time
t_1% = ln(100 alpha) / beta of eq. (15) (|e(t)| <= |e(0)| / 100 from then on), gamma, max |L|,
and, with ``rate`` and ``quantize``, the predicted noise RMS and the sampled-data verdict; with
``peak_torque=True`` the peak torque of the Fig. 4 run (simulated at ``rate`` with the encoder
when given).

A point that cannot be completed (its synthesis infeasible or failing its re-check, its noise
gain not computable in double precision) is skipped, and said in ``skipped``. The **Pareto
front** keeps the points that no other point beats in beta at a lower or equal gamma; with
``rate``, only among the points whose sampled-data check passes at that rate, and among those
whose simulated runs settle when three or more do (a design unstable or diverging when sampled
is listed but never on the front, never the knee; one that hunts only when fewer than three
settle). The **knee** is the front's point farthest from the straight line through its two
ends, in (log gamma, log beta) normalised to the unit square (the "kneedle" rule): past it,
gamma grows faster than beta. The paper's Table II gains can be placed on the same axes
(``nominal``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from frictobs._validate import as_count, as_positive
from frictobs.analysis.lab import lab_report
from frictobs.analysis.sampled import SampledRuns
from frictobs.controller.discrete import DEFAULT_SCHEME
from frictobs.errors import CertificateError, InfeasibleError, InputError, NumericalError
from frictobs.model.plant import Plant
from frictobs.model.problem import DEFAULT_MAX_K, DEFAULT_MAX_POLE_RADIUS, Gains, Limits, Problem, as_problem
from frictobs.synthesis.design import Design
from frictobs.synthesis.observer import SearchedDesign
from frictobs.synthesis.solve import LMICache

__all__ = [
    "DEFAULT_POINTS",
    "KNEE_TIE",
    "Knee",
    "Tradeoff",
    "TradeoffPoint",
    "knee",
    "knee_distances",
    "knee_index",
    "pareto_front",
    "rank_sampled",
    "tradeoff",
]

#: Radii of a default curve (``frictobs tradeoff`` and the knee of ``frictobs synthesize``).
DEFAULT_POINTS = 12


def _pole(z: complex) -> str:
    """A pole as ``complex()`` reads it (``-20`` or ``-10+5j``), to 6 significant digits."""
    if abs(z.imag) <= 1e-9 * max(abs(z), 1.0):
        return f"{z.real:.6g}"
    return f"{z.real:.6g}{z.imag:+.6g}j"


def _final_error_counts(runs: SampledRuns | None) -> float | None:
    """The runs' largest final error in encoder counts (in rad with an exact encoder)."""
    if runs is None:
        return None
    return runs.final_error if runs.quantum is None else runs.final_error / runs.quantum


@dataclass(frozen=True, eq=False)
class TradeoffPoint:
    """One design of the curve (units: 1/s, rad/s per rad, rad/s, s, N m).

    ``label`` says what it was synthesised under ("R = 41.2", "G = 150", "Table II");
    ``design`` is None for given gains (the nominal point); ``runs`` the sampled check's
    simulated runs at the curve's rate and encoder (None without a rate, or not simulated)."""

    label: str
    radius: float | None
    max_k: float | None
    max_noise_gain: float | None
    beta: float
    alpha: float
    t_1pct: float
    gamma: float
    max_L: float
    k: float
    noise_rms: float | None
    sampled: str | None
    peak_torque: float | None
    gains: Gains
    design: Design | None
    runs: SampledRuns | None = None

    @property
    def hunting_runs(self) -> str | None:
        """``"hunting of runs"`` of the sampled check (``"2/3"``; diverged ones count as not settled)."""
        return None if self.runs is None else f"{self.runs.hunting + self.runs.diverged}/{self.runs.runs}"

    @property
    def final_error_counts(self) -> float | None:
        """The runs' largest final error in encoder counts (in rad with an exact encoder)."""
        return _final_error_counts(self.runs)

    @property
    def reversals_per_second(self) -> float | None:
        return None if self.runs is None else self.runs.reversals_per_second

    @property
    def runs_peak_torque(self) -> float | None:
        return None if self.runs is None else self.runs.peak_torque

    def synthesize_options(self) -> dict | None:
        """The keyword arguments of :func:`frictobs.synthesize` (and the options of ``frictobs
        synthesize``) that reproduce this design: the limits and the poles of A + B N, which the
        curve shares, each pole a string as ``complex()`` reads it (``"-20"``, ``"-10+5j"``);
        None for given gains."""
        if self.design is None:
            return None
        out: dict = (
            {"max_pole_radius": self.radius}
            if self.max_noise_gain is None
            else {
                "max_noise_gain": self.max_noise_gain,
                "max_pole_radius": self.design.limits.max_pole_radius,
            }
        )
        if self.max_k is not None:
            out["max_k"] = self.max_k
        plant = self.design.problem.plant
        poles = np.linalg.eigvals(plant.A + plant.B @ np.atleast_2d(self.gains.N))
        out["poles"] = [_pole(p) for p in sorted(poles, key=lambda z: (z.real, z.imag))]
        return out

    def to_dict(self) -> dict:
        out = {f: getattr(self, f) for f in self.__dataclass_fields__ if f not in ("gains", "design", "runs")}
        out["gains"] = self.gains.to_dict()
        out.update(_sampled_columns(self))
        return out


CSV_COLUMNS = (
    "label", "radius", "max_k", "max_noise_gain", "beta", "alpha", "t_1pct", "gamma", "max_L", "k",
    "noise_rms", "sampled", "peak_torque", "hunting_runs", "final_error_counts", "reversals_per_second",
    "runs_peak_torque",
)  # fmt: skip


@dataclass(frozen=True, eq=False)
class Tradeoff:
    """The curve: ``points`` sorted by beta, the Pareto ``front`` (indices into points), the
    ``knee`` (an index into points, None with fewer than 3 front points), ``nominal``, and
    ``skipped``: (label, reason) of each point that could not be completed."""

    points: tuple[TradeoffPoint, ...]
    front: tuple[int, ...]
    knee: int | None
    nominal: TradeoffPoint | None
    rate: float | None
    quantize: float | None
    skipped: tuple[tuple[str, str], ...] = ()
    gear_ratio: float = 1.0
    best_hunting: int | None = None
    ranking_note: str = ""

    @property
    def knee_point(self) -> TradeoffPoint | None:
        return None if self.knee is None else self.points[self.knee]

    def to_dict(self) -> dict:
        return {
            "points": [p.to_dict() for p in self.points],
            "front": list(self.front),
            "knee": self.knee,
            "nominal": None if self.nominal is None else self.nominal.to_dict(),
            "rate": self.rate,
            "quantize": self.quantize,
            "gear_ratio": self.gear_ratio,
            "noise_rms_scheme": None if self.quantize is None else "zoh",  # its loop: the ZOH controller's
            "skipped": [{"label": label, "reason": reason} for label, reason in self.skipped],
            "best_hunting": self.best_hunting,
            "ranking_note": self.ranking_note,
            "units": self._units(),
        }  # fmt: skip

    def _units(self) -> dict[str, str]:
        """The unit table of :meth:`to_dict`, in the plant's units (:mod:`frictobs.model.units`)."""
        u = _units(next((p for p in self.points if p.design is not None), self.points[0]))
        return {"beta": "1/s", "gamma": f"{u.velocity} per {u.position}", "t_1pct": "s",
                "max_L": "1/s, 1/s^2", "noise_rms": u.velocity, "peak_torque": u.force,
                "radius": u.frequency}  # fmt: skip

    def csv_rows(self) -> list[list]:
        rows = [[getattr(p, c) for c in CSV_COLUMNS] for p in self.points]
        if self.nominal is not None:
            rows.append([getattr(self.nominal, c) for c in CSV_COLUMNS])
        return rows


def pareto_front(beta: Sequence[float], cost: Sequence[float]) -> list[int]:
    """Indices of the points that no other point beats (a higher beta at a cost no larger,
    or a lower cost at a beta no smaller), sorted by cost."""
    order = sorted(range(len(beta)), key=lambda i: (cost[i], -beta[i]))
    front, best = [], -math.inf
    for i in order:
        if beta[i] > best:
            front.append(i)
            best = beta[i]
    return front


def knee_distances(beta: Sequence[float], cost: Sequence[float], front: Sequence[int]) -> np.ndarray:
    """Each front point's height above the chord through the front's ends, in (log cost,
    log beta) normalised to the unit square (the knee rule's criterion, up to a constant factor)."""
    x = np.log([cost[i] for i in front])
    y = np.log([beta[i] for i in front])
    x = (x - x[0]) / (x[-1] - x[0]) if x[-1] > x[0] else x * 0
    y = (y - y[0]) / (y[-1] - y[0]) if y[-1] > y[0] else y * 0
    return y - x


def knee_index(beta: Sequence[float], cost: Sequence[float], front: Sequence[int]) -> int | None:
    """The front's point farthest from the chord through its ends in normalised
    (log cost, log beta); None with fewer than three points."""
    if len(front) < 3:
        return None
    dist = knee_distances(beta, cost, front)
    j = int(np.argmax(dist))
    return front[j] if dist[j] > 0 else None


def _front_and_knee(points: Sequence, rate: float | None) -> tuple[list[int], int | None, int | None, str]:
    """(the Pareto front, the knee, the best hunting point, the ranking note) of points with
    ``beta``, ``gamma``, ``sampled``, ``runs`` and ``label``, as indices (:class:`TradeoffPoint`
    or the located points of :func:`knee`): without a rate the front and knee of all points,
    with one the ranking by sampled behaviour of :func:`rank_sampled`."""
    if rate is None:
        betas, costs = [p.beta for p in points], [p.gamma for p in points]
        front = pareto_front(betas, costs)
        return front, knee_index(betas, costs, front), None, ""
    return rank_sampled(points, rate)


def _point(
    label: str, problem: Problem, gains: Gains, alpha: float, beta: float, design: Design | None,
    limits: tuple, rate: float | None, quantize: float | None, peak: bool, gear_ratio: float = 1.0,
    scheme: str = "zoh", lab=None,
) -> TradeoffPoint:  # fmt: skip
    if lab is None:
        lab = lab_report(problem, gains, rate=rate, quantize=quantize, gear_ratio=gear_ratio, scheme=scheme)
    torque = None
    if peak and problem.plant.units == "rotary":  # the Fig. 4 run is the arm's (no linear start)
        from frictobs.simulation import Sampling, simulate

        sampling = None
        if rate is not None:
            sampling = Sampling(
                rate=rate, quantize=quantize, gear_ratio=gear_ratio, scheme=scheme, units=problem.plant.units
            )
        run = simulate(problem.plant, gains=gains, sampling=sampling)
        torque = run.metrics.peak_torque
    return TradeoffPoint(
        label=label, radius=limits[0], max_k=limits[1], max_noise_gain=limits[2], beta=beta, alpha=alpha,
        t_1pct=math.log(100.0 * alpha) / beta, gamma=lab.noise.gamma, max_L=float(np.max(np.abs(gains.L))),
        k=float(np.max(np.abs(gains.k))), noise_rms=None if lab.rms is None else lab.rms.rms,
        sampled=None if lab.sampled is None else lab.sampled.verdict, peak_torque=torque, gains=gains,
        design=design, runs=None if lab.sampled is None else lab.sampled.runs,
    )  # fmt: skip


def _reused(known: Design | None, problem: Problem, limits: Limits, N: np.ndarray) -> Design | None:
    """``known`` when it is the synthesis this point would run: the same plant and lambda, these
    limits, the maximal rate, the default search, and the curve's N."""
    if known is None:
        return None
    st = known.stats
    same = (
        known.problem.plant is problem.plant
        and known.lam == problem.lam
        and known.limits == limits
        and st.decay_fraction == 1.0
        and st.rtol == 1e-3
        and st.path == "direct"
        and st.solver == "CLARABEL"
        and known.N is not None
    )
    return known if same and np.array_equal(np.asarray(known.N), N) else None


def tradeoff(
    problem: Problem | Plant,
    *,
    lam: float | None = None,
    radii: Sequence[float] | None = None,
    noise_gains: Sequence[float] | None = None,
    max_pole_radius: float | None = DEFAULT_MAX_POLE_RADIUS,
    max_k: float | None = DEFAULT_MAX_K,
    points: int = DEFAULT_POINTS,
    rate: float | None = None,
    quantize: float | None = None,
    gear_ratio: float = 1.0,
    scheme: str = DEFAULT_SCHEME,
    peak_torque: bool = False,
    nominal: Gains | None = None,
    cache: LMICache | None = None,
    known: Design | None = None,
) -> Tradeoff:
    """The trade-off curve (module docstring). Infeasible radii or noise limits are skipped.

    ``problem`` is a :class:`~frictobs.model.problem.Problem`, whose pole radius is the top of
    the default radii (and of the noise-limited searches) and whose k limit every point shares;
    or a plant with ``lam``, ``max_pole_radius`` (default 100 rad/s) and ``max_k`` (default
    1000), from which the Problem is built once, as for :func:`frictobs.synthesize`.

    ``scheme`` is the sampled controller's step of the sampled check and the peak-torque run.
    ``rate`` [Hz], ``quantize`` [counts per revolution] and ``gear_ratio`` (encoder revolutions
    per revolution of the measured coordinate) are those of :func:`frictobs.analysis.lab.lab_report`.
    Points that cannot be completed are skipped and listed in ``Tradeoff.skipped``; raises
    InfeasibleError when none can.

    Each radius's synthesis starts from the design of the largest smaller radius done before
    it (``synthesize(..., warm_start=...)``: a design feasible under radius R is feasible under
    any larger one, so its certified rate is a lower end of the next search). ``known``: a
    design of this problem's plant and lambda (that of ``frictobs synthesize``); a radius
    whose synthesis it already is (the same limits, the curve's N, the maximal rate) reuses it.
    """
    from frictobs.analysis.noise_limit import synthesize_noise_limited
    from frictobs.synthesis.observer import synthesize

    problem = as_problem(problem, lam=lam, max_pole_radius=max_pole_radius, max_k=max_k)
    if radii is not None and noise_gains is not None:
        raise InputError("give radii or noise_gains, not both")
    points = as_count("points", points, minimum=2, maximum=200)
    R0 = problem.limits.max_pole_radius
    if R0 is None:
        raise InputError("the trade-off curve needs a pole radius: give `max_pole_radius`")
    problem.limits.require_designable()  # before the curve's N is placed for R0 / 5
    max_k = problem.limits.max_k
    gear_ratio = as_positive("gear_ratio", gear_ratio)
    if radii is None and noise_gains is None:
        radii = list(np.geomspace(R0 / 50.0, R0, points))
    cache = cache if cache is not None else LMICache()
    bandwidth = R0 / 5.0  # one N for the whole curve: the points differ in L and k only
    out: list[TradeoffPoint] = []
    skipped: list[tuple[str, str]] = []
    if known is not None and not isinstance(known, Design):
        raise InputError(f"known must be a frictobs Design, received {type(known).__name__}")
    done: list[Design] = []  # the designs of the radii so far, warm starts of the next ones
    N = None
    if radii is not None:  # one N for the curve (Theorem 2 is checked by every synthesis)
        from frictobs.synthesis.feedback import default_feedback

        N, _ = default_feedback(problem.plant.A, problem.plant.B, bandwidth)
    for value in radii if radii is not None else noise_gains:  # type: ignore[union-attr]
        v = as_positive("radius" if radii is not None else "noise gain", value)
        try:
            label = f"R = {v:.4g}" if radii is not None else f"G = {v:.4g}"
            if radii is not None:
                d = _reused(known, problem, Limits(v, max_k), N)
                if d is None:
                    below = [e for e in done if e.limits.max_pole_radius <= v]
                    warm = max(below, key=lambda e: e.limits.max_pole_radius) if below else None
                    d = synthesize(problem.with_limits(Limits(v, max_k)), binding=False, N=N, cache=cache,
                                   warm_start=warm)  # fmt: skip
                done.append(d)
                lim = (v, max_k, None)
            else:
                r = synthesize_noise_limited(
                    problem, max_noise_gain=v, controller_bandwidth=bandwidth, cache=cache
                )
                d = r.design
                lim = (d.limits.max_pole_radius, d.limits.max_k, v)
            point = _point(label, d.problem, d.gains, d.alpha, d.beta, d, lim, rate, quantize, peak_torque,
                           gear_ratio, scheme)  # fmt: skip
        except (InfeasibleError, CertificateError, NumericalError) as exc:
            skipped.append((label, " ".join(str(exc).split())))
            continue
        out.append(point)
    if not out:
        raise InfeasibleError(
            "no point of the trade-off curve could be completed; widen the radii or noise limits ("
            + "; ".join(f"{label}: {reason}" for label, reason in skipped)
            + ")"
        )
    out.sort(key=lambda p: p.beta)
    front, knee, best_hunting, note = _front_and_knee(out, rate)
    nom = None
    if nominal is not None:
        from frictobs.checks.verification import verify

        v = verify(problem, nominal)
        if v.passed and v.certificate is not None:
            nom = _point(
                "Table II", problem, nominal, v.certificate.alpha, v.certificate.beta, None,
                (None, None, None), rate, quantize, peak_torque, gear_ratio, scheme,
            )  # fmt: skip
    return Tradeoff(
        tuple(out), tuple(front), knee, nom, rate, quantize, tuple(skipped), gear_ratio, best_hunting, note
    )


@dataclass(frozen=True, eq=False)
class Knee:
    """The knee of the default trade-off curve, located from the curve's searches and certified
    alone (:func:`knee`).

    ``knee_point`` is the knee's certified design as a point of the curve (None when fewer than
    three points make the Pareto front); ``located_among`` the number of points it was located
    among; ``skipped``: (label, reason) of each point that could not be completed. With a rate,
    ``ranking_note`` says why there is no knee (the rules of :func:`tradeoff`) and
    ``best_hunting`` is the label of the best hunting point when none settles."""

    knee_point: TradeoffPoint | None
    located_among: int
    skipped: tuple[tuple[str, str], ...] = ()
    ranking_note: str = ""
    best_hunting: str | None = None


@dataclass(frozen=True, eq=False)
class _Located:
    """A point of the curve located by its search: ``beta`` the exact rate of its gains."""

    label: str
    radius: float
    beta: float
    gamma: float
    sampled: str | None
    found: Design | SearchedDesign
    lab: object

    @property
    def runs(self) -> SampledRuns | None:
        s = getattr(self.lab, "sampled", None)
        return None if s is None else s.runs

    @property
    def final_error_counts(self) -> float | None:
        return _final_error_counts(self.runs)


def _exact_rate(found: Design | SearchedDesign) -> float:
    """The exact decay rate of the gains (frequency domain): what locates a point."""
    if isinstance(found, SearchedDesign):
        return found.rate
    rate = found.stats.exact_rate
    return rate if math.isfinite(rate) else found.beta


def _locate(
    problem: Problem, radii: Sequence[float], N: np.ndarray, cache: LMICache, known: Design | None,
    lab_options: dict,
) -> tuple[list[_Located], list[tuple[str, str]]]:  # fmt: skip
    """The searches of the curve's radii (each warm-started from the last one done, as in
    :func:`tradeoff`; a radius whose synthesis ``known`` is reuses it), with the noise gain
    and, with a rate, the sampled verdict of their gains."""
    from frictobs.synthesis.observer import search_design

    max_k = problem.limits.max_k
    located: list[_Located] = []
    skipped: list[tuple[str, str]] = []
    done: list[Design | SearchedDesign] = []
    for v in radii:
        label = f"R = {v:.4g}"
        try:
            found: Design | SearchedDesign | None = _reused(known, problem, Limits(v, max_k), N)
            if found is None:
                found = search_design(
                    problem.with_limits(Limits(v, max_k)), binding=False, N=N, cache=cache,
                    warm_start=done[-1] if done else None, rate_every_step=False,
                )  # fmt: skip
            done.append(found)
            lab = lab_report(found.problem, found.gains, **lab_options)
        except (InfeasibleError, CertificateError, NumericalError) as exc:
            skipped.append((label, " ".join(str(exc).split())))
            continue
        verdict = None if lab.sampled is None else lab.sampled.verdict
        located.append(_Located(label, v, _exact_rate(found), lab.noise.gamma, verdict, found, lab))
    return located, skipped


def _certify_knee(loc: _Located, lab_options: dict) -> TradeoffPoint:
    """The certified design of a located knee as a curve point; raises CertificateError when it
    fails its re-check or, with a rate, is sampled worse than its search's gains were."""
    design = loc.found if isinstance(loc.found, Design) else loc.found.design()
    g, h = design.gains, loc.found.gains
    same = all(np.array_equal(np.asarray(a), np.asarray(b)) for a, b in ((g.L, h.L), (g.k, h.k), (g.N, h.N)))
    limits = (loc.radius, design.limits.max_k, None)
    point = _point(
        loc.label, design.problem, g, design.alpha, design.beta, design, limits,
        lab_options["rate"], lab_options["quantize"], False, lab_options["gear_ratio"], lab_options["scheme"],
        lab=loc.lab if same else None,
    )  # fmt: skip
    if point.sampled not in (loc.sampled, "ok"):
        raise CertificateError(f"its certified design is {point.sampled} at {lab_options['rate']:g} Hz")
    return point


def knee(
    problem: Problem | Plant,
    *,
    lam: float | None = None,
    max_pole_radius: float | None = DEFAULT_MAX_POLE_RADIUS,
    max_k: float | None = DEFAULT_MAX_K,
    points: int = DEFAULT_POINTS,
    rate: float | None = None,
    quantize: float | None = None,
    gear_ratio: float = 1.0,
    scheme: str = DEFAULT_SCHEME,
    cache: LMICache | None = None,
    known: Design | None = None,
) -> Knee:
    """The knee of the default curve of :func:`tradeoff` (``points`` radii log-spaced from
    R / 50 to the problem's pole radius R), certifying only the knee.

    Each radius is searched as in :func:`tradeoff` (``synthesize``'s search, warm-started from
    the radius below: :func:`frictobs.synthesis.observer.search_design`), and its point is
    placed at the exact decay rate of the search's best gains (the largest beta with T(s -
    beta) SPR, Theorem 1) and their noise gain gamma; with ``rate``, their sampled verdict.
    The Pareto front and the knee are taken among these points by the rules of
    :func:`tradeoff`; then only the knee's design is certified (the conditioning LMI, the
    certificate at its own rate and the re-check of :func:`~frictobs.synthesis.observer.synthesize`),
    and every number of the returned point is that design's. A knee whose certification fails
    (or, with a rate, whose certified gains are sampled worse than the searched ones) is
    skipped, said in ``skipped``, and the knee is located again without it.

    The arguments are those of :func:`tradeoff`; ``known`` is reused at its own radius.

    Returns
    -------
    Knee
        Raises InfeasibleError when no point can be completed.
    """
    from frictobs.synthesis.feedback import default_feedback

    problem = as_problem(problem, lam=lam, max_pole_radius=max_pole_radius, max_k=max_k)
    points = as_count("points", points, minimum=2, maximum=200)
    R0 = problem.limits.max_pole_radius
    if R0 is None:
        raise InputError("the trade-off curve needs a pole radius: give `max_pole_radius`")
    problem.limits.require_designable()  # before the curve's N is placed for R0 / 5
    gear_ratio = as_positive("gear_ratio", gear_ratio)
    if known is not None and not isinstance(known, Design):
        raise InputError(f"known must be a frictobs Design, received {type(known).__name__}")
    if cache is not None and not isinstance(cache, LMICache):
        raise InputError(f"cache must be a frictobs LMICache, received {type(cache).__name__}")
    N, _ = default_feedback(problem.plant.A, problem.plant.B, R0 / 5.0)  # the curve's one N
    lab_options = {"rate": rate, "quantize": quantize, "gear_ratio": gear_ratio, "scheme": scheme}
    radii = [float(v) for v in np.geomspace(R0 / 50.0, R0, points)]
    cache = cache if cache is not None else LMICache()
    located, skipped = _locate(problem, radii, N, cache, known, lab_options)
    if not located:
        raise InfeasibleError(
            "no point of the trade-off curve could be completed ("
            + "; ".join(f"{label}: {reason}" for label, reason in skipped)
            + ")"
        )
    located.sort(key=lambda p: p.beta)
    count = len(located)
    while True:
        _, at, best, note = _front_and_knee(located, rate)
        if at is None:
            label = None if best is None else located[best].label
            return Knee(None, count, tuple(skipped), note, label)
        try:
            return Knee(_certify_knee(located[at], lab_options), count, tuple(skipped))
        except (InfeasibleError, CertificateError, NumericalError) as exc:
            skipped.append((located[at].label, " ".join(str(exc).split())))
            del located[at]


# -- the rate path: the designs ranked by their sampled behaviour -------------------------------------
#: Front points whose knee criterion (:func:`knee_distances`) lies within this of the largest are
#: tied on it; the tie goes to the smaller final error of the sampled runs (then the larger beta).
KNEE_TIE = 0.02


def _sampled_columns(p: TradeoffPoint) -> dict:
    """The sampled behaviour of one row (JSON): hunting runs of how many, final error in counts,
    torque reversals per second, peak torque of the runs, and the runs themselves."""
    return {"hunting_runs": p.hunting_runs, "final_error_counts": p.final_error_counts,
            "reversals_per_second": p.reversals_per_second, "runs_peak_torque": p.runs_peak_torque,
            "sampled_runs": None if p.runs is None else p.runs.to_dict()}  # fmt: skip


def _settles(p: TradeoffPoint) -> bool:
    """Passes the sampled check and does not hunt (verdict "ok": its runs settle, or, not
    simulated, both linear loops are stable)."""
    return p.sampled == "ok"


def _error_key(p: TradeoffPoint) -> float:
    v = p.final_error_counts
    return math.inf if v is None else v


def rank_sampled(
    out: Sequence, rate: float, *, error_text: Callable | None = None, best_hunting: Callable | None = None
) -> tuple[list[int], int | None, int | None, str]:
    """(front, knee, best hunting row, note) at ``rate``: the front among the rows that pass and
    do not hunt; the knee the front point of largest knee criterion, ties (within
    :data:`KNEE_TIE`) to the smaller final error; with no settling row, the passing hunting row
    of the smallest amplitude (then final error) is named instead.

    The rows need ``beta``, ``gamma``, ``label``, ``sampled`` (the verdict word, "ok" when they
    settle) and ``final_error_counts``; ``error_text(row)`` says a row's final error and
    ``best_hunting(rows, at)`` is (index, note) of the best hunting row, or None (default: those
    of the p = 1 :class:`TradeoffPoint`, :func:`_best_hunting`)."""
    error_text = _error_text if error_text is None else error_text
    best_hunting = _best_hunting if best_hunting is None else best_hunting
    eligible = [i for i, p in enumerate(out) if _settles(p)]
    betas, costs = [out[i].beta for i in eligible], [out[i].gamma for i in eligible]
    local = pareto_front(betas, costs)
    front = [eligible[j] for j in local]
    at = f"at {rate:g} Hz"
    if len(front) >= 3:
        dist = knee_distances(betas, costs, local)
        top = float(np.max(dist))
        if top <= 0:
            return (
                front,
                None,
                None,
                f"the front of the designs that settle {at} has no knee (it is straight)",
            )
        tied = [front[j] for j in range(len(front)) if dist[j] >= top - KNEE_TIE]
        knee = min(tied, key=lambda i: (_error_key(out[i]), -out[i].beta))
        return front, knee, None, ""
    if front:
        best = min(front, key=lambda i: (_error_key(out[i]), -out[i].beta))
        return (
            front,
            None,
            None,
            (
                f"only {len(eligible)} design(s) settle {at} (fewer than 3 on the front: no knee); of them "
                f"{out[best].label} has the least final error ({error_text(out[best])})"
            ),
        )
    found = best_hunting(out, at)
    if found is None:
        return front, None, None, f"no design passes the sampled check {at}: none is named"
    return front, None, found[0], found[1]


def _best_hunting(out: Sequence[TradeoffPoint], at: str) -> tuple[int, str] | None:
    """(index, note) of the passing hunting row of the smallest amplitude (then final error, then
    the larger beta); None when no row hunts and passes."""
    hunting = [i for i, p in enumerate(out) if p.sampled == "hunts" and p.runs is not None]
    if not hunting:
        return None
    best = min(hunting, key=lambda i: (out[i].runs.amplitude, _error_key(out[i]), -out[i].beta))
    r = out[best].runs
    return (
        best,
        (
            f"no design settles {at}: every passing one hunts; the best hunting one is {out[best].label} "
            f"(hunts in {r.hunting} of {r.runs} runs, +-{_amount(r.amplitude, r.quantum, _y(out[best]))}, "
            f"{r.reversals_per_second:.3g} {_units(out[best]).force_noun} reversals per second, "
            f"{_error_text(out[best])}; simulated)"
        ),
    )


def _units(p: TradeoffPoint | _Located):
    """The plant's units of a point: its design's, else its sampled runs' (a located point)."""
    from frictobs.model.units import units_of

    design, runs = getattr(p, "design", None), getattr(p, "runs", None)
    if design is not None:
        return units_of(design.plant.units)
    return units_of(None if runs is None else runs.unit_system)


def _y(p: TradeoffPoint) -> str:
    return _units(p).position


def _amount(value: float, quantum: float | None, position: str = "rad") -> str:
    return f"{value:.3g} {position}" if quantum is None else f"{value / quantum:.3g} counts"


def _error_text(p: TradeoffPoint) -> str:
    r = p.runs
    if r is None:
        return "not simulated"
    return f"final error {_amount(r.final_error, r.quantum, _y(p))}"
