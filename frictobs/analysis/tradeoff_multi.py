"""The trade-off curve for p friction elements: decay rate against the pole radius, with its
costs, its Pareto front and its knee.

Each point is one certified design of :func:`frictobs.synthesis.multi.synthesize_multi` (the
diagonal multiplier unless asked otherwise) under a pole radius R (a list, or ``points`` radii
log-spaced from R/50 to ``max_pole_radius``, as for p = 1) and the curve's one gain limit
|K_ij| <= K. For each: beta (certified: (P, Theta) re-checked in numpy by
:func:`frictobs.checks.multi.check_multi`), alpha, the certified 1 % time t_1% = ln(100 alpha)/beta
of eq. (15) (|e(t)| <= |e(0)| / 100 from then on), the noise gain gamma = ||T_w||_inf of
:func:`frictobs.analysis.noise_multi.noise_gain_multi` with each element's gain gamma_i, max |L_ij|
and max |K_ij|.

A point that cannot be completed (no certified rate under its radius, a failed re-check, a noise
gain that double precision cannot bracket) is skipped and said in ``skipped``. The Pareto front
(beta against gamma) and the knee are those of the p = 1 curve, by the same functions
(:func:`frictobs.analysis.tradeoff.pareto_front`, :func:`frictobs.analysis.tradeoff.knee_index`):
the knee is the front's point farthest above the chord through its ends in (log gamma, log beta)
normalised to the unit square; past it, gamma grows faster than beta. Without ``rate`` nothing
here is sampled or simulated: the curve is that of the continuous-time certificates.

With ``rate`` [Hz] (and ``quantize``, encoder counts per revolution of each output), each point
also carries the sampled verdict of its gains with the curve's one N (poles -R/5 (1, 1.2, ...)
with R = ``max_pole_radius``, as p = 1's curve shares one N):
:func:`frictobs.analysis.sampled_multi.sampled_check_multi` (simulated runs, not proven; hunting
runs, final error in counts per output, reversals/s and peak torque per element). The front and
the knee are then those of p = 1's ``tradeoff --rate``, by the same function
(:func:`frictobs.analysis.tradeoff.rank_sampled`): only among the points whose runs settle, ties
of the knee criterion to the least final error; when none settles the best hunting point (the
least final error, then the larger beta) is named instead.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from frictobs._validate import as_count, as_positive
from frictobs.analysis.noise_multi import MultiNoiseGain, noise_gain_multi
from frictobs.analysis.sampled_multi import MultiSampledCheck
from frictobs.analysis.tradeoff import DEFAULT_POINTS, knee_index, pareto_front, rank_sampled
from frictobs.errors import CertificateError, InfeasibleError, InputError, NumericalError
from frictobs.model.multi import MultiPlant
from frictobs.model.multi_units import force_unit, frequency_unit, noise_gain_unit, position_unit
from frictobs.synthesis.multi import MultiDesign, synthesize_multi

__all__ = ["MultiTradeoff", "MultiTradeoffPoint", "csv_columns", "tradeoff_multi"]


@dataclass(frozen=True, eq=False)
class MultiTradeoffPoint:
    """One design of the curve.

    Attributes
    ----------
    label : str
        What it was synthesised under ("R = 41.2").
    radius : float
        Its pole radius R [rad/s].
    max_k : float or None
        The gain limit |K_ij| <= K it shares with the curve.
    beta : float
        Certified decay rate [1/s].
    alpha : float
        Overshoot bound of eq. (15) [-].
    t_1pct : float
        ln(100 alpha) / beta [s].
    noise : MultiNoiseGain
        gamma [rad/s per rad] and the per-element gains.
    max_L, max_K : float
        max |L_ij| and max |K_ij|.
    design : MultiDesign
        The certified design (re-checked).
    max_noise_gain : float or None
        G of a noise-limited point ("G = 100": the fastest design found with gamma <= G, its
        ``radius`` and ``max_k`` the limits it was found under), None for a radius point.
    search_limits : (float or None, float or None)
        The pole radius and gain limit a noise-limited point was searched within.
    check : MultiSampledCheck or None
        The sampled verdict of its gains at the curve's rate (None without a rate).
    """

    label: str
    radius: float
    max_k: float | None
    beta: float
    alpha: float
    t_1pct: float
    noise: MultiNoiseGain
    max_L: float
    max_K: float
    design: MultiDesign
    max_noise_gain: float | None = None
    search_limits: tuple[float | None, float | None] = (None, None)
    check: MultiSampledCheck | None = None

    @property
    def sampled(self) -> str | None:
        """The verdict word of p = 1's rows: "ok" (the runs settle), "hunts" or "diverges"."""
        return None if self.check is None else _VERDICT[self.check.outcome]

    @property
    def hunting_runs(self) -> str | None:
        """``"hunting of runs"`` (``"2/3"``; diverged ones count as not settled, as p = 1)."""
        c = self.check
        return None if c is None else f"{c.hunting + c.diverged}/{c.runs}"

    @property
    def final_error_counts(self) -> float | None:
        """The largest final error over the outputs, in encoder counts (in rad without an
        encoder; inf when every run diverged), the ranking's key."""
        c = self.check
        if c is None:
            return None
        return max(c.final_error if c.final_counts is None else c.final_counts)

    @property
    def gamma(self) -> float:
        return self.noise.gamma

    @property
    def element_gains(self) -> tuple[float, ...]:
        return self.noise.element_gains

    def synthesize_options(self) -> dict[str, float]:
        """The options of ``frictobs synthesize --plant FILE`` (keyword arguments of
        :func:`synthesize_multi`, or of the noise-limited search for a "G = ..." point, with the
        curve's limits it searched within) that reproduce this design's observer."""
        if self.max_noise_gain is None:
            out = {"max_pole_radius": self.radius, "max_k": self.max_k}
        else:
            R, K = self.search_limits
            out = {"max_noise_gain": self.max_noise_gain, "max_pole_radius": R, "max_k": K}
        return {key: value for key, value in out.items() if value is not None}

    def row(self) -> list[Any]:
        """The CSV row (:func:`csv_columns`; the sampled columns when the point has a check)."""
        out = [self.label, self.radius, self.max_k, self.beta, self.alpha, self.t_1pct, self.gamma,
               *self.element_gains, self.max_L, self.max_K]  # fmt: skip
        c = self.check
        if c is not None:
            finals = c.final_error if c.final_counts is None else c.final_counts
            out += [self.sampled, self.hunting_runs, *(_finite(v) for v in finals),
                    *c.reversals_per_second, *c.peak_torque]  # fmt: skip
        return out

    def to_dict(self) -> dict[str, Any]:
        return {
            "label": self.label,
            "radius": self.radius,
            "max_k": self.max_k,
            "beta": self.beta,
            "alpha": self.alpha,
            "t_1pct": self.t_1pct,
            "gamma": self.gamma,
            "element_gains": list(self.element_gains),
            "noise_gain": self.noise.to_dict(),
            "max_L": self.max_L,
            "max_K": self.max_K,
            "max_noise_gain": self.max_noise_gain,
            "design": self.design.to_dict(),
            **({} if self.check is None else self._sampled_dict()),
        }

    def _sampled_dict(self) -> dict[str, Any]:
        c = self.check
        finals = c.final_error if c.final_counts is None else c.final_counts
        return {"sampled": self.sampled, "hunting_runs": self.hunting_runs,
                "final_error_counts": [_finite(v) for v in finals],
                "reversals_per_second": list(c.reversals_per_second), "runs_peak_torque": list(c.peak_torque),
                "sampled_check": c.to_dict()}  # fmt: skip


