"""A design in the lab: its noise gain, the noise it puts on the friction argument at a sample
rate with a given encoder, and whether it survives being sampled at that rate.

:func:`lab_report` gathers :func:`frictobs.analysis.noise.noise_gain` (always), the predicted RMS of
s = E x - z for the encoder's quantisation treated as white noise of one count, variance
q^2 / 12 with q = 2 pi / (counts * gear_ratio) (:func:`frictobs.analysis.noise.noise_rms`, with
``rate`` and ``quantize``), and the sampled-data check (:func:`frictobs.analysis.sampled.sampled_check`,
with ``rate``). The white-noise model is exact for dithered quantisation and for noise; while
the arm hunts, the encoder toggles between two counts and the quantisation error is larger
than the model's (see the README).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from frictobs._validate import as_positive
from frictobs.analysis.noise import NoiseGain, NoiseRMS, noise_gain, noise_rms
from frictobs.analysis.sampled import SampledCheck, sampled_check
from frictobs.controller.discrete import DEFAULT_SCHEME
from frictobs.model.encoder import encoder_quantum
from frictobs.model.problem import Gains, Problem
from frictobs.model.units import ROTARY, Units

__all__ = ["LabReport", "encoder_quantum", "lab_report"]


@dataclass(frozen=True)
class LabReport:
    """Noise gain, predicted noise RMS and sampled-data check of one set of gains.

    Attributes
    ----------
    noise : NoiseGain
        gamma = ||T_w||_inf [rad/s per rad].
    rms : NoiseRMS or None
        Predicted RMS of s for one count of white noise at the rate (with rate and quantize), in
        the ZOH controller's linear sampled loop; the line says so for another scheme (the
        implicit scheme's RMS is not computed: simulated, Table II at 5 kHz, it is about 1.44
        times this prediction).
    sampled : SampledCheck or None
        The sampled-data check (with rate and N).
    quantum : float or None
        One count [rad] (with quantize).
    """

    noise: NoiseGain
    rms: NoiseRMS | None
    sampled: SampledCheck | None
    quantum: float | None

    def lines(self, *, units: Units = ROTARY) -> list[str]:
        """Readable lines, each starting with a label of the synthesize summary's width (in
        ``units``)."""
        ng, u = self.noise, units
        where = (
            "the feedthrough |k|, approached at high frequency"
            if math.isinf(ng.frequency)
            else f"peak at {ng.frequency:.4g} {u.frequency}; |k| = {ng.feedthrough:.6g}"
        )
        if ng.upper > ng.gamma * (1.0 + 1e-6):  # the six digits below are not all proven
            where += f"; proven below {ng.upper:.6g}, double precision cannot decide closer"
        out = [f"  noise gain   gamma = {ng.gamma:.6g} {u.velocity} per {u.position} ({where})"]
        if self.rms is not None:
            r = self.rms
            grows = "unbounded (the linear loop at the slope lambda grows)"
            value = grows if math.isinf(r.rms) else f"{r.rms:.4g} {u.velocity}"
            scope = ""
            if self.sampled is not None and self.sampled.scheme != "zoh":
                scope = f"; the ZOH controller's loop: not known for the {self.sampled.scheme} scheme"
            out.append(
                f"  noise RMS    s = E x - z: {value} for one count of white noise ({self.quantum:.4g} "
                f"{u.position}) "
                f"at {r.rate:g} Hz (|k| sigma alone: {r.feedthrough:.4g}{scope})"
            )
        if self.sampled is not None:
            out.append(f"  sampled      {self.sampled.verdict.upper()} {self.sampled.describe(units=u)}")
        return out

    def to_dict(self, *, units: Units = ROTARY) -> dict:
        """Plain JSON; the unit tables in ``units`` (the plant's)."""
        out = {
            "noise_gain": self.noise.to_dict(),
            # the prediction is the ZOH controller's linear loop, whatever scheme the runs used
            "noise_rms": None if self.rms is None else {**self.rms.to_dict(), "controller_scheme": "zoh"},
            "sampled": None if self.sampled is None else self.sampled.to_dict(),
            "quantum": self.quantum,
        }
        if units.system != "rotary":
            y, v, w = units.position, units.velocity, units.frequency
            out["noise_gain"]["units"] = {"gamma": f"{v} per {y}", "frequency": w}
            if out["noise_rms"] is not None:
                out["noise_rms"]["units"].update(rms=v, feedthrough=v, sigma=y)
        return out


def lab_report(
    problem: Problem,
    gains: Gains,
    *,
    rate: float | None = None,
    quantize: float | None = None,
    gear_ratio: float = 1.0,
    scheme: str = DEFAULT_SCHEME,
) -> LabReport:
    """The lab figures of ``gains`` (module docstring); rate [Hz], quantize [counts per
    revolution of the measured coordinate, times ``gear_ratio``]; ``scheme`` the sampled
    controller's step of the check's simulated runs."""
    gear_ratio = as_positive("gear_ratio", gear_ratio)  # refused even without quantize
    q = None if quantize is None else encoder_quantum(quantize, gear_ratio, units=problem.plant.units)
    rms = None
    check = None
    if rate is not None and gains.N is not None:
        check = sampled_check(
            problem, gains, rate=rate, quantize=quantize, gear_ratio=gear_ratio, scheme=scheme
        )
        if q is not None:
            rms = noise_rms(problem, gains, rate=rate, sigma=q / math.sqrt(12.0))
    return LabReport(noise=noise_gain(problem, gains), rms=rms, sampled=check, quantum=q)
