"""The argument layout of the simulation kernel, defined once.

The kernel (:mod:`frictobs.simulation._kernel`) is compiled by numba, so it takes plain arrays
and named tuples of arrays and numbers. This module defines them all:

* :class:`Loop`: the discretised loop and the controller, common to every member of a batch.
* :class:`Dims`: tuples of length n, m and nzs (the integrated part of the state: 2n in
  continuous mode, n when sampled) whose lengths numba compiles as constants, so that it
  unrolls the small loops; passed as three separate arguments (a tuple inside a tuple cannot
  reach numba's parallel loop).
* :class:`Members`: what differs between members, each array with a leading member axis
  ``B`` (``B = 1`` for a single run): the plant's transition matrices, the plant friction and
  the compensator friction rows, and the Newton constants of the implicit friction step.
* :class:`Watch`: the final window, settling band, envelope check and divergence bound.
* :class:`Record`: the time-series arrays of a single run (empty and off in a batch).
* ``stats`` (per member, ``NSTAT`` floats): the statistics the kernel accumulates, addressed by
  the ``ST_*`` indices and read back by name with :class:`Stats`.
* ``carry`` (per member, ``NCARRY`` floats): the loop state that is not in ``z``, addressed by
  the ``CA_*`` indices; with ``z`` it is everything a chunk needs to resume where the
  previous one stopped (bit for bit).
* ``ranges`` (per member, ``(NRANGE, m)``): per output, the ranges of y in both halves of the
  final window, the range of the measured y in the window, and the previous measurement;
  rows ``RG_*``.
* Friction rows ``(2, NFR)`` per model, ``[0]`` the positive and ``[1]`` the negative branch,
  columns ``FR_*``: ``[Fs, Fc, 1/vs, delta, Fv, rational]`` (rational = 1 for eq. (4), 0 for
  eq. (3)); built by :func:`frictobs.controller.compensation.friction_rows`, which defines
  the columns.

The integer constants are module globals so that numba compiles them as constants.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = [
    "NCARRY",
    "NRANGE",
    "NSTAT",
    "REF_AFTER_REVERSAL",
    "REF_MOVING",
    "Dims",
    "Loop",
    "Members",
    "Record",
    "Stats",
    "Watch",
    "fresh_carry",
    "fresh_ranges",
    "fresh_stats",
]


class Loop(NamedTuple):
    """The discretised loop and controller, common to all members (built by ``_prepare``)."""

    K: int  # outer steps (samples); times t_k = k Ts, k = 0..K
    sub: int  # plant substeps per outer step (1 in continuous mode)
    h: float  # substep [s]
    Ts: float  # outer step [s], Ts = sub h
    Ez: np.ndarray  # (nzs,) velocity row of the integrated part z[:nzs]
    sampled: bool  # sampled-data mode (u held over the sample, observer updated per sample)
    Phio: np.ndarray  # (n, n) observer transition over one sample (sampled mode)
    Gamo: np.ndarray  # (n, m) observer response to the held measurement over one sample
    C: np.ndarray  # (m, n) output matrix of the plant (the measurement)
    Cm: np.ndarray  # (m, n) output matrix of the controller's model (y - Cm xh)
    Em: np.ndarray  # (n,) velocity row of the model (v_hat = Em xh + k (y - Cm xh))
    N: np.ndarray  # (n,) state-feedback gain
    kv: np.ndarray  # (m,) weighting k of eq. (10)
    comp_on: bool  # compensation eq. (11) applied
    comp_gain: float  # the gain c of the compensation (1: the paper's)
    deadzone: float  # |v_hat| < deadzone: the v_hat = 0 value of eq. (11) (0: none)
    explicit: bool  # forward-Euler friction step (demonstration only)
    q: float  # quantum of the measured output (0: none)
    has_noise: bool  # measurement noise given per chunk
    implicit: bool  # sampled mode with the implicit controller step (frictobs.controller.implicit)
    Gi: np.ndarray  # (n*n,) G = (I - Ts (Am - L Cm))^-1, row-major (implicit scheme; else zeros)
    GBi: np.ndarray  # (n,) Ts G Bm
    GLi: np.ndarray  # (n*m,) Ts G L, row-major
    Hi: np.ndarray  # (n,) Em - k Cm
    u_lo: float  # torque limit [N m] (frictobs.controller.saturation; -inf: none)
    u_hi: float  # (inf: none)
    GamBo: np.ndarray  # (n,) observer response over one sample to the torque held through B (ZOH)
    track: bool  # a reference is followed (frictobs.controller.tracking)
    ref: np.ndarray  # (K + 1, n + 2) per sample: x_r (n), rho = u_ff - N x_r, flags (REF_*); (1, n + 2) off


class Dims(NamedTuple):
    """The sizes as tuples of zeros: ``(0,) * n``, ``(0,) * m``, ``(0,) * nzs``."""

    nt: tuple
    mt: tuple
    nzt: tuple


class Members(NamedTuple):
    """What differs between members; every array has the member axis first."""

    Phi: np.ndarray  # (B, nzs, nzs) transition of z[:nzs] over one substep
    Gam: np.ndarray  # (B, nzs) response over one substep to a unit input held constant
    gam: np.ndarray  # (B,) Ez . Gam > 0: velocity change per unit of held force
    Phis: np.ndarray  # (B, nzs, nzs) transition of the stuck dynamics (v = 0 held)
    fr: np.ndarray  # (B, 2, NFR) plant friction rows
    fc: np.ndarray  # (B, 2, NFR) compensator friction rows
    crow: np.ndarray  # (B, 2, 2) per branch: 1 + gam lambda_b, Newton acceptance constant
    Gamd: np.ndarray  # (B, nzs) continuous mode: response of [x; xh] to sat(u) - u through [B; Bm]
    load: np.ndarray  # (B,) the plant's constant load torque d [N m], held with u through B
    imp: (
        np.ndarray
    )  # (B, 5) implicit scheme: b, 1 / b, 1 / (1 + b lambda_b) of both compensator branches, theta


class Watch(NamedTuple):
    """What the kernel watches besides the state (scalars, common to all members)."""

    t_window: float  # start of the final window [s]
    t_half: float  # middle of the final window [s]
    band: float  # settling band on |y|_inf
    env_on: bool  # check |e| <= alpha |e0| exp(-beta t) + env_atol
    alpha_e0: float
    beta: float
    env_atol: float
    zmax: float  # divergence bound on |[x; xh]|_inf


class Record(NamedTuple):
    """Time series of a single run: every ``stride``-th outer step and the last one."""

    on: bool
    stride: int
    t: np.ndarray  # (R,)
    z: np.ndarray  # (R, 2n) [x; xh]
    u: np.ndarray  # (R,) applied input
    f: np.ndarray  # (R,) plant friction (mean over the substeps of the sample)
    vh: np.ndarray  # (R,) argument of the compensation
    ym: np.ndarray  # (R, m) measured output (noise, quantisation)
    mode: np.ndarray  # (R,) int8: 0 stick, +1 / -1 sliding


# -- statistics -----------------------------------------------------------------------------
class Stats(NamedTuple):
    """The kernel's statistics of one member, by name (``Stats.of(stats_row)``)."""

    peak_u: float  # max |u| over the run [N m]
    sum_u2: float  # integral of u^2 dt
    peak_y: float  # max |y|_inf over the run (the signal's scale)
    stick_events: float  # slide -> stick
    slip_events: float  # stick -> slide
    t_last_stick: float  # time of the last slide -> stick [s], -1 if none
    t_last_out: float  # last sample time with |y|_inf > band [s], -1 if none
    env_ratio: float  # max |e| / (alpha |e0| exp(-beta t) + atol) over samples
    env_t: float  # time of that maximum [s]
    final_mode: float  # 0 stick, +1 / -1 sliding at the end
    newton_max_it: float  # most Newton iterations in one step
    newton_fails: float  # steps whose Newton iteration missed the tolerance
    steps: float  # integration steps taken
    diverged: float  # 1 when the run stopped on the divergence bound
    t_end: float  # time reached [s] (T, or the time of divergence)
    w_transitions: float  # stick/slip transitions in the final window
    w_rev: float  # reversals of the sliding direction in the window
    w_rev2: float  # ... in its second half
    w_t_first_rev: float  # first and last such reversal in the window [s], -1 if none
    w_t_last_rev: float
    w_u_rev: float  # sign reversals of the applied torque u in the window
    w_u_rev2: float  # ... in its second half
    w_u_t_first: float  # first and last torque reversal in the window [s], -1 if none
    w_u_t_last: float
    w_u_min: float  # range of u in the window
    w_u_max: float
    w_vh_cross: float  # zero crossings of v_hat in the window
    w_vh_min: float  # range of v_hat in the window
    w_vh_max: float
    w_flips: float  # samples in the window at which the measured y changed
    w_flips2: float  # ... in its second half
    peak_demand: float  # max |u| demanded by the controller, before the torque limit [N m]
    t_saturated: float  # time the demand was beyond the torque limit [s]
    tr_max: float  # max |p - p_r| over the samples (tracking) [rad]
    tr_sum2: float  # sum of (p - p_r)^2 over the samples
    tr_samples: float  # samples counted
    tr_rev_max: float  # max |p - p_r| within the reversal window after a sign change of v_r
    tr_stuck: float  # time the plant was stuck (v = 0) while v_r != 0 [s]

    @classmethod
    def of(cls, row: np.ndarray) -> Stats:
        return cls._make(float(v) for v in row)


