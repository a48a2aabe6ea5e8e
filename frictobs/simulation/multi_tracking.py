"""How well a p-element run followed its references (measured, not bounds).

The figures of a :func:`frictobs.simulation.multi.simulate_multi` run with ``reference=``
(:mod:`frictobs.controller.multi_tracking`): per output the error ``e_i = (C x)_i - y_r,i`` at the
controller's samples ``t_k < T`` (every step in continuous mode), per element the time it was stuck
while the reference asked it to move. All simulated; no bound on the tracking error is stated.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

__all__ = ["MultiTrackingMetrics", "OutputTracking"]


@dataclass(frozen=True)
class OutputTracking:
    """One output's tracking error over the run (simulated).

    Attributes
    ----------
    reference : str
        The reference followed (its text, e.g. ``triangle:0.01,0.02``).
    max_error, rms_error : float
        ``max_k |e_k|`` and ``sqrt(mean_k e_k^2)`` [rad or m].
    reversal_error : float or None
        ``max |e_k|`` within the reference's ``reversal_window`` after each sign change of its
        velocity [rad or m]; None when it does not change sign.
    reversals : int
        Sign changes of the reference velocity in the run.
    """

    reference: str
    max_error: float
    rms_error: float
    reversal_error: float | None
    reversals: int

    def to_dict(self) -> dict[str, Any]:
        return {
            "reference": self.reference, "max_error": self.max_error, "rms_error": self.rms_error,
            "reversal_error": self.reversal_error, "reversals": self.reversals,
        }  # fmt: skip


@dataclass(frozen=True)
class MultiTrackingMetrics:
    """The tracking figures of a p-element run (simulated).

    Attributes
    ----------
    outputs : tuple of m OutputTracking
    stuck_time, moving_time : tuple of p float
        Per element: time stuck ((E x)_i = 0) while ``(E x_r)_i != 0``, and the time with
        ``(E x_r)_i != 0`` [s].
    residual : float
        ``max |x_r' - A x_r - B u_ff|`` over the samples: 0 (up to rounding) when the plant can
        follow the references exactly (:mod:`frictobs.controller.multi_tracking`).
    final_error : tuple of m float
        ``(C x)_i - y_r,i`` at the end of the run [rad or m].
    """

    outputs: tuple[OutputTracking, ...]
    stuck_time: tuple[float, ...]
    moving_time: tuple[float, ...]
    residual: float
    final_error: tuple[float, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        return {
            "outputs": [o.to_dict() for o in self.outputs], "stuck_time": list(self.stuck_time),
            "moving_time": list(self.moving_time), "residual": self.residual,
            "final_error": list(self.final_error),
        }  # fmt: skip
