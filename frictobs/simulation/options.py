"""Options of a closed-loop simulation, grouped by concern (frozen, validated at construction).

* :class:`Sampling`: how the controller sees the plant (continuous, or sampled with zero-order
  hold; encoder quantisation, gear ratio, measurement noise and its seed).
* :class:`Integrator`: the plant step, the friction step, the backend and the work budget
  (``max_steps``) and divergence bound.
* :class:`Recording`: which samples are kept as time series (at most ``max_samples``).
* :class:`Window`: the final window and the thresholds of the metrics computed in it.
* :class:`Compensation`: the eq. (11) term: on or off, its friction model, and the two lab
  remedies (a gain ``c`` and a velocity dead-zone), both outside Theorem 1's assumptions.
* :class:`Envelope`: the constants alpha, beta of eq. (15) to check the observer error against.

Every bad value raises an :class:`~frictobs.errors.InputError` naming what was received, when
the option is built; the simulation functions take these objects as keywords.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np

from frictobs._validate import as_count, as_finite, as_positive
from frictobs.controller.compensation import remedies
from frictobs.errors import InputError
from frictobs.model.friction import FrictionModel

__all__ = [
    "DEFAULT_DT",
    "DEFAULT_MAX_SAMPLES",
    "DEFAULT_MAX_STEPS",
    "Compensation",
    "Envelope",
    "Integrator",
    "Recording",
    "Sampling",
    "Window",
    "recorded_count",
]

#: Default plant integration step [s] (continuous mode; the largest substep when sampled).
DEFAULT_DT = 1e-4
#: Default work budget: integration steps of one run (about 10 s with the compiled kernel).
DEFAULT_MAX_STEPS = 100_000_000
#: Default recording budget: recorded samples of one run (about 70 MB for n = 2).
DEFAULT_MAX_SAMPLES = 1_000_000

FrictionStep = Literal["implicit", "explicit"]
Backend = Literal["auto", "numba", "python"]


def _set(obj: object, name: str, value: object) -> None:
    object.__setattr__(obj, name, value)


def _seed(value: object) -> int | tuple[int, ...] | None:
    """A noise seed: None, a non-negative integer, or a sequence of them (e.g. (seed, run))."""
    if value is None:
        return None
    items = value if isinstance(value, (tuple, list)) else (value,)
    for v in items:
        as_count("seed", v, minimum=0, what="a sequence of them, or None")
    if isinstance(value, (tuple, list)):
        if not value:
            raise InputError("seed must not be an empty sequence")
        return tuple(int(v) for v in value)
    return int(value)  # type: ignore[arg-type]


@dataclass(frozen=True)
class Sampling:
    """How the controller sees the plant.

    Attributes
    ----------
    rate : float or None
        Sample rate of controller and observer [Hz] (sampled-data mode, zero-order hold; the
        paper's dSPACE: 5000). None: continuous-time controller and observer.
    quantize : float or None
        Encoder counts per revolution (sampled mode; the paper's encoder: 20000 per motor
        revolution). The quantum is ``2 pi / (quantize * gear_ratio)`` in units of y.
    gear_ratio : float
        Encoder-shaft revolutions per revolution of y (default 1: counts per revolution of y).
    noise : float
        Standard deviation of Gaussian measurement noise [units of y] (sampled mode).
    seed : int, sequence of int, or None
        Seed of the noise, ``numpy.random.default_rng(seed)`` (default 0; a sweep passes
        ``(seed, run_index)``; None: not reproducible).
    scheme : {"zoh", "implicit"}
        The sampled controller's step (sampled mode; ignored in continuous time): ``"zoh"``
        (eq. 12 by zero-order hold, eq. 11 at the held state) or ``"implicit"`` (backward Euler
        with the friction estimate solved set-valued at the new friction argument,
        :mod:`frictobs.controller.implicit`); default (None)
        :data:`frictobs.controller.discrete.DEFAULT_SCHEME`.
    units : {"rotary", "linear"}
        The plant's system of units (:mod:`frictobs.model.units`). On a linear axis
        ``quantize`` is counts per metre of y and the quantum ``1 / (quantize * gear_ratio)``
        [m] (:func:`frictobs.model.encoder.encoder_quantum`).
    """

    rate: float | None = None
    quantize: float | None = None
    gear_ratio: float = 1.0
    noise: float = 0.0
    seed: int | tuple[int, ...] | None = 0
    scheme: str | None = None
    units: str = "rotary"

    def __post_init__(self) -> None:
        from frictobs.controller.discrete import DEFAULT_SCHEME, SCHEMES
        from frictobs.model.units import as_units_name

        as_units_name(self.units)

        if self.scheme is None:
            _set(self, "scheme", DEFAULT_SCHEME)
        if self.scheme not in SCHEMES:
            raise InputError(f"scheme must be one of {list(SCHEMES)}, received {self.scheme!r}")
        if self.rate is not None:
            _set(self, "rate", as_positive("rate", self.rate))
        if self.quantize is not None:
            _set(self, "quantize", as_positive("quantize", self.quantize))
        _set(self, "gear_ratio", as_positive("gear_ratio", self.gear_ratio))
        _set(self, "noise", as_positive("noise", self.noise, allow_zero=True))
        _set(self, "seed", _seed(self.seed))
        if self.quantize is not None:
            from frictobs.model.encoder import encoder_quantum

            encoder_quantum(self.quantize, self.gear_ratio, units=self.units)  # at least one count per turn
        if self.rate is None and (self.quantize is not None or self.noise > 0):
            raise InputError(
                "quantize and noise describe the sampled measurement; give a sample rate "
                "(`rate`: Sampling(rate=...)) to use them"
            )

    @property
    def sampled(self) -> bool:
        return self.rate is not None

    def for_units(self, units: str) -> Sampling:
        """These options for a plant in ``units``: the default rotary ones take the plant's
        system (``quantize`` counts per metre on a linear axis); linear options for a rotary
        plant are an :class:`~frictobs.errors.InputError`."""
        if units == self.units:
            return self
        if self.units == "linear":
            raise InputError(
                f"Sampling(units='linear') for a plant in {units} units: the encoder's counts are per "
                "metre of y; give the plant's units, or Sampling() without units"
            )
        return replace(self, units=units)

    @property
    def period(self) -> float | None:
        """Sample period 1 / rate [s] (None in continuous mode)."""
        return None if self.rate is None else 1.0 / self.rate

    @property
    def quantum(self) -> float:
        """Resolution of the measured output [units of y] (0: not quantised)."""
        if self.quantize is None:
            return 0.0
        if self.units == "linear":
            return 1.0 / (self.quantize * self.gear_ratio)
        return 2.0 * math.pi / (self.quantize * self.gear_ratio)


@dataclass(frozen=True)
class Integrator:
    """The time-stepping of the plant.

    Attributes
    ----------
    dt : float
        Plant integration step [s] (default :data:`DEFAULT_DT`); in sampled mode the largest
        substep: the sample period is divided into ``ceil(1 / (rate dt))`` equal substeps.
    friction_step : {"implicit", "explicit"}
        ``"implicit"`` (default): the set-valued step, friction implicit in the new velocity.
        ``"explicit"``: forward Euler with the friction at the old velocity and sign(0) = 0;
        it cannot stick and exists only to show the spurious oscillation of such a step.
    backend : {"auto", "numba", "python"}
        The compiled kernel or its pure-Python twin (same code); "auto" prefers numba.
    max_steps : int
        Work budget: a run that needs more integration steps is refused before it starts
        (default :data:`DEFAULT_MAX_STEPS`, about 10 s with numba; the pure-Python twin is
        about 250 times slower; ``--max-steps``). A batch applies it per member.
    divergence : float
        The run stops as diverged when ``|[x; xh]|_inf`` exceeds ``divergence`` times the
        initial scale (see :func:`frictobs.simulation.simulate`) or is not finite (default 1e6).
    """

    dt: float = DEFAULT_DT
    friction_step: FrictionStep = "implicit"
    backend: Backend = "auto"
    max_steps: int = DEFAULT_MAX_STEPS
    divergence: float = 1e6

    def __post_init__(self) -> None:
        _set(self, "dt", as_positive("dt", self.dt))
        if self.friction_step not in ("implicit", "explicit"):
            raise InputError(
                f"friction_step must be 'implicit' or 'explicit', received {self.friction_step!r}"
            )
        if self.backend not in ("auto", "numba", "python"):
            raise InputError(f"backend must be 'auto', 'numba' or 'python', received {self.backend!r}")
        _set(self, "max_steps", as_count("max_steps", self.max_steps))
        div = as_positive("divergence", self.divergence)
        if div <= 1.0:
            raise InputError(f"divergence must be a factor above 1, received {div}")
        _set(self, "divergence", div)

    @property
    def explicit(self) -> bool:
        return self.friction_step == "explicit"


@dataclass(frozen=True)
class Recording:
    """Which outer steps (samples) are kept as time series; metrics always use every step.

    Attributes
    ----------
    every : int
        Record every ``every``-th sample (and the last one).
    max_samples : int
        Recording budget: when ``every`` would keep more samples, the stride grows until at
        most this many are kept (default :data:`DEFAULT_MAX_SAMPLES`; ``--max-samples``).
    """

    every: int = 1
    max_samples: int = DEFAULT_MAX_SAMPLES

    def __post_init__(self) -> None:
        _set(self, "every", as_count("every", self.every))
        _set(self, "max_samples", as_count("max_samples", self.max_samples, minimum=2))

    def stride(self, K: int) -> int:
        """The recording stride for the outer steps k = 0..K (every stride-th and the last)."""
        stride = self.every
        if recorded_count(K, stride) > self.max_samples:
            stride = max(stride, math.ceil(K / (self.max_samples - 1)))
            while recorded_count(K, stride) > self.max_samples:
                stride += 1
        return stride


def recorded_count(K: int, stride: int) -> int:
    """Samples recorded of k = 0..K: every ``stride``-th one and the last."""
    return K // stride + 1 + (1 if K % stride else 0)


@dataclass(frozen=True)
class Window:
    """The final window and the thresholds of the metrics computed in it.

    Attributes
    ----------
    length : float or None
        Length of the final window [s] (limit cycle, hunting, ``final_window_error``);
        default T / 5.
    settle_fraction : float
        Settling band as a fraction of ``|y(0)|_inf`` (default 2 %).
    oscillation_rtol : float
        A limit cycle needs a half peak-to-peak amplitude of y above
        ``max(oscillation_rtol * max_t |y|_inf, quantum / 2)``: relative to the signal, and to
        the encoder's resolution when quantised (default 1e-6).
    min_reversals : int
        Persistence: a limit cycle or hunting needs at least this many reversals in the
        window and at least half as many in each half of it (default 4), so that a decaying
        transient is not reported.
    """

    length: float | None = None
    settle_fraction: float = 0.02
    oscillation_rtol: float = 1e-6
    min_reversals: int = 4

    def __post_init__(self) -> None:
        if self.length is not None:
            _set(self, "length", as_positive("window", self.length))
        _set(self, "settle_fraction", as_positive("settle_fraction", self.settle_fraction, allow_zero=True))
        _set(self, "oscillation_rtol", as_positive("oscillation_rtol", self.oscillation_rtol))
        _set(self, "min_reversals", as_count("min_reversals", self.min_reversals))


@dataclass(frozen=True)
class Compensation:
    """The compensation term of eq. (10)-(11) and the lab remedies.

    Attributes
    ----------
    enabled : bool
        Apply the compensation (default); False gives ``u = N xh`` with the same observer.
    model : FrictionModel or None
        The compensator's friction model (default: the nominal plant's, see ``model=`` of
        :func:`frictobs.simulation.simulate`); another one studies over- and under-compensation.
    gain : float
        ``c`` in ``u = N xh + c F(v_hat, N xh)``, ``0 < c <= 1`` (default 1, the paper's). A
        remedy against hunting; with ``c < 1`` the compensator is not the plant's friction and
        Theorem 1 (and the eq. (15) envelope) does not apply.
    deadzone : float
        ``V`` [velocity units of E x, rad/s for the arm] >= 0: for ``|v_hat| < V`` the
        compensation takes its value at ``v_hat = 0`` (eq. 11, ``min(|N xh|, Fs) sign(N xh)``)
        instead of ``+-g(v_hat)``, so that an estimate that dithers around zero (an encoder
        count flip moves ``v_hat`` by ``k`` times the quantum) does not flip the torque by
        about ``2 Fs``. Default 0 (the paper's). Outside Theorem 1's assumptions when ``V > 0``.
    """

    enabled: bool = True
    model: FrictionModel | None = None
    gain: float = 1.0
    deadzone: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.enabled, (bool, np.bool_)):
            raise InputError(f"enabled must be True or False, received {self.enabled!r}")
        _set(self, "enabled", bool(self.enabled))
        if self.model is not None and not isinstance(self.model, FrictionModel):
            raise InputError(
                f"the compensator's model must be a FrictionModel or None, received {self.model!r}"
            )
        gain, deadzone = remedies(self.gain, self.deadzone)
        _set(self, "gain", gain)
        _set(self, "deadzone", deadzone)

    @classmethod
    def of(cls, value: Compensation | bool) -> Compensation:
        """``value`` itself, or ``Compensation(enabled=value)`` for a bool."""
        if isinstance(value, Compensation):
            return value
        if isinstance(value, (bool, np.bool_)):
            return cls(enabled=bool(value))
        raise InputError(f"compensation must be a Compensation or a bool, received {value!r}")

    @property
    def remedies(self) -> str:
        """The remedies in use, for reports ("" for the paper's compensation)."""
        parts = []
        if self.enabled and self.gain != 1.0:
            parts.append(f"compensation gain c = {self.gain:g}")
        if self.enabled and self.deadzone > 0.0:
            parts.append(f"velocity dead-zone V = {self.deadzone:g}")
        return ", ".join(parts)


@dataclass(frozen=True)
class Envelope:
    """The eq. (15) bound ``|e(t)| <= alpha |e(0)| exp(-beta t)`` to check along the run.

    Attributes
    ----------
    alpha : float
        Overshoot constant [-] (> 0).
    beta : float
        Decay rate [1/s].
    floor : float
        Absolute slack relative to ``max(|e(0)|, |x0|, |xh0|)``: below it the check is
        rounding, not information (default 1e-9).
    """

    alpha: float
    beta: float
    floor: float = 1e-9

    def __post_init__(self) -> None:
        _set(self, "alpha", as_positive("alpha", self.alpha))
        _set(self, "beta", as_finite("beta", self.beta))
        _set(self, "floor", as_positive("envelope floor", self.floor, allow_zero=True))
