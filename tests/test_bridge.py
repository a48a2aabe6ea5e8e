"""python-control bridge: StateSpace plants in, the designed controller out as control systems.

The sampled controller (``controller_system(rate)``) is interconnected with the friction-free arm
discretised by python-control's own ``c2d`` and run by ``input_output_response``; frictobs'
simulator runs the same loop (plant friction zero, compensator with Table I friction) and must
agree to 1e-9. The continuous controller is checked on a loop that is linear (a purely viscous
compensator model), against the closed-form solution exp(A_cl t) xi0.
"""

from __future__ import annotations

from dataclasses import replace

import control
import numpy as np
import pytest
from scipy.linalg import expm

from frictobs.errors import InputError
from frictobs.interop.control import plant_from_statespace
from frictobs.model.friction import FrictionModel
from frictobs.model.paper import FIG4_X0, FIG4_XHAT0
from frictobs.simulation import Sampling, simulate_design
from frictobs.synthesis.observer import synthesize

from .sim_designs import arm_design

RATE = 5000.0


@pytest.fixture(scope="module")
def design(arm):
    return arm_design(arm, 98.0, (100.0, 80.0))


def _arm_ss(arm, **kw):
    return control.ss(arm.A, arm.B, arm.C, 0, inputs=["u"], outputs=["y"], name="arm", **kw)


def test_from_statespace_round_trip_and_synthesize_accepts_a_statespace(arm):
    sys = _arm_ss(arm)
    plant = plant_from_statespace(sys, E=[[0.0, 1.0]], friction=arm.friction, name="arm from control")
    for a in "ABCE":
        assert np.array_equal(getattr(plant, a), getattr(arm, a))
    assert plant.name == "arm from control" and plant.friction == arm.friction
    d1 = synthesize(sys, E=[[0.0, 1.0]], friction=arm.friction, max_pole_radius=50.0, decay_fraction=0.9)
    d2 = synthesize(arm, max_pole_radius=50.0, decay_fraction=0.9)
    assert d1.recheck().passed
    assert d1.beta == d2.beta and np.array_equal(d1.L, d2.L) and np.array_equal(d1.N, d2.N)
    # the closed form of the arm under the pole disk: sup beta = R (README); 0.9 of it
    assert 0.9 * 50.0 * 0.99 < d1.beta < 50.0
    with pytest.raises(InputError, match="needs E"):
        synthesize(sys, max_pole_radius=50.0)
    with pytest.raises(InputError, match=r"for a control\.StateSpace plant"):
        synthesize(arm, E=[[0.0, 1.0]])


def test_from_statespace_refuses_what_is_not_a_plant_of_eq_9(arm):
    with pytest.raises(InputError, match="direct feedthrough"):
        plant_from_statespace(control.ss(arm.A, arm.B, arm.C, 0.5), E=[[0.0, 1.0]])
    with pytest.raises(InputError, match="2 inputs"):
        plant_from_statespace(control.ss(arm.A, np.hstack([arm.B, arm.B]), arm.C, 0), E=[[0.0, 1.0]])
    with pytest.raises(InputError, match="discrete-time"):
        plant_from_statespace(_arm_ss(arm, dt=0.001), E=[[0.0, 1.0]])
    with pytest.raises(InputError, match=r"control\.StateSpace"):
        plant_from_statespace(control.tf([1], [1, 1]), E=[[1.0]])
    with pytest.raises(InputError, match="E"):
        plant_from_statespace(_arm_ss(arm), E=[[0.0, 1.0, 2.0]])


