"""Bridge to python-control: plants from a ``StateSpace``, the designed controller as systems.

python-control is imported inside the functions, so ``import frictobs`` and the command line do
not pay for it. Conventions, the same as frictobs' API and JSON:

* u = N x: N is (1, n) and is **minus** the K of ``control.place`` / ``control.lqr``
  (which use u = -K x);
* k is a row over the m outputs, shape (m,); L is (n, m); E is (1, n) (p x n, and B n x p, for
  p friction elements: :func:`multi_plant_from_statespace`);
* the observer of eq. (12) is xh' = (A + B N - L C) xh + L y; its outputs are N xh and the
  friction argument z = E xh + k (y - C xh) = (E - k C) xh + k y (eq. 10);
* the controller's output is u = N xh + F(z), the compensation of eq. (11), with
  min(max(N xh, -Fs-), Fs+) at z = 0 (Remark 1);
* with ``tracking=True`` the controller has the further inputs ``xr`` (n, the reference state)
  and ``uff`` (the feedforward torque): u = N xh + rho + F(z), rho = uff - N xr, and the
  observer is fed B rho (:mod:`frictobs.controller.tracking`).

With ``rate`` the systems are discrete-time (dt = 1 / rate). ``observer_system(rate)`` is the
observer discretised by zero-order hold exactly as the simulator's ZOH scheme does: the state
update is xh_{k+1} = Phi xh_k + Gam y_k. ``controller_system(rate, scheme=...)`` steps with the
exported controller's own step (:func:`frictobs.controller.discrete.discrete_controller`, the
scheme :data:`~frictobs.controller.discrete.DEFAULT_SCHEME` unless given): the ZOH step, or the
implicit backward-Euler, set-valued step of :mod:`frictobs.controller.implicit`. For p friction
elements (a :class:`~frictobs.synthesis.multi.MultiDesign` and its N) ``controller_system(design,
N, rate=...)`` is :func:`multi_controller_system`: the sampled p-element controller of
:mod:`frictobs.controller.multi`, stepping with its ``advance``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from frictobs._validate import as_matrix, as_positive
from frictobs.controller.compensation import friction_rows
from frictobs.controller.discrete import controller_output, discrete_controller
from frictobs.controller.observer import observer_matrix, sampled_observer
from frictobs.controller.saturation import saturate
from frictobs.controller.tracking import reference_torque
from frictobs.errors import InputError
from frictobs.model.friction import FrictionModel
from frictobs.model.plant import Plant
from frictobs.model.problem import ProblemAndGains

__all__ = [
    "controller_system",
    "is_statespace",
    "multi_controller_system",
    "multi_plant_from_statespace",
    "observer_system",
    "plant_from_statespace",
]


def is_statespace(obj: Any) -> bool:
    """Whether ``obj`` is a python-control ``StateSpace`` (without importing python-control)."""
    return any(c.__name__ == "StateSpace" and c.__module__.startswith("control") for c in type(obj).__mro__)


def plant_from_statespace(
    sys: Any, *, E: Any, friction: FrictionModel | None = None, name: str | None = None
) -> Plant:
    """The plant of eq. (9) with (A, B, C) of a continuous-time single-input ``StateSpace``.

    Parameters
    ----------
    sys : control.StateSpace
        x' = A x + B u, y = C x: one input (the torque), D = 0, continuous time.
    E : (1, n) array_like
        The friction velocity v = E x [rad/s].
    friction : FrictionModel, optional
        The friction element F of eq. (1).
    name : str, optional
        Label (default: the system's name).
    """
    _continuous_matrices(sys)
    if sys.ninputs != 1:
        raise InputError(
            f"the system has {sys.ninputs} inputs; a frictobs Plant has one (the torque B u, with the "
            "friction in the same direction): select it with sys[:, j], or build a plant with one "
            "friction element per input with multi_plant_from_statespace"
        )
    n = sys.nstates
    E = as_matrix("E", E, (1, n))
    label = name if name is not None else (sys.name or "plant")
    # the matrices as they are: Plant refuses complex entries (a cast to float would drop them)
    return Plant(A=sys.A, B=sys.B, C=sys.C, E=E, friction=friction, name=str(label))


def _continuous_matrices(sys: Any) -> None:
    """Refuse what is not a continuous-time ``StateSpace`` with D = 0 (one line each)."""
    if not is_statespace(sys):
        raise InputError(
            f"expected a control.StateSpace, received {type(sys).__name__}; convert a transfer "
            "function with control.ss(...)"
        )
    if sys.dt not in (0, None):
        raise InputError(
            f"the system is discrete-time (dt = {sys.dt}); give the continuous-time plant, frictobs "
            "discretises it itself"
        )
    D = as_matrix("D", sys.D, (None, None))  # a complex D is refused, not cast
    if np.any(D != 0.0):
        raise InputError(
            f"the system has a direct feedthrough D = {D.ravel().tolist()}; the plant of eq. (9) has "
            "y = C x (D = 0); measure a state, not the input"
        )


def multi_plant_from_statespace(
    sys: Any,
    *,
    E: Any,
    frictions: Any = None,
    lambdas: Any = None,
    name: str | None = None,
    units: str | tuple[str, ...] = "rotary",
    actuated: bool | tuple[bool, ...] = True,
) -> Any:
    """A plant with p friction elements from a continuous-time ``StateSpace`` with p inputs.

    Input i is the torque (or force) of element i, entering along the same column of B as that
    element's friction: x' = A x - B F(E x) + B u, y = C x (:class:`~frictobs.model.multi.MultiPlant`).

    Parameters
    ----------
    sys : control.StateSpace
        x' = A x + B u, y = C x: p inputs, D = 0, continuous time.
    E : (p, n) array_like
        The friction velocities v = E x [rad/s or m/s], row i for element i.
    frictions : sequence of p FrictionModel, optional
        The friction elements F_i (needed for simulation); with ``lambdas`` omitted their sector
        constants (eq. 5) are the lambda_i.
    lambdas : (p,) array_like, optional
        Sector constants lambda_i of eq. (5) [N m s/rad]; needed without ``frictions``.
    name : str, optional
        Label (default: the system's name).
    units, actuated
        As :class:`~frictobs.model.multi.MultiPlant` (one name or p names; which inputs exist: an
        element without an actuator keeps its column of B for the friction, its input unused).

    Raises
    ------
    InputError
        Not a continuous-time ``StateSpace`` with D = 0; E not p x n; neither ``frictions`` nor
        ``lambdas``; a friction list of another length than p (each model is checked against its
        lambda_i by :class:`~frictobs.model.multi.MultiPlant`).
    """
    from frictobs.model.multi import MultiPlant  # dispatch on the plant: no import of synthesis here

    _continuous_matrices(sys)
    n, p = sys.nstates, sys.ninputs
    E = as_matrix("E", E, (p, n))
    models = None
    if frictions is not None:
        models = tuple(frictions) if isinstance(frictions, (list, tuple)) else None
        if models is None or len(models) != p or not all(isinstance(m, FrictionModel) for m in models):
            raise InputError(
                f"frictions= must be a list of {p} FrictionModel (one per input of the system), "
                f"received {type(frictions).__name__}" + (f" of {len(models)}" if models is not None else "")
            )
    if lambdas is None:
        if models is None:
            raise InputError(
                "give lambdas= (p sector constants of eq. 5) or frictions= (p friction models, whose "
                "sector constants are then the lambdas)"
            )
        lambdas = [m.sector_constant() for m in models]
    label = name if name is not None else (sys.name or "plant")
    return MultiPlant(A=sys.A, B=sys.B, C=sys.C, E=E, lambdas=lambdas, name=str(label), frictions=models,
                      units=units, actuated=actuated)  # fmt: skip


def _signals(prefix: str, count: int) -> list[str]:
    return [prefix] if count == 1 else [f"{prefix}[{i}]" for i in range(count)]


def _observer_matrices(design: Any, rate: float | None) -> tuple[np.ndarray, np.ndarray, float]:
    """(Ao or Phi, L or Gam, dt) of the observer; dt = 0 in continuous time."""
    if not isinstance(design, ProblemAndGains):
        raise InputError(f"design must be a frictobs Design, received {type(design).__name__}")
    if design.N is None:
        raise InputError("the design has no feedback gain N; synthesise it with poles (Theorem 2)")
    if rate is None:
        return observer_matrix(design.plant, design.gains), design.L, 0
    Ts = 1.0 / as_positive("rate", rate)
    with np.errstate(all="ignore"):
        Phi, Gam = sampled_observer(design.plant, design.gains, Ts)
    if not (math.isfinite(Ts) and np.all(np.isfinite(Phi)) and np.all(np.isfinite(Gam))):
        raise InputError(
            f"rate = {rate:g} Hz: the observer over one sample period ({Ts:.3g} s) is not finite in "
            "double precision; give a rate the controller can run at"
        )
    return Phi, Gam, Ts


def observer_system(design: Any, *, rate: float | None = None) -> Any:
    """The linear observer-controller as a ``control.StateSpace``: input y (m), outputs
    ``u_lin`` = N xh and ``z`` = E xh + k (y - C xh) (module docstring); discrete with ``rate``."""
    import control

    p = design.plant
    F, G, dt = _observer_matrices(design, rate)
    k = design.k.reshape(1, -1)
    Cout = np.vstack([design.N, p.E - k @ p.C])
    Dout = np.vstack([np.zeros((1, p.m)), k])
    return control.ss(F, G, Cout, Dout, dt, inputs=_signals("y", p.m), outputs=["u_lin", "z"],
                      states=_signals("xh", p.n), name="frictobs_observer")  # fmt: skip


def controller_system(
    design: Any,
    N: Any = None,
    *,
    rate: float | None = None,
    scheme: str | None = None,
    tracking: bool = False,
    max_torque: Any = None,
) -> Any:
    """The whole controller, eq. (10)-(12), as a ``control.NonlinearIOSystem`` (``control.nlsys``):
    input y (m), output the applied torque u (module docstring); discrete with ``rate``.

    Parameters
    ----------
    design : Design
        A design with a feedback gain N and a friction model.
    rate : float, optional
        Sample rate [Hz]; None: the continuous controller, u = N xh + F(z).
    scheme : {"zoh", "implicit"}, optional
        The sampled controller's step (only with ``rate``; default
        :data:`frictobs.controller.discrete.DEFAULT_SCHEME`). ``"zoh"``: states xh, the output
        at sample k uses y_k and xh_k. ``"implicit"``: states ``(xh, u_prev)``, the observer
        state and the torque applied over the period just ended (and, with ``tracking``,
        ``rho_prev``, the last sample's reference torque); the output at sample k is the torque
        of the observer solved with y_k (:mod:`frictobs.controller.implicit`), so it has a
        direct feedthrough from y. The initial ``u_prev`` of
        :meth:`DiscreteController.reset <frictobs.controller.discrete.DiscreteController.reset>`
        is 0.
    tracking : bool
        The inputs are ``[y, xr, uff]`` (m + n + 1) and u = N xh + rho + F(z),
        ``rho = uff - N xr`` (a reference input; :mod:`frictobs.controller.tracking`).

    Without ``rate`` the output is :func:`frictobs.controller.discrete.controller_output`; with
    ``rate`` both the output and the state update are
    :meth:`DiscreteController.advance <frictobs.controller.discrete.DiscreteController.advance>`
    of :func:`frictobs.controller.discrete.discrete_controller` (the exported controller's
    step, so the simulator's): the same torque to the last bit, a NaN measurement included (it
    gives a NaN torque, as in the simulator; :meth:`DiscreteController.step` refuses it instead).

    For a :class:`~frictobs.synthesis.multi.MultiDesign` (p friction elements) pass its feedback
    ``N`` (p x n, or a :class:`~frictobs.synthesis.multi_feedback.MultiFeedback`) and ``rate``:
    the system of :func:`multi_controller_system` (``max_torque`` per element there). A p = 1
    design carries its N, and takes neither.
    """
    from frictobs.model.multi import MultiPlant  # dispatch on the plant: no import of synthesis here

    if isinstance(getattr(design, "plant", None), MultiPlant):
        if tracking:
            raise InputError(
                "tracking is for plants with one friction element only; omit `tracking` for p > 1"
            )
        return multi_controller_system(design, N, rate=rate, scheme=scheme, max_torque=max_torque)
    if N is not None or max_torque is not None:
        raise InputError(
            "`N` and `max_torque` are arguments of a p-element design (MultiDesign); a p = 1 design "
            "carries its N and its plant's torque limit"
        )
    import control

    F, G, dt = _observer_matrices(design, rate)
    p = design.plant
    if p.friction is None:
        raise InputError(f"plant {p.name!r} has no friction model; the compensation (11) needs one")
    if not isinstance(tracking, (bool, np.bool_)):
        raise InputError(f"tracking must be True or False, received {tracking!r}")
    n, m = p.n, p.m
    inputs = _signals("y", m) + ([f"xr[{i}]" for i in range(n)] + ["uff"] if tracking else [])
    xh_names = _signals("xh", n)
    N = design.N.ravel().tolist()

    def split(inp: np.ndarray) -> tuple[list[float], float]:
        """(y, rho) of the input vector ([y] or [y, xr, uff])."""
        vals = _floats(inp)
        if not tracking:
            return vals, 0.0
        return vals[:m], reference_torque(N, vals[m : m + n], vals[m + n])

    if rate is None:
        if scheme is not None:
            raise InputError(
                f"scheme = {scheme!r} without rate: the scheme is the sampled controller's step; give "
                "rate [Hz] as well, or no scheme for the continuous controller"
            )
        return _continuous_controller(design, F, G, inputs, xh_names, split)
    ctl = discrete_controller(design, rate, scheme=scheme, tracking=bool(tracking))
    if ctl.scheme == "zoh":

        def update(t: float, x: np.ndarray, inp: np.ndarray, params: Any) -> np.ndarray:
            y, rho = split(inp)
            return np.array(ctl.advance(np.asarray(x, float).tolist(), 0.0, y, rho=rho)[1])

        def output(t: float, x: np.ndarray, inp: np.ndarray, params: Any) -> np.ndarray:
            y, rho = split(inp)
            return np.array([ctl.advance(np.asarray(x, float).tolist(), 0.0, y, rho=rho)[0]])

        states = xh_names
    else:

        def implicit(x: np.ndarray, inp: np.ndarray) -> tuple[float, list[float], float]:
            xs = np.asarray(x, float).tolist()
            y, rho = split(inp)
            u, new = ctl.advance(xs[:n], xs[n], y, rho_prev=xs[n + 1] if tracking else 0.0, rho=rho)
            return u, new, rho

        def update(t: float, x: np.ndarray, inp: np.ndarray, params: Any) -> np.ndarray:
            u, new, rho = implicit(x, inp)
            return np.array([*new, u, *([rho] if tracking else [])])

        def output(t: float, x: np.ndarray, inp: np.ndarray, params: Any) -> np.ndarray:
            return np.array([implicit(x, inp)[0]])

        states = [*xh_names, "u_prev", *(["rho_prev"] if tracking else [])]
    return control.nlsys(update, output, inputs=inputs, outputs=["u"], states=states, dt=dt,
                         name="frictobs_controller")  # fmt: skip


def multi_controller_system(design: Any, N: Any, *, rate: float | None, scheme: str | None = None,
                            max_torque: Any = None) -> Any:  # fmt: skip
    """The p-element controller at ``rate`` as a discrete ``control.NonlinearIOSystem``.

    Inputs ``y`` (m measured positions [rad]), outputs ``u`` (p torques to hold over the next
    period [N m]), states the controller's state
    (:class:`~frictobs.controller.multi.MultiControllerState`): ``xh`` (n), ``fh``, ``z``,
    ``w`` and ``u_prev`` (p each), in that order; after ``reset()`` they are
    ``np.concatenate(ctl.initial_state())`` (xh0 and zeros), the ``X0`` to simulate from. The
    output at sample k is the torque of the observer solved with y_k, so the system has a
    direct feedthrough from y. Both the update and the output are
    :meth:`MultiDiscreteController.advance <frictobs.controller.multi.MultiDiscreteController.advance>`
    of :func:`frictobs.controller.multi.multi_discrete_controller` (no second copy of the
    step): its torques equal :meth:`~frictobs.controller.multi.MultiDiscreteController.run`
    bit for bit.

    Parameters
    ----------
    design : MultiDesign
        Observer gains; its plant carries the frictions.
    N : (p, n) array or MultiFeedback
        State feedback.
    rate : float
        Sample rate [Hz] (required: the p-element controller exists only sampled).
    scheme : {"implicit"}, optional
        The only step for p > 1.
    max_torque : None, float or p entries
        Torque limit per element (:func:`frictobs.controller.multi.element_limits`).
    """
    import control

    from frictobs.controller.multi import MultiControllerState, multi_discrete_controller

    if rate is None:
        raise InputError(
            "the p-element controller exists only sampled: give `rate` [Hz] (the continuous loop is "
            "simulate_multi's)"
        )
    if N is None:
        raise InputError(
            "a p-element design needs its feedback `N` (p x n, or the MultiFeedback of place_multi)"
        )
    ctl = multi_discrete_controller(design, N, rate, scheme=scheme, max_torque=max_torque)
    n, p, m = ctl.n, ctl.p, ctl.m
    cuts = np.cumsum([n, p, p, p])

    def advance(x: np.ndarray, inp: np.ndarray) -> tuple[MultiControllerState, np.ndarray]:
        parts = np.split(np.asarray(x, dtype=float), cuts)
        return ctl.advance(MultiControllerState(*parts), np.asarray(inp, dtype=float))

    def update(t: float, x: np.ndarray, inp: np.ndarray, params: Any) -> np.ndarray:
        return np.concatenate(advance(x, inp)[0])

    def output(t: float, x: np.ndarray, inp: np.ndarray, params: Any) -> np.ndarray:
        return np.array(advance(x, inp)[1])

    states = [*_signals("xh", n), *(f"{k}[{i}]" for k in ("fh", "z", "w", "u_prev") for i in range(p))]
    return control.nlsys(update, output, inputs=_signals("y", m), outputs=[f"u[{i}]" for i in range(p)],
                         states=states, dt=ctl.Ts, name="frictobs_multi_controller")  # fmt: skip


def _continuous_controller(
    design: Any, F: np.ndarray, G: np.ndarray, inputs: list[str], states: list[str], split: Any
) -> Any:
    """The continuous-time controller of :func:`controller_system` (no ``rate``); ``split`` maps
    the input vector to (y, rho)."""
    import control

    p = design.plant
    rows = friction_rows(p.friction)
    N, E, C, k = design.N.ravel().tolist(), p.E.ravel().tolist(), p.C.tolist(), design.k.tolist()
    lo, hi = p.torque_bounds  # the drive's limit: the output is the applied torque, the observer fed it
    Bm = p.B.ravel()

    def torques(xh: np.ndarray, y: list[float], rho: float) -> tuple[float, float]:
        ud = controller_output(N, E, C, k, np.asarray(xh, float).tolist(), y, rows, rho=rho)
        return ud, saturate(ud, lo, hi)

    def update(t: float, xh: np.ndarray, inp: np.ndarray, params: Any) -> np.ndarray:
        y, rho = split(inp)
        ud, u = torques(xh, y, rho)
        out = F @ xh + G @ np.array(y)
        d = (0.0 if u == ud else u - ud) + rho  # the deficit and the reference torque, through B
        return out if d == 0.0 else out + Bm * d

    def output(t: float, xh: np.ndarray, inp: np.ndarray, params: Any) -> np.ndarray:
        return np.array([torques(xh, *split(inp))[1]])

    return control.nlsys(update, output, inputs=inputs, outputs=["u"], states=states, dt=0,
                         name="frictobs_controller")  # fmt: skip


def _floats(y: Any) -> list[float]:
    return np.atleast_1d(np.asarray(y, dtype=float)).ravel().tolist()