_VERDICT = {"settles": "ok", "hunts": "hunts", "diverges": "diverges"}


def _finite(v: float) -> float | None:
    return v if math.isfinite(v) else None


def csv_columns(p: int, m: int | None = None) -> tuple[str, ...]:
    """The CSV header of a curve of p elements; with ``m`` (outputs), that of a curve at a rate
    (the sampled columns: final error per output, reversals/s and peak torque per element)."""
    head = ("label", "radius", "max_k", "beta", "alpha", "t_1pct", "gamma",
            *(f"gamma_{i + 1}" for i in range(p)), "max_L", "max_K")  # fmt: skip
    if m is None:
        return head
    return (*head, "sampled", "hunting_runs", *(f"final_error_counts_{i + 1}" for i in range(m)),
            *(f"reversals_per_second_{i + 1}" for i in range(p)),
            *(f"runs_peak_torque_{i + 1}" for i in range(p)))  # fmt: skip


@dataclass(frozen=True, eq=False)
class MultiTradeoff:
    """The curve: ``points`` sorted by beta, the Pareto ``front`` (indices into points, by
    gamma), the ``knee`` (an index into points; None with fewer than three front points or a
    straight front), and ``skipped``: (label, reason) of each point not completed. With a
    ``rate`` (and ``quantize``): the front and knee among the points whose runs settle,
    ``best_hunting`` (an index; when none settles) and ``ranking_note`` (why there is no knee),
    as p = 1's :class:`frictobs.analysis.tradeoff.Tradeoff`; ``N`` the curve's feedback."""

    plant: MultiPlant
    points: tuple[MultiTradeoffPoint, ...]
    front: tuple[int, ...]
    knee: int | None
    skipped: tuple[tuple[str, str], ...] = ()
    rate: float | None = None
    quantize: float | None = None
    best_hunting: int | None = None
    ranking_note: str = ""
    N: np.ndarray | None = None

    @property
    def knee_point(self) -> MultiTradeoffPoint | None:
        return None if self.knee is None else self.points[self.knee]

    def csv_rows(self) -> list[list[Any]]:
        return [p.row() for p in self.points]

    def to_dict(self) -> dict[str, Any]:
        return {
            "plant": self.plant.name,
            "p": self.plant.p,
            "points": [p.to_dict() for p in self.points],
            "front": list(self.front),
            "knee": self.knee,
            "skipped": [{"label": label, "reason": reason} for label, reason in self.skipped],
            "units": {"beta": "1/s", "gamma": noise_gain_unit(self.plant), "t_1pct": "s",
                      "radius": frequency_unit(self.plant)},
            **({} if self.rate is None else {
                "rate": self.rate, "quantize": self.quantize, "best_hunting": self.best_hunting,
                "ranking_note": self.ranking_note, "N": self.N.tolist(),
                "sampled_units": {
                    "rate": "Hz",
                    "final_error_counts": "counts" if self.quantize else position_unit(self.plant),
                    "reversals_per_second": "1/s", "runs_peak_torque": force_unit(self.plant)}}),
        }  # fmt: skip


