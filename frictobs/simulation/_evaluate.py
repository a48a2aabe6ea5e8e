"""Metrics of a run from the kernel's statistics: rest, settling, limit cycle, hunting, envelope.

The kernel accumulates its statistics by name (:class:`~frictobs.simulation._layout.Stats`)
and the ranges of y, of the measurement, of u and of v_hat in the final window; this module
turns them and the final state into :class:`~frictobs.simulation.metrics.SimulationMetrics`.

Thresholds are relative, never absolute: a limit cycle needs a half peak-to-peak amplitude of
y above ``max(oscillation_rtol * max_t |y|, quantum / 2)`` (an oscillation the encoder cannot
resolve is not a position limit cycle), and hunting needs the torque to keep reversing sign
*and* the position to follow, either by encoder counts that change as often or by an
oscillation of y above that threshold.
"""

from __future__ import annotations

import math

import numpy as np

from frictobs.simulation._layout import (
    RG_Y1_MAX,
    RG_Y1_MIN,
    RG_Y2_MAX,
    RG_Y2_MIN,
    RG_YM_MAX,
    RG_YM_MIN,
    Stats,
)
from frictobs.simulation._prepare import Prepared
from frictobs.simulation.metrics import Hunting, SimulationMetrics, TrackingMetrics
from frictobs.simulation.options import Window

__all__ = ["metrics"]


def _half_range(lo: list[float], hi: list[float]) -> float:
    """max over outputs of (hi - lo) / 2, 0 when the range is empty (rows of ``ranges`` as
    lists: a few floats per member, cheaper in plain Python than in numpy)."""
    d = [b - a for a, b in zip(lo, hi, strict=True)]
    d = [v for v in d if math.isfinite(v)]
    return max(d) / 2.0 if d else 0.0


def _persistent(total: float, second: float, need: int) -> bool:
    """At least ``need`` events in the window and at least half as many in each half of it."""
    each = math.ceil(need / 2)
    return total >= need and second >= each and total - second >= each


def _hunting(p: Prepared, s: Stats, ranges: list[list[float]], window: Window, threshold: float) -> Hunting:
    q = p.loop.q
    need = window.min_reversals
    amplitude = _half_range(ranges[RG_Y1_MIN], ranges[RG_Y1_MAX])
    amplitude = max(amplitude, _half_range(ranges[RG_Y2_MIN], ranges[RG_Y2_MAX]))
    measured = _half_range(ranges[RG_YM_MIN], ranges[RG_YM_MAX])
    rev = int(s.w_u_rev)
    frequency = None
    if rev >= 2 and s.w_u_t_last > s.w_u_t_first:
        frequency = (rev - 1) / (2.0 * (s.w_u_t_last - s.w_u_t_first))
    flips = counts = amp_counts = None
    if q > 0:
        flips = int(s.w_flips)
        d = [b - a for a, b in zip(ranges[RG_YM_MIN], ranges[RG_YM_MAX], strict=True)]
        d = [v for v in d if math.isfinite(v)]
        counts = round(max(d) / q) + 1 if d else 0
        amp_counts = measured / q
    torque = _persistent(s.w_u_rev, s.w_u_rev2, need)
    follows = (flips is not None and _persistent(s.w_flips, s.w_flips2, need)) or amplitude > threshold
    torque_amp = (s.w_u_max - s.w_u_min) / 2.0 if math.isfinite(s.w_u_max - s.w_u_min) else 0.0
    vh_amp = (s.w_vh_max - s.w_vh_min) / 2.0 if math.isfinite(s.w_vh_max - s.w_vh_min) else 0.0
    return Hunting(
        hunting=bool(torque and follows), torque_reversals=rev, velocity_estimate_crossings=int(s.w_vh_cross),
        encoder_flips=flips, counts_visited=counts, frequency=frequency, amplitude=amplitude,
        amplitude_measured=measured, amplitude_counts=amp_counts, torque_amplitude=torque_amp,
        velocity_estimate_amplitude=vh_amp,
    )  # fmt: skip


