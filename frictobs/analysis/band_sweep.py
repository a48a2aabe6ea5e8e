"""Simulated runs over a friction band, compared with the proven mismatch bounds.

:func:`band_sweep` simulates the closed loop of a design (continuous-time controller and
observer, the plant's friction set-valued and implicit in the new velocity, step ``dt``) for
friction models of a :class:`~frictobs.identification.band.FrictionBand`: the two corners that
make the friction largest and smallest everywhere (every parameter at its upper, or lower, end),
the corner of the band's worst slope, and ``count`` models drawn uniformly in the box. The
compensation is ``c F_hat`` for every run. What is *simulated* here is compared with what
:func:`~frictobs.analysis.mismatch.mismatch_bound` *proves*: the worst position error over the
final window, and the worst observer position error at the end, against the ultimate bounds and
against the proven bound at the window's start (the bound of the comparison argument from the
run's start, which decreases to the ultimate one).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from frictobs._validate import as_count, as_positive
from frictobs.analysis.mismatch import MismatchBound
from frictobs.identification.band import FrictionBand
from frictobs.model.friction import FrictionModel
from frictobs.model.units import units_of

__all__ = ["BandSweep", "band_sweep", "extreme_members"]

#: Run length [s] and final window [s] of a band sweep (the window well after the transient).
DEFAULT_T = 6.0
DEFAULT_WINDOW = 2.0


def extreme_members(band: FrictionBand) -> tuple[FrictionModel, ...]:
    """(every parameter at its upper end, every one at its lower end, the worst-slope corner)."""

    def at(end: int) -> FrictionModel:
        br = [b.branch(**{p: b.intervals[p][end] for p in b.free}) for b in band.branches]
        return FrictionModel.asymmetric(*br)

    return at(1), at(0), band.worst_slope()[1]


@dataclass(frozen=True)
class BandSweep:
    """The runs of :func:`band_sweep` and their comparison with the proven bounds.

    Attributes
    ----------
    models : tuple of FrictionModel
        The plant frictions simulated (full viscous coefficients).
    position : ndarray
        Each run's largest ``|y|`` over the final window [rad] (simulated).
    observer : ndarray
        Each run's ``|C (x - xh)|`` at the end [rad] (simulated).
    T, window, dt : float
        Run length, final window and integration step [s].
    bound_position, bound_observer : float
        The proven ultimate bounds [rad].
    window_position, window_observer : float
        The proven bounds over the final window (from the runs' start) [rad].
    hunting : int
        Runs flagged as hunting or with a limit cycle in the final window (a stick-slip cycle
        of an under-compensated member counts).
    """

    models: tuple[FrictionModel, ...] = field(repr=False)
    position: np.ndarray = field(repr=False)
    observer: np.ndarray = field(repr=False)
    T: float
    window: float
    dt: float
    bound_position: float
    bound_observer: float
    window_position: float
    window_observer: float
    hunting: int = 0
    units: str = "rotary"  # the band's system of units (frictobs.model.units)

    @property
    def position_unit(self) -> str:
        return units_of(self.units).position

    @property
    def worst_position(self) -> float:
        return float(np.max(self.position))

    @property
    def worst_observer(self) -> float:
        return float(np.max(self.observer))

    @property
    def inside(self) -> bool:
        """Whether every run's errors lie inside the proven ultimate bounds."""
        return self.worst_position <= self.bound_position and self.worst_observer <= self.bound_observer

    def lines(self) -> list[str]:
        """Readable lines (simulated figures against the proven bounds), in the band's units."""
        y = self.position_unit
        verdict = "inside the proven bounds" if self.inside else "NOT inside the proven ultimate bounds"
        return [
            f"  band sweep   {len(self.models)} frictions of the band (3 corners, {len(self.models) - 3} "
            f"uniform), simulated (continuous time, dt = {self.dt:g} s, T = {self.T:g} s): worst |y| over "
            f"the last {self.window:g} s = {self.worst_position:.3g} {y} "
            f"({self.worst_position / self.bound_position:.2g} of the bound), worst |C e(T)| = "
            f"{self.worst_observer:.3g} {y} "
            f"({self.worst_observer / self.bound_observer:.2g} of the bound): {verdict}"
            + (
                f"; {self.hunting} of them end in a limit cycle or hunt (inside the bounds)"
                if self.hunting
                else ""
            ),
        ]

    def to_dict(self) -> dict[str, Any]:
        return {
            "runs": len(self.models), "T": self.T, "window": self.window, "dt": self.dt,
            "position": self.position.tolist(), "observer": self.observer.tolist(),
            "worst_position": self.worst_position, "worst_observer": self.worst_observer,
            "bound_position": self.bound_position, "bound_observer": self.bound_observer,
            "window_bound_position": self.window_position, "window_bound_observer": self.window_observer,
            "inside": self.inside, "hunting": self.hunting,
            "models": [m.to_dict() for m in self.models], "simulated": True,
            "units": {"T": "s", "window": "s", "dt": "s", "position": self.position_unit,
                      "observer": self.position_unit},
        }  # fmt: skip


def band_sweep(
    design: Any,
    band: FrictionBand,
    bound: MismatchBound,
    *,
    count: int = 8,
    seed: int = 0,
    T: float = DEFAULT_T,
    window: float = DEFAULT_WINDOW,
    dt: float | None = None,
    x0: Any = None,
    xhat0: Any = None,
) -> BandSweep:
    """Simulate the design over the band with the compensation of ``bound`` (module docstring).

    Parameters
    ----------
    design : Design
        The design certified for the band.
    band : FrictionBand
        The band; ``count`` uniform members are added to its 3 extreme corners.
    bound : MismatchBound
        The proven bounds (its compensator and gain are simulated).
    count, seed : int
        Uniform members and their seed (:meth:`FrictionBand.sample`).
    T, window, dt : float
        Run length, final window [s] and plant step (default the simulator's 1e-4 s).
    x0, xhat0
        Initial plant state and estimate (default the Fig. 4 experiment's).
    """
    from frictobs.simulation import Compensation, Integrator, Window, simulate_batch
    from frictobs.simulation.api import initial_state
    from frictobs.simulation.options import DEFAULT_DT

    count = as_count("count", count, minimum=0)
    T = as_positive("T", T)
    window = as_positive("window", window)
    dt = DEFAULT_DT if dt is None else as_positive("dt", dt)
    models = extreme_members(band) + band.sample(count, seed=seed)
    plant = band.plant()
    z0 = initial_state(plant, x0, xhat0)
    n = plant.n
    comp = band.element(bound.level.compensator)
    res = simulate_batch(
        plant, gains=design.gains, frictions=[band.element(m) for m in models],
        compensators=[comp] * len(models),
        x0=z0[:n], xhat0=z0[n:], T=T, integrator=Integrator(dt=dt), window=Window(length=window),
        compensation=Compensation(gain=bound.level.gain),
    )  # fmt: skip
    C = np.asarray(plant.C, dtype=float)
    position = np.array([m.final_window_error for m in res.metrics])
    observer = np.array(
        [float(np.max(np.abs(C @ (x - xh)))) for x, xh in zip(res.x_final, res.xhat_final, strict=True)]
    )
    hunting = sum(1 for m in res.metrics if m.limit_cycle or getattr(m.hunting, "hunting", False))
    e0 = z0[:n] - z0[n:]
    obs_w, pos_w = bound.transient([T - window], e0, z0[n:])
    return BandSweep(models=models, position=position, observer=observer, T=T, window=window, dt=dt,
                     bound_position=bound.position_error, bound_observer=bound.observer_error,
                     window_position=float(pos_w[0]), window_observer=float(obs_w[0]),
                     hunting=hunting, units=band.units)  # fmt: skip
