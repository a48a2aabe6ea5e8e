"""Metrics of a closed-loop simulation from the kernel's statistics (:mod:`frictobs.simulate`).

The kernel (:mod:`frictobs._simkernel`) accumulates scalar statistics while it steps (``stats``,
laid out as :data:`frictobs._simkernel.STAT`) and the range of y in both halves of the final
window (``wmm``); :func:`fresh_stats` and :func:`fresh_wmm` give their initial values and
:func:`metrics` turns them and the final state into :class:`SimulationMetrics`. The kernel
(and with it numba) is imported only when a simulation runs.
"""

from __future__ import annotations

import math

import numpy as np

from ._simprep import Prepared
from ._simresult import SimulationMetrics

__all__ = ["fresh_stats", "fresh_wmm", "metrics"]


def fresh_stats() -> np.ndarray:
    """Initial ``stats`` of one run: zeros, and -1 for the times of events not seen yet."""
    from ._simkernel import NSTAT, STAT

    stats = np.zeros(NSTAT)
    for key in ("t_last_stick", "t_last_out", "w_t_first_rev", "w_t_last_rev"):
        stats[STAT[key]] = -1.0
    return stats


def fresh_wmm(m: int) -> np.ndarray:
    """Initial ``wmm`` of one run: rows (min, max, min, max) of y per half window, empty."""
    wmm = np.empty((4, m))
    wmm[0::2] = np.inf
    wmm[1::2] = -np.inf
    return wmm


def metrics(p: Prepared, stats: np.ndarray, wmm: np.ndarray, z_final: np.ndarray) -> SimulationMetrics:
    """The metrics of one run from its ``stats``, ``wmm`` and final state ``z_final = [x; xh]``."""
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
    # at rest: the stick mode (v = 0 exactly) at T; otherwise the velocity still sliding at T
    at_rest = int(s["final_mode"]) == 0
    rest_time = max(s["t_last_stick"], 0.0) if at_rest else None
    final_velocity = float(p.E @ z_final[: p.n])
    env_ratio = s["env_ratio"] if p.env_on else None
    return SimulationMetrics(
        steady_state_error=ess, final_window_error=final_window_error, settling_time=settling,
        band=p.band, at_rest=at_rest, rest_time=rest_time, final_velocity=final_velocity,
        peak_torque=s["peak_u"], rms_torque=math.sqrt(s["sum_u2"] / T),
        transitions=int(s["stick_events"] + s["slip_events"]), stick_events=int(s["stick_events"]),
        slip_events=int(s["slip_events"]),
        limit_cycle=bool(limit_cycle), oscillation_amplitude=amp2, oscillation_period=period,
        reversals_in_window=rev, transitions_in_window=int(s["w_transitions"]), window=p.window,
        envelope_ratio=env_ratio, envelope_ok=None if env_ratio is None else bool(env_ratio <= 1.0),
        envelope_time=s["env_t"] if p.env_on else None, alpha=p.alpha, beta=p.beta,
        newton_max_iterations=int(s["newton_max_it"]), newton_failures=int(s["newton_fails"]),
        steps=int(s["steps"]), diverged=not bool(np.all(np.isfinite(z_final))),
    )  # fmt: skip