def _point(plant: MultiPlant, R: float, max_k: float | None, multiplier: str) -> MultiTradeoffPoint:
    design = synthesize_multi(plant, max_pole_radius=R, max_k=max_k, multiplier=multiplier)  # re-checked
    try:
        noise = noise_gain_multi(plant, design.L, design.K)
    except NumericalError as exc:
        raise NumericalError(f"its design is certified at beta = {design.beta:.4g} 1/s, but {exc}") from None
    return _as_point(f"R = {R:.4g}", design, noise, None)


def _as_point(
    label: str, design: MultiDesign, noise: MultiNoiseGain, G: float | None, within: tuple = (None, None)
) -> MultiTradeoffPoint:
    alpha = design.alpha
    return MultiTradeoffPoint(
        label=label, radius=design.max_pole_radius, max_k=design.max_k, beta=design.beta, alpha=alpha,
        t_1pct=math.log(100.0 * alpha) / design.beta, noise=noise, max_L=float(np.max(np.abs(design.L))),
        max_K=float(np.max(np.abs(design.K))), design=design, max_noise_gain=G, search_limits=within,
    )  # fmt: skip


def tradeoff_multi(
    plant: MultiPlant,
    *,
    radii: Sequence[float] | None = None,
    points: int = DEFAULT_POINTS,
    max_pole_radius: float = 100.0,
    max_k: float | None = 1000.0,
    multiplier: str = "diagonal",
    noise_gains: Sequence[float] | None = None,
    rate: float | None = None,
    quantize: float | None = None,
) -> MultiTradeoff:
    """The trade-off curve of a p-element plant (module docstring).

    Parameters
    ----------
    plant : MultiPlant
        The plant with its sector constants.
    radii : sequence of float, optional
        The pole radii R [rad/s] of the points; default ``points`` radii log-spaced from
        ``max_pole_radius`` / 50 to ``max_pole_radius``.
    points : int
        Number of default radii (2 to 200; default 12, as for p = 1).
    max_pole_radius : float
        Top of the default radii [rad/s] (default 100).
    max_k : float or None
        |K_ij| <= max_k for every point (default 1000; None: no gain limit).
    multiplier : {"diagonal", "scalar"}
        The multiplier structure of every synthesis.
    noise_gains : sequence of float, optional
        Noise-gain limits G instead of radii: each point the fastest design found with gamma
        proven <= G within ``max_pole_radius`` and ``max_k``
        (:func:`frictobs.analysis.noise_limit_multi.synthesize_noise_limited_multi`).
    rate : float, optional
        Sample rate [Hz]: each point's sampled verdict, the front and knee among the settling
        points (module docstring). Needs ``max_pole_radius`` (the curve's N).
    quantize : float, optional
        Encoder counts per revolution of each output in the sampled runs (needs ``rate``).

    Returns
    -------
    MultiTradeoff

    Raises
    ------
    InfeasibleError
        No point could be completed.
    InputError
        Bad plant, radii or options.
    """
    if not isinstance(plant, MultiPlant):
        raise InputError(
            f"plant must be a frictobs MultiPlant, received {type(plant).__name__}; "
            "a p = 1 plant's curve is frictobs.analysis.tradeoff.tradeoff"
        )
    points = as_count("points", points, minimum=2, maximum=200)
    if radii is not None and noise_gains is not None:
        raise InputError("give radii or noise_gains, not both")
    sampled = _sampling(plant, rate, quantize, max_pole_radius)
    if noise_gains is not None:
        return _noise_limited_curve(plant, noise_gains, max_pole_radius, max_k, multiplier, sampled)
    if radii is None:
        top = as_positive("max_pole_radius", max_pole_radius)
        radii = [float(v) for v in np.geomspace(top / 50.0, top, points)]
    else:
        radii = [as_positive("radius", v) for v in radii]
        if not radii:
            raise InputError("radii must hold at least one pole radius, received none")
    kmax = None if max_k is None else as_positive("max_k", max_k)
    out: list[MultiTradeoffPoint] = []
    skipped: list[tuple[str, str]] = []
    for R in radii:
        try:
            out.append(_point(plant, R, kmax, multiplier))
        except (InfeasibleError, CertificateError, NumericalError) as exc:
            skipped.append((f"R = {R:.4g}", " ".join(str(exc).split())))
    return _curve(plant, out, skipped, sampled)


