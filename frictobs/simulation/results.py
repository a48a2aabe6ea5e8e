"""Results of the closed-loop simulation: set-up, time series, batches.

:class:`SimulationSetup` records what was simulated, :class:`SimulationResult` the time series
of eq. (9)-(12) with the set-up and the metrics (:mod:`frictobs.simulation.metrics`), and
:class:`BatchResult` the metrics of many runs. All serialise to plain JSON (``to_dict``); a
result's series also to CSV (written atomically).
"""

from __future__ import annotations

import csv
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from frictobs.io.atomic import atomic_path
from frictobs.model.friction import FrictionModel
from frictobs.simulation.metrics import SimulationMetrics

__all__ = ["BatchResult", "SimulationResult", "SimulationSetup"]


@dataclass(frozen=True)
class SimulationSetup:
    """What was simulated (for reports and the JSON of ``frictobs simulate``).

    ``T`` is the duration run (a whole number of steps or samples, within half of one of
    ``T_requested``); ``record_every`` the recording stride actually used; ``certified`` is
    None without a design, else whether the design passed its re-check (``certificate_failures``
    lists what failed); ``envelope_caveat`` why eq. (15) does not apply ("" when it does).
    """

    plant: str
    model: str
    mode: str
    T: float
    T_requested: float
    dt: float
    rate: float | None
    substeps: int
    quantize: float | None
    gear_ratio: float
    quantum: float
    noise: float
    seed: Any
    compensation: bool
    compensation_gain: float
    deadzone: float
    compensator_matches_plant: bool
    friction_step: str
    L: list
    k: list
    N: list
    x0: list
    xhat0: list
    backend: str
    record_every: int
    max_steps: int
    divergence_bound: float
    envelope_caveat: str
    certified: bool | None
    certificate_failures: tuple[str, ...] = ()
    scheme: str | None = None  # the sampled controller's step ("zoh", "implicit"); None: continuous
    reference: dict | None = None  # the reference followed (Reference.to_dict); None: regulation
    feedback: str = "observer"  # what N acts on ("observer"; "difference": velocity-feedback-only)
    load_torque: float = 0.0  # the simulated plant's constant load torque d [N m]
    load_state: bool = False  # the controller's observer has a load state (outside Theorem 1)
    units: str = "rotary"  # the plant's system of units (frictobs.model.units)

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["certificate_failures"] = list(self.certificate_failures)
        if self.units == "rotary":  # the rotary JSON as it was before plants had units
            del out["units"]
        return out

    @property
    def uncertified(self) -> str:
        """ "" unless the run is of a design that failed its re-check: then a one-line mark."""
        if self.certified is not False:
            return ""
        return "UNCERTIFIED design (failed its re-check: " + "; ".join(self.certificate_failures) + ")"


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """Time series and metrics of one closed-loop run.

    Arrays are sampled at the outer steps ``t_k`` (every ``setup.record_every``-th one and the
    last); ``u``, ``friction`` and ``mode`` describe the step that starts at ``t_k``. A diverged
    run ends with the state that left the bound (u, friction, v_hat and y_meas NaN there).

    Attributes
    ----------
    t : (R,) array
        Time [s].
    x, xhat : (R, n) arrays
        Plant state and observer estimate (arm: [rad, rad/s]).
    y : (R, m) array
        True output C x [rad].
    y_meas : (R, m) array
        The measurement the controller used (noise, quantisation) [rad].
    u : (R,) array
        Applied input (eq. 10) [N m].
    friction : (R,) array
        Plant friction force, the selection of F(v) the solution uses (mean over the substeps
        of a sample) [N m].
    v_hat : (R,) array
        Argument of the compensation, E xh + k (y_meas - C xh) (eq. 10) [rad/s].
    mode : (R,) int8 array
        0 stick, +1 / -1 sliding with positive / negative velocity.
    metrics : SimulationMetrics
    setup : SimulationSetup
    x_ref : (R, n) array or None
        The reference state x_r at the recorded samples (None: regulation to the origin).
    """

    t: np.ndarray
    x: np.ndarray
    xhat: np.ndarray
    y: np.ndarray
    y_meas: np.ndarray
    u: np.ndarray
    friction: np.ndarray
    v_hat: np.ndarray
    mode: np.ndarray
    metrics: SimulationMetrics
    setup: SimulationSetup
    E: np.ndarray = field(repr=False)
    C: np.ndarray = field(repr=False)
    x_ref: np.ndarray | None = field(default=None, repr=False)

    @property
    def tracking_error(self) -> np.ndarray:
        """Position error p - p_r at the recorded samples [rad] (a run with a reference)."""
        if self.x_ref is None:
            raise AttributeError("tracking_error: the run followed no reference")
        return self.x[:, 0] - self.x_ref[:, 0]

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
                "y_meas": self.y_meas.tolist(), "u": self.u.tolist(), "friction": self.friction.tolist(),
                "v_hat": self.v_hat.tolist(), "mode": self.mode.tolist(),
            }  # fmt: skip
            if self.x_ref is not None:
                out["series"]["x_ref"] = self.x_ref.tolist()
        return out

    def csv_header(self) -> list[str]:
        n, m = self.x.shape[1], self.y.shape[1]
        return (
            ["t"] + [f"x{i + 1}" for i in range(n)] + [f"xhat{i + 1}" for i in range(n)]
            + [f"y{i + 1}" for i in range(m)] + [f"y_meas{i + 1}" for i in range(m)]
            + ["u", "friction", "v_hat", "mode"]
            + ([] if self.x_ref is None else [f"x_ref{i + 1}" for i in range(n)])
        )  # fmt: skip

    def write_csv(self, path: str | Path) -> Path:
        """Write the series as CSV (columns :meth:`csv_header`, floats round-trip exactly; a run
        with a reference ends each row with x_ref), atomically: on failure the previous file is
        left as it was. An uncertified design's run starts with a ``# UNCERTIFIED ...`` comment
        line."""
        cols = [self.t[:, None], self.x, self.xhat, self.y, self.y_meas, self.u[:, None],
                self.friction[:, None], self.v_hat[:, None]]  # fmt: skip
        table = np.hstack(cols)
        with atomic_path(path, what="CSV file") as tmp, open(tmp, "w", encoding="utf-8", newline="") as fh:
            if self.setup.uncertified:
                fh.write(f"# {self.setup.uncertified}\n")
            writer = csv.writer(fh, lineterminator="\n")
            writer.writerow(self.csv_header())
            for start in range(0, table.shape[0], 10_000):  # in blocks: bounded memory
                block = slice(start, start + 10_000)
                refs = [()] * len(self.mode[block]) if self.x_ref is None else self.x_ref[block].tolist()
                for row, mode, ref in zip(
                    table[block].tolist(), self.mode[block].tolist(), refs, strict=True
                ):
                    writer.writerow([*map(repr, row), mode, *map(repr, ref)])
        return Path(path)