NSTAT = len(Stats._fields)
(
    ST_PEAK_U, ST_SUM_U2, ST_PEAK_Y, ST_STICK, ST_SLIP, ST_T_LAST_STICK, ST_T_LAST_OUT, ST_ENV_RATIO,
    ST_ENV_T, ST_FINAL_MODE, ST_NEWTON_MAX_IT, ST_NEWTON_FAILS, ST_STEPS, ST_DIVERGED, ST_T_END,
    ST_W_TRANSITIONS, ST_W_REV, ST_W_REV2, ST_W_T_FIRST_REV, ST_W_T_LAST_REV, ST_W_U_REV, ST_W_U_REV2,
    ST_W_U_T_FIRST, ST_W_U_T_LAST, ST_W_U_MIN, ST_W_U_MAX, ST_W_VH_CROSS, ST_W_VH_MIN, ST_W_VH_MAX,
    ST_W_FLIPS, ST_W_FLIPS2, ST_PEAK_DEMAND, ST_T_SATURATED, ST_TR_MAX, ST_TR_SUM2, ST_TR_SAMPLES,
    ST_TR_REV_MAX, ST_TR_STUCK,
) = range(NSTAT)  # fmt: skip

#: Flags of a reference sample (the last column of ``Loop.ref``, summed): v_r != 0, and within the
#: reversal window after a sign change of v_r.
REF_MOVING, REF_AFTER_REVERSAL = 1.0, 2.0