def _tracking(p: Prepared, s: Stats) -> TrackingMetrics | None:
    """The tracking figures of a run with a reference (None without one)."""
    if not p.loop.track:
        return None
    K, n = p.loop.K, p.n
    flags = p.loop.ref[:K, n + 1]
    moving = float(np.count_nonzero((flags == 1.0) | (flags == 3.0))) * p.loop.Ts
    count = s.tr_samples
    ref = p.reference
    return TrackingMetrics(
        reference=ref.source or ref.kind, max_error=s.tr_max,
        rms_error=math.sqrt(s.tr_sum2 / count) if count > 0 else 0.0,
        reversal_error=s.tr_rev_max if p.reversals > 0 else None, reversals=p.reversals,
        reversal_window=ref.reversal_window, stuck_time=s.tr_stuck, moving_time=moving,
    )  # fmt: skip


def metrics(
    p: Prepared, stats: np.ndarray, ranges: np.ndarray, z_final: np.ndarray, window: Window
) -> SimulationMetrics:
    """The metrics of one member from its ``stats`` and ``ranges`` rows and final ``[x; xh]``."""
    s = Stats._make(stats.tolist())
    ranges = ranges.tolist()
    n, Ts = p.n, p.loop.Ts
    x = z_final[:n]
    y_end = p.loop.C @ x
    ess = float(np.abs(y_end).max())
    amp1 = _half_range(ranges[RG_Y1_MIN], ranges[RG_Y1_MAX])
    amp2 = _half_range(ranges[RG_Y2_MIN], ranges[RG_Y2_MAX])
    win = [abs(v) for row in ranges[RG_Y1_MIN : RG_Y2_MAX + 1] for v in row if math.isfinite(v)]
    final_window_error = max(win) if win else ess
    threshold = max(window.oscillation_rtol * s.peak_y, p.loop.q / 2.0)
    rev = int(s.w_rev)
    limit_cycle = (
        _persistent(s.w_rev, s.w_rev2, window.min_reversals) and amp2 > threshold and amp2 >= 0.5 * amp1
    )
    period = 2.0 * (s.w_t_last_rev - s.w_t_first_rev) / (rev - 1) if rev >= 2 else None
    T = s.t_end if s.diverged else p.T
    if s.t_last_out < 0:
        settling = 0.0
    elif s.t_last_out >= T - 0.5 * Ts:
        settling = None
    else:
        settling = s.t_last_out + Ts
    at_rest = int(s.final_mode) == 0 and not s.diverged
    env = p.watch.env_on
    env_ratio = s.env_ratio if env else None
    envelope = p.envelope
    return SimulationMetrics(
        steady_state_error=ess, final_window_error=final_window_error, settling_time=settling,
        band=p.watch.band, at_rest=at_rest, rest_time=max(s.t_last_stick, 0.0) if at_rest else None,
        final_velocity=float(p.loop.Ez[:n] @ x),
        peak_torque=s.peak_u, rms_torque=math.sqrt(s.sum_u2 / T) if T > 0 else 0.0, peak_output=s.peak_y,
        transitions=int(s.stick_events + s.slip_events), stick_events=int(s.stick_events),
        slip_events=int(s.slip_events), limit_cycle=bool(limit_cycle), oscillation_amplitude=amp2,
        oscillation_threshold=threshold, oscillation_period=period, reversals_in_window=rev,
        transitions_in_window=int(s.w_transitions), window=p.window,
        hunting=_hunting(p, s, ranges, window, threshold),
        envelope_ratio=env_ratio, envelope_ok=None if env_ratio is None else bool(env_ratio <= 1.0),
        envelope_time=s.env_t if env else None, alpha=None if envelope is None else envelope.alpha,
        beta=None if envelope is None else envelope.beta,
        envelope_not_checked=p.env_caveat if envelope is not None else "",
        newton_max_iterations=int(s.newton_max_it), newton_failures=int(s.newton_fails), steps=int(s.steps),
        diverged=bool(s.diverged), diverged_at=s.t_end if s.diverged else None,
        torque_limit=None if math.isinf(p.loop.u_hi) else (p.loop.u_lo, p.loop.u_hi),
        peak_torque_demanded=s.peak_demand, time_saturated=s.t_saturated, tracking=_tracking(p, s),
    )  # fmt: skip
