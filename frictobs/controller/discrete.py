"""The designed controller as a sampled-data controller: ZOH observer, eq. (11), one step per sample.

With ``scheme="zoh"`` a controller running at ``rate`` [Hz] (period Ts = 1 / rate) does, at
each sample k (eq. 10-12 with the measurement held over the period):

1. measure y_k (already quantised by the encoder);
2. u_lin = N xh_k,  z_k = E xh_k + k (y_k - C xh_k)                          (eq. 10)
3. w_k = g+(z_k) for z_k > 0, -g-(-z_k) for z_k < 0, and at z_k = 0 the value
   min(max(u_lin, -Fs-), Fs+) of Remark 1 (the same at |z_k| < deadzone)     (eq. 11)
4. output u_k = sat(u_lin + c w_k) (c = 1, the paper's; sat the drive's torque limit, the
   identity without one: :mod:`frictobs.controller.saturation`), held over the period;
5. xh_{k+1} = Phi xh_k + Gam y_k + GamB d_k, (Phi, Gam, GamB) the zero-order hold of
   (A + B N - L C, [L, B]) (eq. 12) and d_k = u_k - (u_lin + c w_k) the saturation deficit: the
   observer is fed the applied torque (d_k = 0, and no GamB term, below the limit).

With a reference (``tracking=True``; :mod:`frictobs.controller.tracking`) the step takes the
sample's reference state x_r and feedforward torque u_ff: ``rho = u_ff - N x_r``, the linear
part is ``u_lin = N xh_k + rho`` (in step 3 as well) and the observer is fed
``GamB (rho + d_k)`` (zoh) or steps with the applied torque as before (implicit, whose held
compensation is ``u_prev - rho_prev - N xh``).

These are the operations, in this order and with the same summation order, of the sampled
branch of the simulator's kernel (:mod:`frictobs.simulation`, ``Sampling(rate=...)``): steps 2-4
are :func:`controller_output`, step 5 :func:`observer_step`, the discretisation is
:func:`frictobs.controller.observer.sampled_observer` (the simulator's) and the compensation
:func:`frictobs.controller.compensation.compensation` (the function the kernel compiles), so
:meth:`step` returns the torque the simulator applies, bit for bit (``tests/test_export.py``).
The python-control bridge (:func:`frictobs.interop.control.controller_system`) steps with
:meth:`DiscreteController.advance`, the pure map :meth:`DiscreteController.step` calls.

With ``scheme="implicit"``, the default (:data:`DEFAULT_SCHEME`, chosen by
``benchmarks/bench_schemes.py``: it stops the quantisation hunting of the ZOH step), the step is
the backward-Euler, set-valued one of
:mod:`frictobs.controller.implicit` instead (the observer advanced to the sample with that
sample's y and the torque held over the period just ended, the friction estimate solved at the
new friction argument, then ``u = N xh + w``, ``w = c f`` while the observer slides and moved
towards ``c f`` at a bounded rate while it sticks): :func:`~frictobs.controller.implicit.implicit_step`,
the function the kernel compiles for ``Sampling(scheme="implicit")``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from frictobs._validate import MAX_ENTRY as MAX_INITIAL
from frictobs._validate import as_measurements, as_positive
from frictobs.controller.compensation import compensation, friction_rows, remedies
from frictobs.controller.implicit import ImplicitMatrices, branch_margins, implicit_matrices, implicit_step
from frictobs.controller.observer import sampled_observer, sampled_observer_input
from frictobs.controller.saturation import NO_LIMIT, saturate, torque_limits
from frictobs.controller.tracking import reference_torque
from frictobs.errors import InputError
from frictobs.model.friction import FrictionModel
from frictobs.model.problem import ProblemAndGains
from frictobs.model.units import as_units_name

__all__ = [
    "DEFAULT_SCHEME",
    "SCHEMES",
    "DiscreteController",
    "controller_output",
    "discrete_controller",
    "observer_step",
]

#: The controller schemes: ``"zoh"`` (eq. 12 by zero-order hold, eq. 11 at the held state) and
#: ``"implicit"`` (backward Euler with the friction estimate set-valued and implicit).
SCHEMES = ("zoh", "implicit")
#: The scheme of ``discrete_controller``, ``Sampling`` and the command line when none is given.
DEFAULT_SCHEME = "implicit"


def controller_output(
    N: Sequence[float],
    E: Sequence[float],
    C: Sequence[Sequence[float]],
    k: Sequence[float],
    xh: Sequence[float],
    y: Sequence[float],
    rows: np.ndarray,
    *,
    deadzone: float = 0.0,
    gain: float = 1.0,
    rho: float = 0.0,
) -> float:
    """u = N xh + rho + c F(z), z = E xh + k (y - C xh) (eq. 10, 11): the kernel's sums, in its order.

    Parameters
    ----------
    N, E : sequences of n floats
        Feedback gain and velocity row.
    C : m rows of n floats
        Output matrix of the model.
    k : sequence of m floats
        Weighting of eq. (10).
    xh : sequence of n floats
        Observer state.
    y : sequence of m floats
        Measurement (a NaN gives a NaN torque, as in the simulator).
    rows : (2, NFR) array
        The compensator's friction rows (:func:`~frictobs.controller.compensation.friction_rows`).
    deadzone, gain : float
        The lab remedies (0 and 1: the paper's).
    rho : float
        The reference torque ``u_ff - N x_r`` (:func:`~frictobs.controller.tracking.reference_torque`;
        0: regulation to the origin).
    """
    n, m = len(xh), len(k)
    ulin = 0.0
    for j in range(n):
        ulin += N[j] * xh[j]
    ulin = ulin + rho
    vh = 0.0
    for j in range(n):
        vh += E[j] * xh[j]
    for io in range(m):
        cx = 0.0
        for j in range(n):
            cx += C[io][j] * xh[j]
        vh += k[io] * (y[io] - cx)
    return ulin + float(compensation(rows, vh, ulin, deadzone, gain))


def observer_step(
    Phi: Sequence[Sequence[float]], Gam: Sequence[Sequence[float]], xh: Sequence[float], y: Sequence[float]
) -> list[float]:
    """xh_{k+1} = Phi xh_k + Gam y_k (eq. 12 discretised), summed as the kernel does."""
    n, m = len(xh), len(y)
    new = []
    for j in range(n):
        acc = 0.0
        for jj in range(n):
            acc += Phi[j][jj] * xh[jj]
        for io in range(m):
            acc += Gam[j][io] * y[io]
        new.append(acc)
    return new


@dataclass(frozen=True, eq=False)
class DiscreteController:
    """A sampled-data observer-based friction compensator (module docstring).

    Attributes
    ----------
    rate : float
        Sample rate [Hz]; the period is ``Ts = 1 / rate`` [s].
    Phi : (n, n) array
        Observer transition over one period, exp((A + B N - L C) Ts) [-].
    Gam : (n, m) array
        Observer response to the held measurement, int_0^Ts exp((A + B N - L C) s) ds L.
    C : (m, n) array
        Output matrix of the model (the measured coordinates).
    E : (1, n) array
        Velocity row of the model (the friction argument z = E xh + k (y - C xh)).
    k : (m,) array
        Weighting of eq. (10).
    N : (1, n) array
        State feedback, u = N xh [N m per unit of state].
    friction : FrictionModel
        The compensator's friction model (eq. 28-30), both branches.
    xh0 : (n,) array
        Observer state after :meth:`reset`.
    compensation_gain : float
        c of the compensation, u = N xh + c F(z) (1: the paper's, the only value Theorem 1 covers).
    deadzone : float
        |z| < deadzone takes the z = 0 value of eq. (11) [rad/s] (0: none, Theorem 1's).
    name : str
        Name of the plant the controller was designed for.
    implicit : ImplicitMatrices or None
        The constants of the implicit step (``scheme == "implicit"``); None: the ZOH step with
        ``Phi`` and ``Gam``.
    max_torque : (lo, hi) or None
        The drive's torque limit [N m] (or ``U`` for ``[-U, U]``): the output is saturated to it
        and the observer fed the saturated torque. None: no limit.
    GamB : (n,) array or None
        ZOH scheme with a limit or a reference: the observer's response over one period to a
        torque held through B, int_0^Ts exp((A + B N - L C) s) ds B (needed with ``max_torque``
        or ``tracking``).
    tracking : bool
        The step takes a reference sample ``(x_r, u_ff)`` (module docstring); the C header's
        step then takes ``xr[FROBS_N]`` and ``uff``.
    """

    rate: float
    Phi: np.ndarray
    Gam: np.ndarray
    C: np.ndarray
    E: np.ndarray
    k: np.ndarray
    N: np.ndarray
    friction: FrictionModel
    xh0: np.ndarray
    compensation_gain: float = 1.0
    deadzone: float = 0.0
    name: str = ""
    implicit: ImplicitMatrices | None = None
    max_torque: tuple[float, float] | None = None
    GamB: np.ndarray | None = None
    tracking: bool = False
    units: str = "rotary"  # the plant's system of units (frictobs.model.units): what y and u are in
    _xh: list = field(default_factory=list, init=False, repr=False)
    _u: list = field(default_factory=list, init=False, repr=False)
    _rho: list = field(default_factory=list, init=False, repr=False)
    _imp: tuple = field(default=(), init=False, repr=False)
    _rows: Any = field(default=None, init=False, repr=False)
    _flat: tuple = field(default=(), init=False, repr=False)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "rate", as_positive("rate", self.rate))
        n = np.asarray(self.Phi).shape[0] if np.ndim(self.Phi) == 2 else 0
        if n == 0:
            raise InputError(f"Phi must be an (n, n) matrix, received shape {np.shape(self.Phi)}")
        k = np.atleast_1d(np.asarray(self.k, dtype=float))
        m = k.size
        shapes = {"Phi": (n, n), "Gam": (n, m), "C": (m, n), "E": (1, n), "N": (1, n), "xh0": (n,)}
        for name, shape in shapes.items():
            a = np.array(getattr(self, name), dtype=float)
            if a.shape != shape:
                raise InputError(f"{name} must have shape {shape} (n = {n}, m = {m}), received {a.shape}")
            if not np.all(np.isfinite(a)):
                raise InputError(f"{name} must be finite, received {a.tolist()}")
            a.setflags(write=False)
            set_(self, name, a)
        k.setflags(write=False)
        set_(self, "k", k)
        if float(np.max(np.abs(self.xh0))) > MAX_INITIAL:
            raise InputError(
                f"xh0 has an entry of magnitude {float(np.max(np.abs(self.xh0))):.3g}, beyond what the "
                f"controller can follow in double precision (at most {MAX_INITIAL:g}, as for the "
                "simulator's initial states); change the units"
            )
        if not isinstance(self.friction, FrictionModel):
            raise InputError(
                f"friction must be a frictobs FrictionModel, received {type(self.friction).__name__}"
            )
        gain, deadzone = remedies(self.compensation_gain, self.deadzone)  # the simulator's checks
        set_(self, "compensation_gain", gain)
        set_(self, "deadzone", deadzone)
        rows = friction_rows(self.friction)
        rows.setflags(write=False)
        set_(self, "_rows", rows)
        # plain floats for the scalar loop of step (the kernel's arithmetic, in its order)
        set_(
            self, "_flat",
            (self.Phi.tolist(), self.Gam.tolist(), self.C.tolist(), self.E.ravel().tolist(),
             self.k.tolist(), self.N.ravel().tolist()),
        )  # fmt: skip
        set_(self, "max_torque", torque_limits(self.max_torque, name="max_torque"))
        if self.GamB is not None:
            gb = np.array(self.GamB, dtype=float).ravel()
            if gb.shape != (n,) or not np.all(np.isfinite(gb)):
                raise InputError(f"GamB must be finite of shape ({n},), received {np.shape(self.GamB)}")
            gb.setflags(write=False)
            set_(self, "GamB", gb)
        elif self.max_torque is not None and self.implicit is None:
            raise InputError("GamB is needed with max_torque (the ZOH observer is fed the applied torque)")
        if not isinstance(self.tracking, (bool, np.bool_)):
            raise InputError(f"tracking must be True or False, received {self.tracking!r}")
        set_(self, "tracking", bool(self.tracking))
        if self.tracking and self.GamB is None and self.implicit is None:
            raise InputError("GamB is needed with tracking (the ZOH observer is fed the reference torque)")
        set_(self, "_xh", self.xh0.tolist())
        set_(self, "_u", [0.0])
        set_(self, "_rho", [0.0])
        if self.implicit is not None:
            imp = self.implicit
            if not isinstance(imp, ImplicitMatrices):
                raise InputError(f"implicit must be ImplicitMatrices or None, received {type(imp).__name__}")
            if imp.G.shape != (n, n) or imp.GL.shape != (n, m):
                raise InputError(f"implicit has G {imp.G.shape}, GL {imp.GL.shape}; needs n = {n}, m = {m}")
            if deadzone > 0.0:
                raise InputError(
                    "`deadzone` must be 0 with the implicit scheme (its observer sticks by itself)"
                )
            cr0, cr1 = branch_margins(self.friction, imp.b)
            set_(self, "_imp", (*imp.flat(), 1.0 / imp.b, 1.0 / cr0, 1.0 / cr1))

    # -- views ---------------------------------------------------------------------------
    @property
    def n(self) -> int:
        return self.Phi.shape[0]

    @property
    def m(self) -> int:
        return self.k.size

    @property
    def scheme(self) -> str:
        """``"implicit"`` or ``"zoh"``."""
        return "zoh" if self.implicit is None else "implicit"

    @property
    def implicit_constants(self) -> tuple[float, float, float]:
        """``(1 / b, 1 / (1 + b lambda+), 1 / (1 + b lambda-))`` of the implicit step (as it uses them)."""
        if self.implicit is None:
            raise InputError("implicit_constants: the controller's scheme is 'zoh'")
        return self._imp[4], self._imp[5], self._imp[6]

    @property
    def Ts(self) -> float:
        """Sample period 1 / rate [s]."""
        return 1.0 / self.rate

    @property
    def state(self) -> np.ndarray:
        """A copy of the observer state xh_k (the state the next :meth:`step` uses)."""
        return np.array(self._xh)

    # -- stepping ------------------------------------------------------------------------
    def reset(self) -> None:
        """Set the observer state to ``xh0`` (and, implicit scheme, the held torque to 0)."""
        self._xh[:] = self.xh0.tolist()
        self._u[0] = 0.0
        self._rho[0] = 0.0

    def advance(
        self,
        xh: Sequence[float],
        u_prev: float,
        y: Sequence[float],
        *,
        rho_prev: float = 0.0,
        rho: float = 0.0,
    ) -> tuple[float, list[float]]:
        """One sample as a pure map, with no checks: ``(u_k, xh_next)`` from the observer state
        ``xh`` (n floats), the torque ``u_prev`` applied over the period just ended [N m] (the
        implicit step's observer input; the ZOH step does not read it) and the m measurements
        ``y`` (floats); for a ``tracking`` controller ``rho = u_ff - N x_r`` of this sample and
        ``rho_prev`` of the last one (:func:`frictobs.controller.tracking.reference_torque`).
        The operations of :meth:`step` (which calls it), so of the simulator's kernel: a NaN
        measurement gives a NaN torque and state, as in the simulator. The state is left alone;
        :func:`frictobs.interop.control.controller_system` steps with it."""
        Phi, Gam, C, E, kv, N = self._flat
        c, dz = self.compensation_gain, self.deadzone
        lo, hi = NO_LIMIT if self.max_torque is None else self.max_torque
        with np.errstate(all="ignore"):  # an overflow gives inf or NaN; step refuses it
            if self.implicit is None:
                ud = controller_output(N, E, C, kv, xh, y, self._rows, deadzone=dz, gain=c, rho=rho)
                u = saturate(ud, lo, hi)
                new = observer_step(Phi, Gam, xh, y)
                if self.tracking:  # fed the reference torque and the deficit (the kernel's GamB dext)
                    d = (0.0 if u == ud or u != u else u - ud) + rho
                    new = [v + g * d for v, g in zip(new, self.GamB.tolist(), strict=True)]
                elif (
                    self.max_torque is not None and u != ud
                ):  # fed the applied torque (the kernel adds GamB d, d = 0 below the limit)
                    d = u - ud
                    new = [v + g * d for v, g in zip(new, self.GamB.tolist(), strict=True)]
            else:
                G, GB, GL, H, ib, icr0, icr1 = self._imp
                new = [0.0] * len(xh)
                ulin, w, _ = implicit_step(
                    G, GB, GL, H, kv, N, self._rows, self.implicit.b, ib, icr0, icr1, self.implicit.theta, c,
                    xh, y, u_prev, new, rho_prev, rho,
                )  # fmt: skip
                u = saturate(float(ulin + w), lo, hi)
        return u, new

    def step(self, y: float | Sequence[float], *, reference: Any = None) -> float:
        """One sample: measure ``y`` (m values, already quantised), return the torque u_k to hold
        over the next period [N m], and advance the observer (ZOH: to xh_{k+1}; implicit: to
        xh_k, solved with y_k and the previous torque): :meth:`advance` on the controller's
        state, refused (state unchanged) when the result is not finite. ``reference`` is the
        sample's ``(x_r, u_ff)`` (n values and the feedforward torque [N m]) of a ``tracking``
        controller; None: x_r = 0, u_ff = 0."""
        xh = self._xh
        m = self.m
        ys = as_measurements(y, m)
        rho = 0.0
        if reference is not None:
            if not self.tracking:
                raise InputError(
                    "step(reference=...): this controller was built without tracking; build it with "
                    "discrete_controller(..., tracking=True)"
                )
            xr, uff = _reference_sample(reference, len(xh))
            rho = reference_torque(self._flat[5], xr, uff)
        u, new = self.advance(xh, self._u[0], ys, rho_prev=self._rho[0], rho=rho)
        if not (math.isfinite(u) and all(math.isfinite(v) for v in new)):
            raise InputError(
                f"step({ys if m > 1 else ys[0]!r}): the torque or the next observer state is not finite "
                "in double precision (the measurement is out of any range the design can follow); "
                "the observer state is left as it was"
            )
        xh[:] = new
        self._u[0] = u
        self._rho[0] = rho
        return u

    def run(self, ys: Any, *, xr: Any = None, uff: Any = None) -> np.ndarray:
        """:meth:`reset`, then :meth:`step` over a sequence of measurements ((K,) or (K, m))
        and, for a tracking controller, the reference samples ``xr`` (K, n) and ``uff`` (K,);
        returns the K torques [N m]."""
        seq = np.asarray(ys, dtype=float)
        if seq.ndim == 1 and self.m > 1:
            raise InputError(f"run needs a (K, {self.m}) array of measurements, received shape {seq.shape}")
        self.reset()
        if (xr is None) != (uff is None):
            raise InputError("run: give both xr and uff (the reference samples), or neither")
        if xr is None:
            return np.array([self.step(v) for v in seq])
        xr = np.asarray(xr, dtype=float).reshape(-1, self.n)
        uff = np.asarray(uff, dtype=float).ravel()
        if xr.shape[0] != seq.shape[0] or uff.size != seq.shape[0]:
            raise InputError(
                f"run: {seq.shape[0]} measurements but {xr.shape[0]} x_r rows and {uff.size} u_ff values"
            )
        return np.array(
            [self.step(v, reference=(r, f)) for v, r, f in zip(seq, xr.tolist(), uff.tolist(), strict=True)]
        )

    # -- JSON ----------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """The controller's numbers (API shapes: Gam n x m, C m x n, E and N 1 x n, k m)."""
        return {
            "name": self.name,
            "rate": self.rate,
            "Ts": self.Ts,
            "Phi": self.Phi.tolist(),
            "Gam": self.Gam.tolist(),
            "C": self.C.tolist(),
            "E": self.E.tolist(),
            "k": self.k.tolist(),
            "N": self.N.tolist(),
            "xh0": self.xh0.tolist(),
            "friction": self.friction.to_dict(),
            "compensation_gain": self.compensation_gain,
            "deadzone": self.deadzone,
            "scheme": self.scheme,
            **({} if self.implicit is None else {"implicit": self.implicit.to_dict()}),
            **({} if self.max_torque is None else {"max_torque": list(self.max_torque)}),
            **({} if self.GamB is None else {"GamB": self.GamB.tolist()}),
            **({"tracking": True} if self.tracking else {}),
            **({} if self.units == "rotary" else {"unit_system": self.units}),
        }

    @classmethod
    def from_dict(cls, data: Any, *, source: str = "controller") -> DiscreteController:
        if not isinstance(data, dict):
            raise InputError(f"{source} must be a JSON object, received {type(data).__name__}")
        keys = ("rate", "Phi", "Gam", "C", "E", "k", "N", "xh0", "friction")
        missing = [key for key in keys if key not in data]
        if missing:
            raise InputError(
                f"{source} lacks {missing}; give a controller JSON (frictobs.io.export.controller_json, "
                "the export command's json format)"
            )
        try:
            friction = FrictionModel.from_dict(data["friction"])
        except (TypeError, KeyError, AttributeError) as exc:
            raise InputError(f"{source}: friction is malformed ({exc}); re-export the controller") from None
        scheme = data.get("scheme", "zoh")
        if scheme not in SCHEMES:
            raise InputError(f"{source}: scheme must be one of {list(SCHEMES)}, received {scheme!r}")
        implicit = None
        if scheme == "implicit":
            if "implicit" not in data:
                raise InputError(f"{source}: scheme 'implicit' without its 'implicit' matrices; re-export")
            n, m = np.shape(data["Phi"])[0], len(np.atleast_1d(data["k"]))
            implicit = ImplicitMatrices.from_dict(data["implicit"], n=n, m=m, source=source)
        try:
            return cls(
                rate=data["rate"], Phi=data["Phi"], Gam=data["Gam"], C=data["C"], E=data["E"], k=data["k"],
                N=data["N"], friction=friction, xh0=data["xh0"],
                compensation_gain=data.get("compensation_gain", 1.0), deadzone=data.get("deadzone", 0.0),
                name=str(data.get("name", "")), implicit=implicit, max_torque=data.get("max_torque"),
                GamB=data.get("GamB"), tracking=data.get("tracking", False),
                units=as_units_name(data.get("unit_system", "rotary"), what=f"{source}: unit_system"),
            )  # fmt: skip
        except (TypeError, ValueError) as exc:
            raise InputError(f"{source}: a matrix is malformed ({exc}); re-export the controller") from None


def _reference_sample(reference: Any, n: int) -> tuple[list[float], float]:
    """``(x_r, u_ff)`` of a step checked: n finite numbers and one finite number."""
    try:
        xr, uff = reference
        xr_v = [float(v) for v in np.ravel(np.asarray(xr, dtype=float))]
        uff_v = float(uff)
    except (TypeError, ValueError):
        raise InputError(
            f"step(reference=...) needs (x_r, u_ff): {n} reference states and the feedforward torque, "
            f"received {reference!r:.80}"
        ) from None
    if len(xr_v) != n or not all(math.isfinite(v) for v in [*xr_v, uff_v]):
        raise InputError(
            f"step(reference=...) needs {n} finite x_r values and a finite u_ff, received {reference!r:.80}"
        )
    return xr_v, uff_v


def discrete_controller(
    design: Any,
    rate: float,
    *,
    xh0: Any = None,
    compensation_gain: float = 1.0,
    deadzone: float = 0.0,
    scheme: str | None = None,
    tracking: bool = False,
) -> DiscreteController:
    """The sampled controller of ``design`` at ``rate`` [Hz] (module docstring).

    Parameters
    ----------
    design : Design
        A design (``frictobs.synthesize``, ``frictobs.load_design``) with a feedback gain N.
    rate : float
        Sample rate [Hz].
    xh0 : (n,) array_like, optional
        Observer state after ``reset()`` (default zeros).
    compensation_gain, deadzone : float
        The lab remedies of ``frictobs simulate`` (outside Theorem 1); defaults are the paper's
        (the implicit scheme takes no dead-zone).
    scheme : {"zoh", "implicit"}, optional
        The step (module docstring): the ZOH observer with eq. (11), or the implicit
        backward-Euler set-valued step of :mod:`frictobs.controller.implicit` (default
        :data:`DEFAULT_SCHEME`).
    tracking : bool
        The step takes a reference sample (x_r, u_ff) (:mod:`frictobs.controller.tracking`).
    """
    scheme = DEFAULT_SCHEME if scheme is None else scheme
    if scheme not in SCHEMES:
        raise InputError(f"scheme must be one of {list(SCHEMES)}, received {scheme!r}")
    if not isinstance(design, ProblemAndGains):
        raise InputError(f"design must be a frictobs Design, received {type(design).__name__}")
    if design.N is None:
        raise InputError("the design has no feedback gain N; synthesise it with poles (Theorem 2)")
    model = design.plant
    if model.friction is None:
        raise InputError(f"plant {model.name!r} has no friction model; the compensation (11) needs one")
    rate = as_positive("rate", rate)
    Ts = 1.0 / rate
    if not math.isfinite(Ts) or Ts <= 0.0:
        raise InputError(f"rate = {rate:g} Hz gives no finite sample period")
    Phio, Gamo = sampled_observer(model, design.gains, Ts)
    if not (np.all(np.isfinite(Phio)) and np.all(np.isfinite(Gamo))):
        raise InputError(f"the observer overflows over one period at {rate:g} Hz; raise the rate")
    x0 = np.zeros(model.n) if xh0 is None else np.asarray(xh0, dtype=float).ravel()
    implicit = None
    GamB = None
    if scheme == "implicit":
        implicit = implicit_matrices(model.A, model.B, model.C, model.E, design.L, design.k, Ts)
    elif model.max_torque is not None or tracking:
        GamB = sampled_observer_input(model, design.gains, Ts)
    return DiscreteController(
        rate=rate, Phi=Phio, Gam=Gamo, C=model.C, E=model.E, k=design.k, N=design.N, friction=model.friction,
        xh0=x0, compensation_gain=compensation_gain, deadzone=deadzone, name=model.name, implicit=implicit,
        max_torque=model.max_torque, GamB=GamB, tracking=tracking, units=model.units,
    )  # fmt: skip