# -- loop state carried from one chunk to the next --------------------------------------------
(
    CA_MODE,  # stick / slide mode after the last step
    CA_LAST_DIR,  # last sliding direction (+1 / -1, 0 before the first slide)
    CA_S_PREV,  # last sliding speed, the |v~| it solved, 1/phi' and the drift since phi'
    CA_A_PREV,  # was evaluated (Newton predictor of the next step)
    CA_IDPHI,
    CA_DRIFT,
    CA_DPREV,  # held input minus friction of the last step (continuous-mode predictor)
    CA_BOUND,  # alpha |e0| exp(-beta t_k) of the envelope check
    CA_IR,  # next index of the recording
    CA_LAST_SU,  # sign of the last non-zero torque
    CA_LAST_SV,  # sign of the last non-zero v_hat
    CA_DONE,  # 1 after divergence: later chunks do nothing
    CA_U_PREV,  # the torque held over the last sample (the implicit scheme's observer input)
) = range(13)
NCARRY = 13

# -- rows of ``ranges`` ------------------------------------------------------------------------
RG_Y1_MIN, RG_Y1_MAX, RG_Y2_MIN, RG_Y2_MAX, RG_YM_MIN, RG_YM_MAX, RG_YM_PREV = range(7)
NRANGE = 7


def fresh_stats(B: int) -> np.ndarray:
    """Initial ``stats`` of ``B`` members: zeros, -1 for times not seen yet, empty ranges."""
    stats = np.zeros((B, NSTAT))
    for i in (
        ST_T_LAST_STICK,
        ST_T_LAST_OUT,
        ST_W_T_FIRST_REV,
        ST_W_T_LAST_REV,
        ST_W_U_T_FIRST,
        ST_W_U_T_LAST,
    ):
        stats[:, i] = -1.0
    for lo, hi in ((ST_W_U_MIN, ST_W_U_MAX), (ST_W_VH_MIN, ST_W_VH_MAX)):
        stats[:, lo] = np.inf
        stats[:, hi] = -np.inf
    return stats


def fresh_carry(B: int, mode0: np.ndarray, bound0: float) -> np.ndarray:
    """Initial ``carry`` of ``B`` members: the initial mode (sign of the initial velocity)."""
    carry = np.zeros((B, NCARRY))
    carry[:, CA_MODE] = mode0
    carry[:, CA_LAST_DIR] = mode0
    carry[:, CA_IDPHI] = 1.0
    carry[:, CA_BOUND] = bound0
    return carry


def fresh_ranges(B: int, m: int) -> np.ndarray:
    """Initial ``ranges`` of ``B`` members with m outputs: empty ranges, no measurement yet."""
    ranges = np.empty((B, NRANGE, m))
    ranges[:, [RG_Y1_MIN, RG_Y2_MIN, RG_YM_MIN]] = np.inf
    ranges[:, [RG_Y1_MAX, RG_Y2_MAX, RG_YM_MAX]] = -np.inf
    ranges[:, RG_YM_PREV] = np.nan
    return ranges
