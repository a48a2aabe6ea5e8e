"""When a simulated run of a sampled verdict counts as diverging (p = 1 and p > 1 alike).

A sampled verdict (:mod:`frictobs.analysis.sampled`, :mod:`frictobs.analysis.sampled_multi`)
simulates the loop from a few starts y(0). A run **diverged** when the simulator stopped it (its
state left the divergence bound), or when over the run's last quarter (:func:`growth_of`; the
largest |y_i| of the outputs counts) its peak |y|

1. exceeds the band ``B = max(GROWN |y(0)|, HUNT_COUNTS q)`` (q: one encoder count, 0 without
   an encoder) **and** keeps growing: it exceeds :data:`GROWTH` times the peak of the quarter
   before, plus one count; or
2. exceeds ``GROWN`` times the largest start of the check: farther from the set-point than any
   run began, which no bounded hunting about the set-point reaches.

Why. With an encoder the loop measures y only to within a count, and stiction holds the plant
wherever the torque stays below it: a run that settles can rest, or hunt in a bounded cycle,
some counts from the set-point, and with a coarse encoder (256 counts per revolution: q =
0.0245 rad) that is more than twice a small start (0.05 rad). The rule before (a peak above
GROWN |y(0)|, alone) called such runs diverging. A bounded run has reached its rest or its cycle
by the run's last half: the peaks of its last two quarters agree to a count (the measurement's
resolution, and the jitter of a cycle seen at the samples), so 1 does not hold; a run that grows
by a factor g per second has the ratio g^(T/4) between them (1.25 is g = 1.09 per second over a
10 s run). HUNT_COUNTS = 4 keeps the comparison out of a run that stays within a few counts (a
cycle of a period longer than a quarter). The cycle's size is the loop's, not the start's: the
slow designs hunt by +-5 counts (the arm with R = 15 rad/s at 1 kHz and 256 counts, the same
cycle from all three starts) or more (the two-mass drive with R = 15: +-13), so no fixed number
of counts separates a cycle from a divergence; growth does. A run beyond the band that does not
grow is reported with its final error and its hunting, not as diverging. A divergence slower
than GROWTH per quarter that has neither left the divergence bound nor passed 2 within the run
is not seen: the verdict is what the runs did within their duration (simulated, not proven).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["GROWN", "GROWTH", "HUNT_COUNTS", "Growth", "growth_of", "rule_text"]

#: The band B is at least this many times |y(0)| ...
GROWN = 2.0
#: ... and at least this many encoder counts (a bounded cycle of a few quanta stays within it).
HUNT_COUNTS = 4.0
#: Growing: the last quarter's peak above this many times the quarter before's, plus one count.
GROWTH = 1.25


@dataclass(frozen=True)
class Growth:
    """The test of one run (module docstring); values in the units of y.

    Attributes
    ----------
    grew : bool
        The run counts as diverging (condition 1 or 2).
    final_peak, earlier_peak : float
        max |y| over the run's last quarter and over the quarter before.
    bound : float
        The band B = ``max(GROWN |y(0)|, HUNT_COUNTS q)``.
    growing : bool
        ``final_peak > GROWTH earlier_peak + q``.
    far : float
        ``GROWN`` times the largest start (condition 2's size).
    """

    grew: bool
    final_peak: float
    earlier_peak: float
    bound: float
    growing: bool
    far: float

    def to_dict(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


def growth_of(t: Any, y: Any, *, start: float, largest_start: float, quantum: float | None) -> Growth:
    """The test of a run recorded at times ``t`` [s] ((R,), increasing) with outputs ``y``
    ((R,) or (R, m)) from ``start`` = y(0), in a check whose largest |y(0)| is ``largest_start``
    (magnitudes count), with encoder count ``quantum`` (None or 0: exact measurements). A
    non-finite sample counts as diverging."""
    t = np.asarray(t, dtype=float).ravel()
    y = np.asarray(y, dtype=float).reshape(t.size, -1)
    q = 0.0 if quantum is None else float(quantum)
    bound = max(GROWN * abs(float(start)), HUNT_COUNTS * q)
    far = GROWN * max(abs(float(largest_start)), abs(float(start)))
    if not np.all(np.isfinite(y)):
        return Growth(True, math.inf, math.inf, bound, True, far)
    t0, t1 = float(t[0]), float(t[-1])
    last = t >= t0 + 0.75 * (t1 - t0)
    before = (t >= t0 + 0.5 * (t1 - t0)) & ~last
    final = float(np.abs(y[last]).max())
    earlier = float(np.abs(y[before]).max()) if before.any() else final
    growing = final > GROWTH * earlier + q
    grew = (final > bound and growing) or final > far
    return Growth(bool(grew), final, earlier, bound, bool(growing), far)


def rule_text(*, encoder: bool) -> str:
    """The rule in words for a verdict line, with or without an encoder."""
    band = f"{GROWN:g} times their start" + (f" and {HUNT_COUNTS:g} counts" if encoder else "")
    return f"kept growing past {band}, or ended past {GROWN:g} times the largest start"