def _sampling(plant: MultiPlant, rate: Any, quantize: Any, R: float | None) -> tuple | None:
    """(rate, quantize, N) of a curve at a rate (None without one), checked before any synthesis."""
    from frictobs.analysis.sampled_multi import MAX_SAMPLES
    from frictobs.synthesis.multi_feedback import default_poles_multi, place_multi

    if rate is None:
        if quantize is not None:
            raise InputError("`quantize` describes the sampled measurement: give `rate` too")
        return None
    rate = as_positive("rate", rate)
    if MAX_SAMPLES / rate < 1.0:
        raise InputError(
            f"`rate` = {rate:g} Hz is too high to simulate 1 s within {MAX_SAMPLES:.0e} samples; "
            "the sampled runs need a lower rate"
        )
    quantize = None if quantize is None else as_positive("quantize", quantize)
    if R is None:
        raise InputError("a curve at a rate needs `max_pole_radius` (its N has the poles -R/5 (1, 1.2, ...))")
    R = as_positive("max_pole_radius", R)
    return rate, quantize, place_multi(plant, default_poles_multi(plant.n, R / 5.0)).N


def _checked(point: MultiTradeoffPoint, sampled: tuple) -> MultiTradeoffPoint:
    """The point with its sampled verdict (an InputError of the rate, e.g. an observer inclusion
    not uniquely solvable at it for this design, is raised for the caller to skip the point)."""
    from dataclasses import replace

    from frictobs.analysis.sampled_multi import sampled_check_multi

    rate, quantize, N = sampled
    return replace(point, check=sampled_check_multi(point.design, N, rate=rate, quantize=quantize))


