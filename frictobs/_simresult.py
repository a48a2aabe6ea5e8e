"""Results of the closed-loop simulation (:mod:`frictobs.simulate`): set-up, metrics, series.

:class:`SimulationSetup` records what was simulated, :class:`SimulationMetrics` the figures of
merit of one run (steady-state error, rest, stick/slip, limit cycle, the eq. (15) envelope),
:class:`SimulationResult` the time series of eq. (9)-(12) with both, and :class:`BatchResult`
the metrics of many runs that differ in the plant's friction. All serialise to plain JSON
(``to_dict``); a result's series also to CSV.
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import InputError
from .friction import FrictionModel

__all__ = ["BatchResult", "SimulationMetrics", "SimulationResult", "SimulationSetup"]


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
        The plant is in the stick mode at the end: v = 0 exactly, the set-valued friction
        (Remark 2) holds it. A plant that is still sliding is not at rest however slowly it
        moves; see ``final_velocity``.
    rest_time : float or None
        When at rest: time of the last slide-to-stick transition [s] (0 if it never moved).
    final_velocity : float
        Plant velocity ``E x(T)`` [rad/s]: 0 when at rest, otherwise the velocity with which
        the plant still slides (creeps) at the end. Fig. 4 with exact compensation reaches the
        set-point sliding, like the linear loop, and ends at |x1| ~ 1e-16 rad with a velocity
        of ~1e-16 rad/s whose sign, and whether the arm is stuck instead, rounding decides: at
        rest the compensation for a v_hat of either sign is about +-Fs, the stiction limit.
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
    final_velocity: float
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
            + (
                f"yes, stuck since t = {self.rest_time:.4f} s"
                if self.at_rest
                else f"no, sliding at T with velocity {self.final_velocity:+.3e} rad/s"
            ),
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