@dataclass(frozen=True, eq=False)
class BatchResult:
    """Metrics of many runs (:func:`frictobs.simulation.simulate_batch`), one row per member.

    Attributes
    ----------
    frictions, compensators : tuple of FrictionModel
        Plant friction and compensator friction of each member.
    seeds : tuple
        Noise seed of each member.
    x_final, xhat_final : (B, n) arrays
        State and estimate at T (at the stop, for a diverged member).
    metrics : tuple of SimulationMetrics
        One per member, hunting included.
    setup : SimulationSetup
        Common set-up (``plant`` names the nominal plant; ``seed`` the first member's).
    """

    frictions: tuple[FrictionModel, ...]
    compensators: tuple[FrictionModel, ...]
    seeds: tuple
    x_final: np.ndarray
    xhat_final: np.ndarray
    metrics: tuple[SimulationMetrics, ...]
    setup: SimulationSetup

    def __len__(self) -> int:
        return len(self.metrics)

    def _column(self, name: str) -> np.ndarray:
        return np.array([getattr(m, name) for m in self.metrics])

    @property
    def steady_state_error(self) -> np.ndarray:
        """``|y(T)|_inf`` of every member [rad]."""
        return self._column("steady_state_error")

    @property
    def limit_cycle(self) -> np.ndarray:
        return self._column("limit_cycle")

    @property
    def hunting(self) -> np.ndarray:
        """The hunting verdict of every member."""
        return np.array([m.hunting.hunting for m in self.metrics])

    @property
    def diverged(self) -> np.ndarray:
        return self._column("diverged")

    def to_dict(self) -> dict[str, Any]:
        """Summary over members plus every member's metrics."""
        ess = self.steady_state_error
        return {
            "setup": self.setup.to_dict(),
            "members": len(self),
            "steady_state_error_max": float(ess.max()),
            "steady_state_error_median": float(np.median(ess)),
            "limit_cycles": int(self.limit_cycle.sum()),
            "hunting": int(self.hunting.sum()),
            "diverged": int(self.diverged.sum()),
            "metrics": [m.to_dict() for m in self.metrics],
        }