@pytest.mark.parametrize("scheme", ["zoh", "implicit"])
def test_sampled_controller_in_python_control_agrees_with_the_simulator(arm, design, scheme):
    """The implicit controller's states are (xh, u_prev): its u_prev starts at 0."""
    Ts = 1.0 / RATE
    free = replace(arm, friction=FrictionModel.coulomb(0.0), name="friction-free arm")
    r = simulate_design(design, plant=free, sampling=Sampling(rate=RATE, scheme=scheme), T=1.0)
    plant_d = control.c2d(_arm_ss(arm), Ts, "zoh")
    ctl = design.controller_system(RATE, scheme=scheme)
    loop = control.interconnect([plant_d, ctl], inputs=[], outputs=["y", "u"])
    T = np.arange(len(r.t)) * Ts
    X0 = np.concatenate([FIG4_X0, FIG4_XHAT0, [0.0] if scheme == "implicit" else []])
    resp = control.input_output_response(loop, T, 0, X0=X0)
    y, u = resp.outputs
    assert np.max(np.abs(u - r.u)) <= 1e-9 * np.max(np.abs(r.u))
    assert np.max(np.abs(y - r.y[:, 0])) <= 1e-9 * np.max(np.abs(r.y))
    if scheme == "zoh":  # the simulator records the observer state the sample's torque used
        assert np.max(np.abs(resp.states[2:].T - r.xhat)) <= 1e-9 * np.max(np.abs(r.xhat))
    z = r.xhat @ arm.E.ravel() + design.k[0] * (r.y[:, 0] - r.xhat @ arm.C.ravel())
    assert np.sum(z > 0) >= 10 and np.sum(z < 0) >= 10  # both friction branches are used


def test_observer_system_matches_its_formula_and_python_controls_c2d(design):
    p = design.plant
    obs = design.observer_system()
    assert obs.ninputs == 1 and obs.noutputs == 2 and obs.isctime()
    Ao = p.A + p.B @ design.N - design.L @ p.C
    for w in (0.1, 3.0, 200.0):
        s = 1j * w
        x = np.linalg.solve(s * np.eye(2) - Ao, design.L)  # (sI - Ao)^-1 L, m = 1
        want = np.array([(design.N @ x).item(), ((p.E - design.k[0] * p.C) @ x).item() + design.k[0]])
        np.testing.assert_allclose(np.ravel(obs(s)), want, rtol=1e-12)
    obs_d = design.observer_system(rate=RATE)
    ref = control.c2d(obs, 1.0 / RATE, "zoh")
    assert obs_d.dt == 1.0 / RATE
    np.testing.assert_allclose(obs_d.A, ref.A, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(obs_d.B, ref.B, rtol=1e-10, atol=1e-15)
    assert np.array_equal(obs_d.C, obs.C) and np.array_equal(obs_d.D, obs.D)


def test_continuous_controller_on_a_linear_loop_against_the_closed_form(arm):
    """Compensator model purely viscous (F(z) = Fv z): u = N xh + Fv z, the loop is linear."""
    Fv = 0.01
    viscous = replace(arm, friction=FrictionModel.coulomb(0.0, Fv=Fv))
    d = arm_design(viscous, 98.0, (100.0, 80.0))
    A, B, C, E = arm.A, arm.B, arm.C, arm.E
    k, N, L = d.k.reshape(1, 1), d.N, d.L
    Acl = np.block([[A + Fv * B @ k @ C, B @ (N + Fv * (E - k @ C))], [L @ C, A + B @ N - L @ C]])
    xi0 = np.concatenate([FIG4_X0, FIG4_XHAT0])
    T = np.linspace(0.0, 2.0, 201)
    want = np.array([expm(Acl * t) @ xi0 for t in T])
    loop = control.interconnect([_arm_ss(arm), d.controller_system()], inputs=[], outputs=["y", "u"])
    resp = control.input_output_response(
        loop, T, 0, X0=xi0, solve_ivp_kwargs={"rtol": 1e-11, "atol": 1e-13}, solve_ivp_method="DOP853"
    )
    assert np.max(np.abs(resp.states.T - want)) <= 1e-7 * np.max(np.abs(want))
    u_want = (np.hstack([Fv * k @ C, N + Fv * (E - k @ C)]) @ want.T).ravel()
    assert np.max(np.abs(resp.outputs[1] - u_want)) <= 1e-7 * np.max(np.abs(u_want))


def test_systems_need_n_and_friction(arm, design):
    no_n = replace(design, gains=replace(design.gains, N=None))
    with pytest.raises(InputError, match="no feedback gain N"):
        no_n.observer_system()
    bare = replace(arm, friction=None)
    no_f = replace(design, problem=replace(design.problem, plant=bare))
    with pytest.raises(InputError, match="no friction model"):
        no_f.controller_system()
