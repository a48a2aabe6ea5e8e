"""The search for the supremal decay rate, over an oracle that evaluates one beta at a time.

The oracle solves the margin LMI at beta and says one of three things
(:class:`Evaluation`):

* ``feasible``: gains were recovered, they satisfy the limits, and their *exact* decay rate
  (frequency-domain SPR test of T(s - beta), no solver) is ``rate`` >= beta, which raises the
  lower end of the bracket, often above beta itself;
* ``infeasible``: a dual certificate, re-checked in numpy, proves that no certificate exists
  at or above ``excludes_from`` (<= beta), which lowers the proven upper end;
* ``unknown``: the solver gave no usable answer; the upper end is lowered *softly* (it limits
  the search, but is never reported as a bound).

:func:`search_supremum` starts from the closed-form upper bound when there is one (the disk
radius, or the |k| bound of a plant with C B = 0), approaches it geometrically while the
evaluations stay feasible (the common case in which a limit binds), and otherwise shrinks
the bracket by regula falsi on the solver's margin s(beta) (a decreasing function that
vanishes at the supremum), falling back to bisection when a step gains too little. When a
feasible evaluation's exact rate jumps well above the rate it was asked for (by a tenth of
the bracket, or under a soft upper end), the next evaluation probes just above that rate: the
gains' own rate is often the supremum.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal

__all__ = ["Bracket", "Evaluation", "search_supremum"]

Kind = Literal["feasible", "infeasible", "unknown"]


@dataclass(frozen=True, eq=False)
class Evaluation:
    """The oracle's answer at one decay rate (units 1/s).

    Attributes
    ----------
    beta : float
        Where the LMI was solved.
    kind : {"feasible", "infeasible", "unknown"}
    margin : float
        The solver's margin s at beta (NaN without an answer).
    rate : float
        feasible: the exact decay rate of the recovered gains (normally >= beta; below beta
        the point raised the lower end but did not confirm beta); else NaN.
    excludes_from : float
        infeasible: no certificate at or above this (proven); else NaN.
    payload : object
        feasible: (gains, the point's own re-checked certificate at beta); infeasible: the
        re-checked dual bound.
    solves : int
        Solves this evaluation took (recentring retries included).
    """

    beta: float
    kind: Kind
    margin: float = math.nan
    rate: float = math.nan
    excludes_from: float = math.nan
    payload: Any = field(default=None, repr=False)
    solves: int = 1


@dataclass(frozen=True, eq=False)
class Bracket:
    """Outcome of :func:`search_supremum`.

    ``lo`` is the best certified decay rate (of ``best``'s gains); ``hi_proven`` the smallest
    proven upper bound (closed form or dual certificate, with ``hi_source``), None if none;
    ``hi_soft`` the smallest beta at which the solver gave no answer (not a bound).
    """

    lo: float
    best: Evaluation | None
    hi_proven: float | None
    hi_source: str
    hi_certificate: Any
    hi_soft: float | None
    evaluations: tuple[Evaluation, ...]

    @property
    def hi(self) -> float:
        """The end the search stopped at: min(hi_proven, hi_soft) (inf if neither)."""
        vals = [v for v in (self.hi_proven, self.hi_soft) if v is not None]
        return min(vals) if vals else math.inf

    @property
    def solves(self) -> int:
        return sum(e.solves for e in self.evaluations)


class UnboundedError(Exception):
    """The decay rate kept growing up to the cap: no limit bounds it."""


def _regula_falsi(pos: Evaluation, neg: Evaluation) -> float:
    """Root of the line through (beta, margin) of a feasible and an infeasible evaluation."""
    sa, sb = pos.margin, neg.margin
    if not (math.isfinite(sa) and math.isfinite(sb)) or sa <= sb:
        return 0.5 * (pos.beta + neg.beta)
    return pos.beta + sa * (neg.beta - pos.beta) / (sa - sb)


@dataclass
class _Search:
    """The bracket's state while :func:`search_supremum` runs (private, mutable)."""

    rtol: float
    hi_p: float | None
    source: str
    lo: float = 0.0
    best: Evaluation | None = None
    certificate: Any = None
    hi_soft: float = math.inf
    pos: Evaluation | None = None
    neg: Evaluation | None = None
    last_gap: float = math.inf
    probed: bool = False
    history: list[Evaluation] = field(default_factory=list)

    @property
    def top(self) -> float:
        return min(self.hi_p if self.hi_p is not None else math.inf, self.hi_soft)

    def record(self, ev: Evaluation) -> None:
        """Raise the lower end, or lower the proven or the soft upper end."""
        self.history.append(ev)
        if ev.kind == "feasible":
            if ev.rate > self.lo:
                self.lo, self.best = ev.rate, ev
            if ev.rate >= ev.beta * (1.0 - 1e-9):
                self.pos = ev
            else:  # certified gains, but slower than asked: beta itself is not confirmed
                self.hi_soft = min(self.hi_soft, ev.beta)
        elif ev.kind == "infeasible":
            self.neg = ev
            if self.hi_p is None or ev.excludes_from < self.hi_p:
                self.hi_p, self.source, self.certificate = ev.excludes_from, "dual certificate", ev.payload
        else:
            self.hi_soft = min(self.hi_soft, ev.beta)

    def done(self) -> bool:
        # against a soft end (no proof either way) a 1 % bracket is all that is worth solving for
        proven = self.hi_p is not None and self.hi_p <= self.hi_soft
        tol = self.rtol if proven else max(self.rtol, 1e-2)
        top = self.top
        return self.best is not None and math.isfinite(top) and self.lo >= (1.0 - tol) * top

    def inside(self, ev: Evaluation) -> float:
        """The next beta inside a finite bracket [lo, top] with a certified lo."""
        lo, top, rtol = self.lo, self.top, self.rtol
        gap = top - lo
        jumped = ev.kind == "feasible" and ev is self.best and ev.rate > ev.beta * (1.0 + 10 * rtol)
        far = self.hi_soft <= top or ev.rate - ev.beta >= 0.1 * (top - ev.beta)
        if jumped and far and not self.probed and lo * (1.0 + rtol) < top:
            # the gains' exact rate jumped above the rate asked for: it is often the supremum
            # itself, so probe just above it once (one evaluation often closes the bracket)
            self.probed, self.last_gap = True, gap
            return lo * (1.0 + 0.5 * rtol)
        self.probed = False
        if self.neg is None and self.hi_soft == math.inf:
            # only the closed-form bound above: approach it geometrically
            beta = top - max(0.1 * gap, 0.5 * rtol * top)
        else:
            pos, neg = self.pos, self.neg
            use_rf = neg is not None and pos is not None and pos.beta < neg.beta
            guess = _regula_falsi(pos, neg) if use_rf else lo + 0.5 * gap  # type: ignore[arg-type]
            if gap > 0.5 * self.last_gap:  # the last step gained too little: bisect
                guess = lo + 0.5 * gap
            beta = min(max(guess, lo + 0.05 * gap), top - max(0.05 * gap, 0.25 * rtol * top))
        self.last_gap = gap
        return beta

    def bracket(self) -> Bracket:
        return Bracket(
            lo=self.lo,
            best=self.best,
            hi_proven=self.hi_p,
            hi_source=self.source,
            hi_certificate=self.certificate,
            hi_soft=None if self.hi_soft == math.inf else self.hi_soft,
            evaluations=tuple(self.history),
        )


def search_supremum(
    evaluate: Callable[[float], Evaluation],
    *,
    start: float,
    hi: float | None,
    hi_source: str,
    rtol: float,
    max_evaluations: int = 40,
    cap: float = math.inf,
    seed: Evaluation | None = None,
) -> Bracket:
    """Shrink [lo, hi] around the supremal certified decay rate (module docstring).

    Parameters
    ----------
    evaluate : callable
        ``evaluate(beta) -> Evaluation``.
    start : float
        First decay rate to try [1/s] (> 0).
    hi : float or None
        A proven (closed-form) upper bound, or None.
    hi_source : str
        Where ``hi`` comes from (reported with the bound).
    rtol : float
        Stop when ``lo >= (1 - rtol) hi`` with a proven ``hi``; against a soft end (the solver
        gave no answer there, which proves nothing) at 1 % already.
    max_evaluations : int
        At most this many evaluations.
    cap : float
        Without an upper bound the search grows beta up to this, then raises UnboundedError.
    seed : Evaluation, optional
        A feasible evaluation known beforehand (certified gains from elsewhere, e.g. the design
        under a smaller pole radius): recorded first, as the lower end of the bracket, and the
        first evaluation is then the next step inside the bracket instead of ``start``.
    """
    st = _Search(rtol=rtol, hi_p=hi, source=hi_source if hi is not None else "")
    beta = start
    if seed is not None and seed.kind == "feasible":
        st.record(seed)
        if st.done():
            return st.bracket()
        if math.isfinite(st.top) and st.lo < st.top:
            beta = st.inside(seed)
    for _ in range(max_evaluations):
        ev = evaluate(beta)
        st.record(ev)
        if st.done():
            break
        top = st.top
        if not math.isfinite(top):  # no bound yet: grow
            beta = 4.0 * max(st.lo, beta)
            if beta > cap:
                raise UnboundedError(beta)
        elif st.best is None:  # nothing certified yet: come down
            beta = 0.25 * min(beta, top)
            if beta < 1e-9 * (hi if hi else top):
                break
        else:
            beta = st.inside(ev)
    return st.bracket()