def _curve(
    plant: MultiPlant, out: list[MultiTradeoffPoint], skipped: list[tuple[str, str]], sampled: tuple | None
) -> MultiTradeoff:
    if sampled is not None:
        checked = []
        for point in out:
            try:
                checked.append(_checked(point, sampled))
            except InputError as exc:
                skipped.append((point.label, "at the rate: " + " ".join(str(exc).split())))
        out = checked
    if not out:
        raise InfeasibleError(
            "no point of the trade-off curve could be completed; widen the radii, the noise limits or "
            "`max_k` (" + "; ".join(f"{label}: {reason}" for label, reason in skipped) + ")"
        )
    out.sort(key=lambda p: p.beta)
    betas, gammas = [p.beta for p in out], [p.gamma for p in out]
    if sampled is None:
        front = pareto_front(betas, gammas)
        knee = knee_index(betas, gammas, front)
        return MultiTradeoff(plant, tuple(out), tuple(front), knee, tuple(skipped))
    rate, quantize, N = sampled
    front, knee, best, note = rank_sampled(out, rate, error_text=_error_text, best_hunting=_best_hunting)
    return MultiTradeoff(plant, tuple(out), tuple(front), knee, tuple(skipped), rate=rate, quantize=quantize,
                         best_hunting=best, ranking_note=note, N=N)  # fmt: skip


def _error_text(point: MultiTradeoffPoint) -> str:
    """A row's final error in the ranking's notes: per output, in counts (rad without an encoder)."""
    c = point.check
    if c.final_counts is None:
        return f"final error per output {_list(c.final_error)} rad"
    return f"final error per output {_list(c.final_counts)} counts"


def _list(values: Sequence[float]) -> str:
    return "[" + ", ".join(f"{v:.3g}" for v in values) + "]"


def _best_hunting(out: Sequence[MultiTradeoffPoint], at: str) -> tuple[int, str] | None:
    """(index, note) of the passing hunting point of the least final error (then the larger beta):
    p = 1's rule without the amplitude, which the p-element runs do not measure; None if none."""
    hunting = [i for i, p in enumerate(out) if p.sampled == "hunts"]
    if not hunting:
        return None
    best = min(hunting, key=lambda i: (out[i].final_error_counts, -out[i].beta))
    c = out[best].check
    which = ", ".join(str(i) for i in c.hunting_elements)
    return best, (
        f"no design settles {at}: every passing one hunts; the best hunting one is {out[best].label} "
        f"(hunts in {c.hunting} of {c.runs} runs, element {which}, reversals/s per element "
        f"{_list(c.reversals_per_second)}, {_error_text(out[best])}; simulated)"
    )


def _noise_limited_curve(
    plant: MultiPlant,
    noise_gains: Sequence[float],
    R: float | None,
    max_k: float | None,
    multiplier: str,
    sampled: tuple | None = None,
) -> MultiTradeoff:
    from frictobs.analysis.noise_limit_multi import synthesize_noise_limited_multi

    out: list[MultiTradeoffPoint] = []
    skipped: list[tuple[str, str]] = []
    for value in noise_gains:
        G = as_positive("noise gain", value)
        label = f"G = {G:.4g}"
        try:
            r = synthesize_noise_limited_multi(
                plant, max_noise_gain=G, max_pole_radius=R, max_k=max_k, multiplier=multiplier
            )
        except (InfeasibleError, CertificateError, NumericalError) as exc:
            skipped.append((label, " ".join(str(exc).split())))
            continue
        out.append(_as_point(label, r.design, r.noise, G, (R, max_k)))
    return _curve(plant, out, skipped, sampled)
