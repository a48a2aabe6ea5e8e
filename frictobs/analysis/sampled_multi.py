"""A p-element design at a sample rate: the verdict of its simulated runs (simulated, not proven).

The sampled controller of :mod:`frictobs.controller.multi` (the implicit scheme, the only one
for p > 1) runs at ``rate`` against the plant's own frictions, with the encoders of
``quantize`` when given, from the starts of :data:`START_OUTPUTS` (every measured output
displaced by the same y(0), the state ``pinv(C) y(0)`` at rest, the estimate at 1.5 / 1.57 of
it, as p = 1's Fig. 4 start). As for p = 1's implicit scheme
(:mod:`frictobs.analysis.sampled`) its simulated runs decide: the verdict is **diverges** (a
run left the divergence bound, kept growing beyond max(:data:`GROWN` times its start, a few
encoder counts) or ended past twice the largest start: :mod:`frictobs.analysis.growth`, the
rule of p = 1), **hunts** (a
run's element keeps reversing its sliding direction in the final window: bounded, it passes
with the amplitude and reversals per second said) or **settles**.

What is proven at the rate is said elsewhere and not here: the controller is built only where
its observer's inclusion is uniquely solvable (kappa < 1,
:func:`frictobs.controller.multi.inclusion_constants`); the envelope of the observer error is
proven only for a plant stepped like the observer (:mod:`frictobs.simulation.multi`). Nothing
in this verdict is a bound: it is what the runs did.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from frictobs._validate import as_positive
from frictobs.analysis.growth import GROWN, growth_of, rule_text
from frictobs.errors import InputError
from frictobs.model.multi_units import position_unit as _position_unit

__all__ = ["GROWN", "MAX_SAMPLES", "RUN_T", "START_OUTPUTS", "MultiSampledCheck", "sampled_check_multi"]

#: y(0) of every measured output in the three runs [rad] (p = 1's starts).
START_OUTPUTS = (-1.57, 0.5, -0.05)
_XHAT_FRACTION = 1.5 / 1.57
#: Duration of each run [s] (Fig. 4's), shortened to at most MAX_SAMPLES samples.
RUN_T = 10.0
MAX_SAMPLES = 1_000_000
#: The largest plant step [s]: the sample period is cut into ceil(Ts / MAX_DT) plant steps.
MAX_DT = 1e-4

Outcome = Literal["settles", "hunts", "diverges"]


@dataclass(frozen=True)
class MultiSampledCheck:
    """The simulated runs of a p-element design at a rate (module docstring).

    Attributes
    ----------
    rate : float
        Sample rate [Hz].
    quantum : float or None
        One encoder count [rad] (None: exact measurements).
    outcome : {"settles", "hunts", "diverges"}
        What the runs did.
    runs, diverged, hunting : int
        Runs simulated; those that diverged or grew; those (not grown) in which an element hunts.
    T, dt : float
        Duration of each run and the plant step [s].
    starts : tuple of float
        y(0) of every output in each run [rad].
    final_error : tuple of float
        Per output, the largest |y_i(T)| over the runs that did not grow [rad] (inf: none).
    reversals_per_second : tuple of float
        Per element, the most reversals of its sliding direction per second in a final window [1/s].
    peak_torque : tuple of float
        Per element, the largest |u_i| over the runs [N m].
    hunting_elements : tuple of int
        The elements (1-based) that hunt in some run.
    kappa_observer : float
        The controller's Gauss-Seidel contraction factor at the rate (< 1).
    position_unit : str
        The unit of y, of the starts, the quantum and the final errors ("rad", "m", or
        "units of y" for outputs of both systems; :func:`frictobs.model.multi_units.position_unit`).
    force_units : tuple of str
        The unit of each element's torque or force ("N m" or "N"); the units of ``peak_torque``.
    actuated : tuple of bool
        Which elements have an input (:attr:`MultiPlant.actuated`); an element without one has no
        torque (its ``peak_torque`` is None in the JSON, "none" in the text).
    """

    rate: float
    quantum: float | None
    outcome: Outcome
    runs: int
    diverged: int
    hunting: int
    T: float
    dt: float
    starts: tuple[float, ...]
    final_error: tuple[float, ...]
    reversals_per_second: tuple[float, ...]
    peak_torque: tuple[float, ...]
    hunting_elements: tuple[int, ...]
    kappa_observer: float
    position_unit: str = "rad"
    force_units: tuple[str, ...] = ()
    actuated: tuple[bool, ...] = ()

    @property
    def passed(self) -> bool:
        """No run diverged (a hunting one passes, with a warning: as p = 1)."""
        return self.outcome != "diverges"

    @property
    def final_counts(self) -> tuple[float, ...] | None:
        """``final_error`` in encoder counts (None without an encoder)."""
        return None if self.quantum is None else tuple(e / self.quantum for e in self.final_error)

    def _errors(self) -> str:
        if self.quantum is None:
            return "[" + ", ".join(f"{e:.3g}" for e in self.final_error) + f"] {self.position_unit}"
        return "[" + ", ".join(f"{c:.3g}" for c in self.final_counts) + "] counts"

    def describe(self) -> str:
        """One clause: simulated, how many runs from where, what they did."""
        starts = ", ".join(f"{y:g}" for y in self.starts)
        head = (
            f"simulated {self.runs} runs of {self.T:g} s from y(0) = {starts} {self.position_unit} "
            "(every output)"
        )
        if self.outcome == "diverges":
            return f"{head}: {self.diverged} diverged (or {rule_text(encoder=self.quantum is not None)})"
        tail = (
            f"final error per output <= {self._errors()}, peak {self._force_noun} per element "
            f"{self._forces()}, reversals/s per element "
            "[" + ", ".join(f"{r:.3g}" for r in self.reversals_per_second) + "]"
        )
        if self.outcome == "hunts":
            which = ", ".join(str(i) for i in self.hunting_elements)
            return f"{head}: {self.hunting} of them hunt (element {which}), bounded; {tail}"
        return f"{head}: all settle without hunting, {tail}"

    @property
    def _force_noun(self) -> str:
        units = set(self.force_units) or {"N m"}
        return "torque" if units == {"N m"} else ("force" if units == {"N"} else "torque/force")

    def _forces(self) -> str:
        units = self.force_units or ("N m",) * len(self.peak_torque)
        act = self.actuated or (True,) * len(self.peak_torque)
        shared = len(set(units)) == 1
        parts = [
            (f"{u:.3g}" if shared else f"{u:.3g} {w}") if a else "none (no actuator)"
            for u, w, a in zip(self.peak_torque, units, act, strict=True)
        ]
        return "[" + ", ".join(parts) + "]" + (f" {units[0]}" if shared else "")

    def verdict_line(self) -> str:
        """The verdict with its rate and scheme, labelled as simulated."""
        word = {"settles": "OK", "hunts": "HUNTS (passes, bounded)", "diverges": "DIVERGES"}[self.outcome]
        enc = "" if self.quantum is None else f", quantum {self.quantum:.4g} {self.position_unit}"
        return (
            f"{word} at {self.rate:g} Hz, implicit scheme{enc}: its simulated runs decide (not proven); "
            f"{self.describe()}"
        )

    def to_dict(self) -> dict[str, Any]:
        out = {k: getattr(self, k) for k in self.__dataclass_fields__}
        for k in ("starts", "final_error", "reversals_per_second", "peak_torque", "hunting_elements"):
            out[k] = list(out[k])
        out["final_error"] = [e if math.isfinite(e) else None for e in self.final_error]
        out["final_counts"] = None if self.final_counts is None else [
            c if math.isfinite(c) else None for c in self.final_counts]  # fmt: skip
        out["passed"] = self.passed
        act = self.actuated or (True,) * len(self.peak_torque)
        out["peak_torque"] = [u if a else None for u, a in zip(self.peak_torque, act, strict=True)]
        out["actuated"] = list(act)
        out["simulated"] = True
        forces = list(self.force_units) or ["N m"] * len(self.peak_torque)
        out["force_units"] = forces
        out["units"] = {"rate": "Hz", "quantum": self.position_unit, "T": "s", "dt": "s",
                        "starts": self.position_unit, "final_error": self.position_unit,
                        "reversals_per_second": "1/s",
                        "peak_torque": forces[0] if len(set(forces)) == 1 else "force_units"}  # fmt: skip
        return out


def _grew(r: Any, start: float, largest: float, quantize: float | None) -> bool:
    """The run left the divergence bound, or kept growing (:func:`frictobs.analysis.growth.growth_of`
    on the measurements y_k the controller received, one per sample)."""
    if r.diverged_at is not None:
        return True
    t = np.arange(r.sample_y.shape[0]) / r.rate
    q = r.quantum if quantize is not None else None
    return growth_of(t, r.sample_y, start=start, largest_start=largest, quantum=q).grew


def sampled_check_multi(
    design: Any,
    N: Any,
    *,
    rate: float,
    quantize: float | None = None,
    max_torque: Any = None,
    starts: tuple[float, ...] = START_OUTPUTS,
    backend: str | None = None,
) -> MultiSampledCheck:
    """The runs of ``design`` with feedback ``N`` at ``rate`` (module docstring).

    Parameters
    ----------
    design : MultiDesign
        A p-element design (:func:`frictobs.synthesis.multi.synthesize_multi`), its plant with
        frictions.
    N : (p, n) array or MultiFeedback
        State feedback.
    rate : float
        Sample rate [Hz].
    quantize : float, optional
        Encoder counts per revolution of each output.
    max_torque : None, float or p entries
        Torque limit per element (:func:`frictobs.controller.multi.element_limits`).
    starts : tuple of float
        y(0) of every output, one run each [rad].
    backend : {"numba", "python"}, optional
        The simulation kernel.

    Raises
    ------
    InputError
        Bad arguments, a rate too high to simulate 1 s within MAX_SAMPLES samples, or one at
        which the controller's inclusion is not proven uniquely solvable.
    """
    from frictobs.simulation.multi import simulate_multi

    rate = as_positive("rate", rate)
    T = min(RUN_T, MAX_SAMPLES / rate)
    if T < 1.0:
        raise InputError(
            f"`rate` = {rate:g} Hz is too high to simulate 1 s within {MAX_SAMPLES:.0e} samples; "
            "the sampled runs need a lower rate"
        )
    if not starts:
        raise InputError("starts must hold at least one y(0)")
    Ts = 1.0 / rate
    dt = Ts / math.ceil(Ts / MAX_DT * (1.0 - 1e-12))
    plant = design.plant
    d = np.linalg.pinv(plant.C) @ np.ones(plant.m)  # every output at 1, the velocities at 0
    starts = tuple(float(s) for s in starts)
    run = dict(t_end=T, dt=dt, rate=rate, quantize=quantize, max_torque=max_torque,
               record_every=max(1, round(T / dt)), backend=backend)  # fmt: skip
    results = [simulate_multi(design, N, x0=y0 * d, xh0=_XHAT_FRACTION * y0 * d, **run) for y0 in starts]
    big = max(abs(y) for y in starts)
    grown = [_grew(r, y0, big, quantize) for r, y0 in zip(results, starts, strict=True)]
    settled = [r for r, g in zip(results, grown, strict=True) if not g]
    hunting = [r for r in settled if any(el.hunting for el in r.elements)]
    outcome: Outcome = "diverges" if any(grown) else ("hunts" if hunting else "settles")
    p, m = plant.p, plant.m
    first = results[0]

    def per(values: Any) -> tuple[float, ...]:
        return tuple(float(v) for v in values)

    return MultiSampledCheck(
        rate=rate, quantum=first.quantum if quantize is not None else None, outcome=outcome,
        runs=len(results), diverged=sum(grown), hunting=len(hunting), T=first.t_end, dt=dt, starts=starts,
        final_error=per(max((abs(r.final_output[i]) for r in settled), default=math.inf) for i in range(m)),
        reversals_per_second=per(max(r.elements[i].reversals_per_second for r in results) for i in range(p)),
        peak_torque=per(max(r.elements[i].peak_torque for r in results) for i in range(p)),
        hunting_elements=tuple(i + 1 for i in range(p) if any(r.elements[i].hunting for r in settled)),
        kappa_observer=first.kappa_observer, position_unit=_position_unit(plant),
        force_units=tuple(u.force for u in plant.element_units), actuated=tuple(plant.actuated),
    )  # fmt: skip
