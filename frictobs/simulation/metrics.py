"""Figures of merit of one run: :class:`SimulationMetrics` and its :class:`Hunting` verdict.

The kernel's statistics become these in :mod:`frictobs.simulation._evaluate`; both serialise to
plain JSON (``to_dict``) and print a few bounded-width lines (``summary``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

from frictobs.model.units import ROTARY, Units, units_of
from frictobs.simulation.text import num

__all__ = ["METRIC_UNITS", "Hunting", "SimulationMetrics", "TrackingMetrics", "metric_units"]

#: Units of the metrics (the arm's: y in rad, v in rad/s, u in N m).
METRIC_UNITS = {
    "steady_state_error": "rad", "final_window_error": "rad", "oscillation_amplitude": "rad",
    "oscillation_threshold": "rad", "peak_output": "rad", "band": "rad", "settling_time": "s",
    "rest_time": "s", "oscillation_period": "s", "window": "s", "envelope_time": "s", "diverged_at": "s",
    "peak_torque": "N m", "rms_torque": "N m", "beta": "1/s", "final_velocity": "rad/s",
    "hunting.frequency": "Hz", "hunting.amplitude": "rad", "hunting.amplitude_measured": "rad",
    "hunting.amplitude_counts": "counts", "hunting.torque_amplitude": "N m",
    "hunting.velocity_estimate_amplitude": "rad/s", "peak_torque_demanded": "N m", "time_saturated": "s",
    "torque_limit": "N m", "tracking.max_error": "rad", "tracking.rms_error": "rad",
    "tracking.reversal_error": "rad", "tracking.reversal_window": "s", "tracking.stuck_time": "s",
    "tracking.moving_time": "s",
}  # fmt: skip


def metric_units(units: Units | str | None = None) -> dict[str, str]:
    """:data:`METRIC_UNITS` in the plant's system of units (:mod:`frictobs.model.units`):
    positions in m, velocities in m/s and torques in N for a linear axis."""
    u = units_of(units)
    swap = {ROTARY.position: u.position, ROTARY.velocity: u.velocity, ROTARY.force: u.force}
    return {k: swap.get(v, v) for k, v in METRIC_UNITS.items()}


@dataclass(frozen=True)
class TrackingMetrics:
    """How well a run followed its reference (the position error ``e = p - p_r`` at the samples).

    Measured (simulated), not bounds: over the samples ``t_k < T`` of the run.

    Attributes
    ----------
    reference : str
        The reference followed (its text, e.g. ``scurve:0.5,0.5,2``).
    max_error : float
        ``max_k |e_k|`` [rad].
    rms_error : float
        ``sqrt(mean_k e_k^2)`` [rad].
    reversal_error : float or None
        ``max |e_k|`` within ``reversal_window`` after each sign change of v_r (the quadrant
        glitch) [rad]; None when v_r does not change sign.
    reversals : int
        Sign changes of v_r in the run.
    reversal_window : float
        [s].
    stuck_time : float
        Time the plant was stuck (v = 0) while ``v_r != 0`` [s].
    moving_time : float
        Time with ``v_r != 0`` [s].
    """

    reference: str
    max_error: float
    rms_error: float
    reversal_error: float | None
    reversals: int
    reversal_window: float
    stuck_time: float
    moving_time: float

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def lines(self, *, units: Units = ROTARY) -> list[str]:
        """Readable lines (simulated figures), positions in ``units``."""
        y = units.position
        rev = (
            "no velocity reversal"
            if self.reversal_error is None
            else f"{num(self.reversal_error, '.3e')} {y} (max |e| within {num(self.reversal_window)} s after "
            f"each of {self.reversals} reversals of v_r)"
        )
        return [
            f"tracking {self.reference} (simulated):",
            f"  error max / RMS           {num(self.max_error, '.3e')} / {num(self.rms_error, '.3e')} {y}",
            f"  error at reversals        {rev}",
            f"  stuck while v_r != 0      {num(self.stuck_time)} s of {num(self.moving_time)} s",
        ]


@dataclass(frozen=True)
class Hunting:
    """Hunting in the final window: the torque keeps reversing while the position follows.

    The verdict ``hunting`` needs at least ``min_reversals`` sign reversals of the applied
    torque u in the final window, and at least half as many in each half of it (persistent,
    not a decaying transient), and that the position follows: the encoder count changes as
    persistently (quantised), or y oscillates above the limit-cycle threshold (relative to the
    signal and the quantum, see ``SimulationMetrics.oscillation_threshold``).

    Attributes
    ----------
    hunting : bool
    torque_reversals : int
        Sign reversals of u in the final window.
    velocity_estimate_crossings : int
        Zero crossings of v_hat (the argument of eq. 11) in the window.
    encoder_flips : int or None
        Samples in the window at which the measured count changed (None: not quantised).
    counts_visited : int or None
        Distinct counts between the window's smallest and largest measurement.
    frequency : float or None
        Torque reversals per second / 2 in the window [Hz] (None with fewer than 2).
    amplitude : float
        Half peak-to-peak of the true y in the window [rad].
    amplitude_measured : float
        Half peak-to-peak of the measured y (noise, counts) in the window [rad].
    amplitude_counts : float or None
        ``amplitude_measured`` in encoder counts.
    torque_amplitude : float
        Half peak-to-peak of u in the window [N m].
    velocity_estimate_amplitude : float
        Half peak-to-peak of v_hat in the window [rad/s].
    """

    hunting: bool
    torque_reversals: int
    velocity_estimate_crossings: int
    encoder_flips: int | None
    counts_visited: int | None
    frequency: float | None
    amplitude: float
    amplitude_measured: float
    amplitude_counts: float | None
    torque_amplitude: float
    velocity_estimate_amplitude: float

    def summary(self, window: float, *, units: Units = ROTARY) -> str:
        """One line (in ``units``)."""
        u = units
        head = "YES" if self.hunting else "no"
        freq = "" if self.frequency is None else f" ({num(self.frequency)} Hz)"
        text = (
            f"{head}: {u.force_noun} reverses sign {self.torque_reversals} times in the last {num(window)} s"
            f"{freq}, "
            f"+-{num(self.torque_amplitude)} {u.force}; v_hat +-{num(self.velocity_estimate_amplitude)} "
            f"{u.velocity}"
        )
        if self.encoder_flips is not None:
            text += (
                f"; encoder count changes {self.encoder_flips} times over {self.counts_visited} counts "
                f"(+-{num(self.amplitude_counts)} count)"
            )
        return text + f"; position +-{num(self.amplitude)} {u.position}"


@dataclass(frozen=True)
class SimulationMetrics:
    """Figures of merit of one closed-loop run (units of the arm: rad, rad/s, N m, s).

    Attributes
    ----------
    steady_state_error : float
        ``|y(T)|_inf`` [rad].
    final_window_error : float
        ``max |y|_inf`` over the final window [rad].
    settling_time : float or None
        First sample time after which ``|y|_inf`` stays within ``band`` [s]; None if outside
        the band at the end.
    band : float
        Settling band, ``settle_fraction * |y(0)|_inf`` [rad].
    at_rest : bool
        The plant is in the stick mode at the end (v = 0 exactly, held by the set-valued
        friction); a plant still sliding is not at rest however slowly, see ``final_velocity``.
    rest_time : float or None
        When at rest: time of the last slide-to-stick transition [s] (0 if it never moved).
    final_velocity : float
        Plant velocity ``E x(T)`` [rad/s].
    peak_torque, rms_torque : float
        ``max |u|`` and ``sqrt(mean u^2)`` of the applied input [N m].
    peak_output : float
        ``max |y|_inf`` over the run [rad] (the signal's scale).
    transitions, stick_events, slip_events : int
        Stick/slip transitions in total, slide-to-stick and stick-to-slide.
    limit_cycle : bool
        A persistent oscillation of y in the final window: at least ``min_reversals``
        reversals of the sliding direction (and half as many in each half of the window), a
        half peak-to-peak amplitude in the last half above ``oscillation_threshold`` and not
        below half that of the first half.
    oscillation_amplitude : float
        Half peak-to-peak of y in the last half of the final window [rad].
    oscillation_threshold : float
        ``max(oscillation_rtol * peak_output, quantum / 2)`` [rad].
    oscillation_period : float or None
        Mean period from the reversals of the sliding direction in the window [s].
    reversals_in_window, transitions_in_window : int
        Sliding-direction reversals and stick/slip transitions in the final window.
    window : float
        Length of the final window [s].
    hunting : Hunting
    envelope_ratio : float or None
        ``max_t |e(t)| / (alpha |e(0)| exp(-beta t) + atol)`` on the sample grid (eq. 15),
        when checked (see ``envelope_not_checked``); <= 1 means inside.
    envelope_ok : bool or None
    envelope_time : float or None
        Time of the largest ratio [s].
    alpha, beta : float or None
        Envelope constants given (alpha [-], beta [1/s]).
    envelope_not_checked : str
        Why the envelope was not checked although given ("" otherwise).
    newton_max_iterations, newton_failures : int
        Most Newton iterations of one slide step; steps that missed the tolerance.
    steps : int
        Integration steps taken.
    diverged : bool
        The state left the divergence bound (or was not finite) and the run stopped.
    diverged_at : float or None
        Time at which it did [s].
    torque_limit : (lo, hi) or None
        The drive's torque limit of the run [N m] (:mod:`frictobs.controller.saturation`).
    peak_torque_demanded : float
        ``max |u|`` the controller demanded before the limit [N m] (``peak_torque`` is applied).
    time_saturated : float
        Time during which the demand was beyond the limit [s] (0: never saturated).
    tracking : TrackingMetrics or None
        A run that followed a reference: its tracking figures (None: regulation to the origin).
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
    peak_output: float
    transitions: int
    stick_events: int
    slip_events: int
    limit_cycle: bool
    oscillation_amplitude: float
    oscillation_threshold: float
    oscillation_period: float | None
    reversals_in_window: int
    transitions_in_window: int
    window: float
    hunting: Hunting
    envelope_ratio: float | None
    envelope_ok: bool | None
    envelope_time: float | None
    alpha: float | None
    beta: float | None
    envelope_not_checked: str
    newton_max_iterations: int
    newton_failures: int
    steps: int
    diverged: bool
    diverged_at: float | None
    torque_limit: tuple[float, float] | None = None
    peak_torque_demanded: float = 0.0
    time_saturated: float = 0.0
    tracking: TrackingMetrics | None = None

    @property
    def saturated(self) -> bool:
        """The drive saturated at some sample of the run."""
        return self.time_saturated > 0.0

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON dictionary (units in :data:`METRIC_UNITS`; ``hunting`` nested)."""
        return asdict(self)

    def summary(self, *, units: Units | str | None = None) -> str:
        """A few human-readable lines, every number of bounded width, in the plant's ``units``
        (:mod:`frictobs.model.units`; default rotary: rad, rad/s, N m)."""
        u = units_of(units)
        if self.diverged:
            return (
                f"DIVERGED at t = {num(self.diverged_at)} s: the state left the divergence bound; "
                "the run stopped (check that A + B N is Hurwitz, Theorem 2, and the gains)"
            )
        rest = (
            f"yes, stuck since t = {num(self.rest_time)} s"
            if self.at_rest
            else f"no, sliding at T with velocity {num(self.final_velocity, '+.3e')} {u.velocity}"
        )
        if self.limit_cycle:
            period = "" if self.oscillation_period is None else f", period {num(self.oscillation_period)} s"
            lc = f"YES, amplitude {num(self.oscillation_amplitude, '.3e')} {u.position}{period}"
        else:
            lc = (
                f"no (amplitude {num(self.oscillation_amplitude, '.3e')} {u.position} in the final window, "
                f"threshold {num(self.oscillation_threshold, '.3e')} {u.position})"
            )
        regulation = [
            f"steady-state error |y(T)|   {num(self.steady_state_error, '.3e')} {u.position}",
            f"settling time ({num(self.band)} band)  "
            + ("not settled" if self.settling_time is None else f"{num(self.settling_time)} s"),
        ]
        lines = [
            *(regulation if self.tracking is None else []),  # both measure y against the origin
            f"at rest                     {rest}",
            f"peak / RMS {u.force_noun:<17}{num(self.peak_torque)} / {num(self.rms_torque)} {u.force}",
            *(
                [
                    f"{u.force_noun + ' limit':<28}SATURATED for {num(self.time_saturated)} s (peak demanded "
                    f"{num(self.peak_torque_demanded)} {u.force}, limit [{num(self.torque_limit[0])}, "
                    f"{num(self.torque_limit[1])}] {u.force})"
                ]
                if self.saturated
                else []
            ),
            f"stick/slip transitions      {self.transitions} "
            f"({self.stick_events} stick, {self.slip_events} slip)",
            f"limit cycle                 {lc}",
            f"hunting                     {self.hunting.summary(self.window, units=u)}",
        ]
        if self.tracking is not None:
            lines.extend(self.tracking.lines(units=u))
        if self.envelope_ratio is not None:
            lines.append(
                f"observer envelope (eq. 15)  max |e|/bound = {num(self.envelope_ratio)} "
                + ("inside" if self.envelope_ok else "VIOLATED")
                + f" (alpha {num(self.alpha)}, beta {num(self.beta)} 1/s)"
            )
        return "\n".join(lines)
