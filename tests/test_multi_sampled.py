"""Issue 22 item 4: the sampled p-element controller, its simulation and the sampled verdict.

What is proven, re-derived and pinned here:

* the kernel's sampled torques against :class:`MultiDiscreteController.run` on the run's own
  measurements, bit for bit (both backends), and through its JSON round trip;
* the sampled run against a separately written sampled loop (``_reference_sampled``: the
  enumeration solver of ``tests/independent_multi_sim.py``, the documented rule for the
  compensation and the torque limit, no frictobs code), with an encoder and a torque limit;
* the sampled run approaching the continuous one as Ts -> 0: the state difference halves with
  Ts (backward Euler is first order; measured ratio 2.0);
* the envelope at the samples in its proven form (exact measurements, dt = Ts), re-computed here
  from the recorded states with numpy's eigenvalues of P;
* the per-element metrics re-counted from the recorded trajectories (peak torque, time at the
  limit, reversals in the final window);
* the two-mass drive at 1 and 5 kHz with 2^14 counts per revolution: the compensated runs end
  within one count (a simulated value, pinned as a regression), the uncompensated ones stuck
  more than 100 counts away;
* the refusal of a rate without a proven unique observer step on a stage whose limit of kappa
  is 1.0625 (closed form, c / 0.8 of its inertia matrix);
* the sampled verdict (``sampled_check_multi``) against its own runs rebuilt from their starts,
  the two-joint arm's hunting recounted from a recorded run (regression pins of simulations);
* the command line (``simulate --plant/--design`` for p > 1, ``synthesize --plant --rate``)
  against the library on the same design, and its one-line refusals.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from frictobs.controller.multi import MultiDiscreteController, multi_discrete_controller, sweep_cap
from frictobs.errors import InputError, StructureError
from frictobs.model.friction import FrictionModel
from frictobs.model.multi import two_mass_drive
from frictobs.simulation.multi import simulate_multi
from frictobs.synthesis.multi import synthesize_multi
from frictobs.synthesis.multi_feedback import place_multi
from tests import independent_multi_sim as ref

from .cli_runner import run

POLES = [-10.0, -12.0, -14.0, -16.0]
X0 = [-1.57, 0.0, -1.2, 0.0]  # motor and load displaced, at rest
XH0 = [-1.5, 0.0, -1.25, 0.0]
FRICTIONS = [(0.12, 0.09, 0.05), (0.6, 0.4, 0.1)]  # (Fs, Fc, vs) of two_mass_drive()'s docstring
COUNTS = 2**14


@pytest.fixture(scope="module")
def drive():
    plant = two_mass_drive()
    design = synthesize_multi(plant, decay_fraction=0.5)
    return plant, design, place_multi(plant, POLES)


def _reference_sampled(plant, design, N, *, rate, dt, t_end, quantum, limit, compensation=True):
    """The sampled loop written from its description (no frictobs code): at each sample y_j =
    C x rounded to the quantum, the observer's backward-Euler step of Ts with the held torque,
    the compensation rule, u = clip(N xh + w, -limit, limit); the plant S backward-Euler steps
    of dt with u held. Returns the sampled (y_j, u_j) and the states at the samples."""
    A, B, C, E, L, K = plant.A, plant.B, plant.C, plant.E, design.L, design.K
    n, p = B.shape
    laws = [(ref.stribeck(*fr), fr[0]) for fr in FRICTIONS]
    Ts = 1.0 / rate
    S = round(Ts / dt)
    G = np.linalg.inv(np.eye(n) - dt * A)
    Go = np.linalg.inv(np.eye(n) - Ts * (A - L @ C))
    H = E - K @ C
    Wp, Wo = dt * E @ G @ B, Ts * H @ Go @ B
    theta = min(1.0, Ts * 2.0 * max(abs(np.linalg.eigvals(A - L @ C))))
    x, xh = np.array(X0), np.array(XH0)
    w, u = np.zeros(p), np.zeros(p)
    pat_p, pat_o = (0,) * p, (0,) * p
    ys, us, xs, xhs = [], [], [], []
    for _ in range(round(t_end / Ts) + 1):
        y = C @ x
        if quantum:
            y = quantum * np.floor(y / quantum + 0.5)
        ro = Go @ (xh + Ts * B @ u + Ts * L @ y)
        z, fh, pat_o = ref.solve_inclusion(H @ ro + K @ y, Wo, laws, pat_o)
        xh = ro - Ts * Go @ B @ fh
        for i in range(p):
            if not compensation:
                w[i] = 0.0
            elif z[i] != 0:
                w[i] = fh[i]
            else:
                w[i] = min(max(w[i] + theta * (fh[i] - w[i]), -laws[i][1]), laws[i][1])
        u = np.clip(N @ xh + w, -limit, limit)
        ys.append(y)
        us.append(u.copy())
        xs.append(x.copy())
        xhs.append(xh.copy())
        for _ in range(S):
            r = G @ (x + dt * B @ u)
            _, f, pat_p = ref.solve_inclusion(E @ r, Wp, laws, pat_p)
            x = r - dt * G @ B @ f
    return np.array(ys), np.array(us), np.array(xs), np.array(xhs)


# -- the controller written once -----------------------------------------------------------------
@pytest.mark.parametrize("backend", ["numba", "python"])
def test_issue22_item4_kernel_torques_equal_controller_run_bit_for_bit(drive, backend):
    _, design, fb = drive
    T = 2.0 if backend == "numba" else 0.2
    r = simulate_multi(design, fb, x0=X0, xh0=XH0, t_end=T, dt=5e-5, rate=5000, quantize=COUNTS,
                       max_torque=[4.0, (-12.0, 10.0)], backend=backend, record_every=4)  # fmt: skip
    assert r.sample_y.shape == (round(T * 5000) + 1, 2) and r.rate == 5000.0
    counts = r.sample_y / r.quantum
    assert np.max(np.abs(counts - np.round(counts))) < 1e-9  # whole counts
    ctl = multi_discrete_controller(design, fb, 5000, xh0=XH0, max_torque=[4.0, (-12.0, 10.0)])
    us = ctl.run(r.sample_y)
    assert np.array_equal(us, r.sample_u)
    assert np.min(r.sample_u[:, 0]) == -4.0 and np.max(r.sample_u[:, 1]) == 10.0  # the limits were met
    # the records hold the same torque (one record per sample here: record_every = Ts / dt)
    assert np.array_equal(r.u, r.sample_u)
    # JSON round trip: the same numbers, the same torques
    back = MultiDiscreteController.from_dict(json.loads(json.dumps(ctl.to_dict())))
    assert np.array_equal(back.run(r.sample_y), us)
    assert all(np.array_equal(getattr(back, k), getattr(ctl, k)) for k in ("Go", "GBo", "GLo", "H", "Wo"))


def test_issue22_item4_advance_is_a_pure_map(drive):
    _, design, fb = drive
    ctl = multi_discrete_controller(design, fb, 1000, xh0=XH0)
    s0 = ctl.initial_state()
    s1, u1 = ctl.advance(s0, [-1.57, -1.2])
    s1b, u1b = ctl.advance(s0, [-1.57, -1.2])
    assert np.array_equal(u1, u1b) and all(np.array_equal(a, b) for a, b in zip(s1, s1b, strict=True))
    assert np.array_equal(s0.xh, XH0) and not np.any(s0.u)  # the input state is untouched
    assert np.array_equal(ctl.step([-1.57, -1.2]), u1) and np.array_equal(ctl.state.xh, s1.xh)
    ctl.reset()
    assert np.array_equal(ctl.state.xh, XH0)
    # the observer step by hand (numpy): xh1 = Go (xh0 + Ts L y) - Ts Go B fh, z = H xh1 + K y
    Ts = 1e-3
    Go = np.linalg.inv(np.eye(4) - Ts * (design.plant.A - design.L @ design.plant.C))
    y = np.array([-1.57, -1.2])
    xh1 = Go @ (np.array(XH0) + Ts * design.L @ y) - Ts * Go @ design.plant.B @ s1.fh
    assert np.allclose(s1.xh, xh1, rtol=1e-12, atol=1e-14)
    z = (design.plant.E - design.K @ design.plant.C) @ s1.xh + design.K @ y
    assert np.allclose(s1.z, z, rtol=1e-9, atol=1e-12)
    assert np.all(s1.z != 0) and np.array_equal(s1.w, s1.fh)  # sliding: w = fh (eq. 11)
    assert np.allclose(u1, fb.N @ s1.xh + s1.w, rtol=1e-14, atol=1e-14)


def test_issue22_item4_sampled_run_against_independent_loop(drive):
    plant, design, fb = drive
    quantum = 2 * math.pi / COUNTS
    for rate, dt in ((1000, 2e-4), (5000, 1e-4)):
        r = simulate_multi(design, fb, x0=X0, xh0=XH0, t_end=0.6, dt=dt, rate=rate, quantize=COUNTS,
                           max_torque=6.0, record_every=round(1 / (rate * dt)))  # fmt: skip
        ys, us, xs, xhs = _reference_sampled(plant, design, fb.N, rate=rate, dt=dt, t_end=0.6,
                                             quantum=quantum, limit=6.0)  # fmt: skip
        assert np.array_equal(ys, r.sample_y)  # the same counts at every sample
        assert np.max(np.abs(us - r.sample_u)) <= 1e-9 * np.max(np.abs(us))
        assert np.max(np.abs(xs - r.x)) <= 1e-10 * np.max(np.abs(xs))
        assert np.max(np.abs(xhs - r.xh)) <= 1e-10 * np.max(np.abs(xhs))
        assert np.max(np.abs(us)) == 6.0  # saturated at the start


def test_issue22_item4_sampled_approaches_continuous_first_order(drive):
    # the controller's backward Euler at Ts against the same plant with the controller at dt:
    # the largest state difference over 0.5 s halves with Ts (measured 0.0209, 0.0104, 0.0061 rad
    # at 5, 10, 20 kHz; the observer's 0.102, 0.0499, 0.0237)
    _, design, fb = drive
    dt = 1e-5
    c = simulate_multi(design, fb, x0=X0, xh0=XH0, t_end=0.5, dt=dt, record_every=1)
    d = []
    for rate in (5000, 10000):
        r = simulate_multi(design, fb, x0=X0, xh0=XH0, t_end=0.5, dt=dt, rate=rate, record_every=1)
        assert np.array_equal(r.t, c.t)
        d.append((np.max(np.abs(r.x - c.x)), np.max(np.abs(r.xh - c.xh))))
    assert 1.7 < d[0][0] / d[1][0] < 2.3 and 1.7 < d[0][1] / d[1][1] < 2.3
    assert d[1][0] < 0.02


def test_issue22_item4_envelope_at_samples_proven_with_dt_equal_to_Ts(drive):
    _, design, fb = drive
    evals = np.linalg.eigvalsh(design.P)
    alpha = math.sqrt(evals[-1] / evals[0])  # numpy's, not the package's
    for rate, comp in ((1000, True), (5000, False)):
        Ts = 1.0 / rate
        r = simulate_multi(design, fb, x0=X0, xh0=XH0, t_end=2.0, dt=Ts, rate=rate, compensation=comp,
                           max_torque=8.0, record_every=1)  # fmt: skip
        assert r.envelope_proven and r.certified
        e = np.linalg.norm(r.x - r.xh, axis=1)
        k = np.arange(e.size)
        bound = alpha * e[0] * (1.0 + 2.0 * design.beta * Ts) ** (-k / 2.0)
        assert np.all(e <= bound * (1 + 1e-9) + 1e-12 * np.max(np.abs(r.x[0])))
        assert r.envelope_ratio <= 1.0
        assert np.max(e[1:] / bound[1:]) > 0.05  # not vacuous (measured 0.11 and 0.32)
    # with S > 1 plant steps per sample the bound is not proven, and the run says so
    r = simulate_multi(design, fb, x0=X0, xh0=XH0, t_end=0.5, dt=1e-4, rate=1000)
    assert not r.envelope_proven
    r = simulate_multi(design, fb, x0=X0, xh0=XH0, t_end=0.5, dt=1e-3, rate=1000, quantize=COUNTS)
    assert not r.envelope_proven


def _reversals(values: np.ndarray, tiny: float = 0.0) -> int:
    """Sign changes of ``values``, entries within ``tiny`` of 0 skipped."""
    s = np.sign(np.where(np.abs(values) > tiny, values, 0.0))
    s = s[s != 0]
    return int(np.count_nonzero(s[1:] != s[:-1]))


def test_issue22_item4_metrics_recounted_from_the_records(drive):
    plant, design, _ = drive
    fb = place_multi(plant, [-2 + 15j, -2 - 15j, -3 + 20j, -3 - 20j])  # an oscillating transient
    dt, rate = 1e-4, 2000
    r = simulate_multi(design, fb, x0=X0, xh0=XH0, t_end=1.0, dt=dt, rate=rate, max_torque=(3.0, 9.0),
                       window=1.0, record_every=1)  # fmt: skip
    v = r.v
    for i, el in enumerate(r.elements):
        assert el.peak_torque == np.max(np.abs(r.u[:-1, i])) == [3.0, 9.0][i]
        at_limit = np.abs(r.u[:-1, i]) == [3.0, 9.0][i]
        assert el.time_saturated == pytest.approx(dt * np.count_nonzero(at_limit), rel=1e-9)
        assert el.time_saturated > 0.3  # measured 0.46 and 0.48 s
        # a stuck element has v = 0 in the solver, E x = O(1e-20) in the record: skip those
        assert el.reversals == _reversals(v[1:, i], 1e-9) >= 4
        assert el.torque_reversals == _reversals(r.u[:-1, i]) >= 4
        assert el.window == 1.0 and el.reversals_per_second == el.reversals
    d = r.to_dict()
    assert d["rate"] == 2000.0 and d["max_torque"] == [[-3.0, 3.0], [-9.0, 9.0]]
    assert d["elements"][1]["time_saturated"] == r.elements[1].time_saturated
    # the default window is the last fifth: with the real poles the transient is over there
    r = simulate_multi(design, drive[2], x0=X0, xh0=XH0, t_end=5.0, dt=dt, rate=rate, record_every=50)
    assert all(el.window == 1.0 and el.reversals == 0 and not el.hunting for el in r.elements)


@pytest.mark.parametrize("rate", [1000, 5000])
def test_issue22_item4_two_mass_with_an_encoder(drive, rate):
    # 2^14 counts per revolution on both angles, 10 s; regression pins of these simulated runs
    # (measured at 1 kHz: 0.15 and 0.29 counts, 5 kHz: 0.27 and 0.47; without compensation 134 and
    # 136 counts at both rates)
    _, design, fb = drive
    for comp in (True, False):
        r = simulate_multi(design, fb, x0=X0, xh0=XH0, t_end=10.0, dt=2e-5, rate=rate, quantize=COUNTS,
                           compensation=comp, record_every=500)  # fmt: skip
        assert r.quantum == 2 * math.pi / COUNTS and r.diverged_at is None
        counts = r.final_counts
        assert np.allclose(counts, np.abs(r.final_output) / r.quantum, rtol=1e-15)
        if comp:
            assert np.all(counts < 1.0)
        else:
            assert np.all(counts > 100.0)
        assert not any(el.hunting for el in r.elements)
        assert all(el.final_stuck and el.reversals == 0 for el in r.elements)
        assert 5.0 < r.elements[0].peak_torque < 5.5 and 16.5 < r.elements[1].peak_torque < 17.5


# -- bad input -----------------------------------------------------------------------------------
def test_issue22_item4_bad_input(drive):
    _, design, fb = drive
    run = dict(x0=X0, xh0=XH0, t_end=0.1, dt=1e-4)
    with pytest.raises(InputError, match=r"rate = 3000 Hz is not a whole number of plant steps"):
        simulate_multi(design, fb, **run, rate=3000)
    with pytest.raises(InputError, match=r"quantize describes the sampled measurement"):
        simulate_multi(design, fb, **run, quantize=COUNTS)
    with pytest.raises(InputError, match=r"`max_torque` must be None, a number U > 0, or 2 entries"):
        simulate_multi(design, fb, **run, max_torque=[1.0, 2.0, 3.0])
    with pytest.raises(InputError, match=r"element 2: `max_torque` must satisfy lo < 0 < hi"):
        simulate_multi(design, fb, **run, max_torque=[1.0, (1.0, 2.0)])
    with pytest.raises(InputError, match=r"quantize must be positive"):
        simulate_multi(design, fb, **run, rate=1000, quantize=-3)
    with pytest.raises(InputError, match=r"scheme 'zoh' is for plants with one friction element"):
        multi_discrete_controller(design, fb, 1000, scheme="zoh")
    with pytest.raises(InputError, match=r"rate must be positive"):
        multi_discrete_controller(design, fb, 0.0)
    with pytest.raises(InputError, match=r"design must be a MultiDesign \(synthesize_multi\), received str"):
        multi_discrete_controller("design.json", fb, 1000)
    with pytest.raises(InputError, match=r"N must be a finite \(2, 4\) array, received shape \(4,\)"):
        multi_discrete_controller(design, [1.0, 2.0, 3.0, 4.0], 1000)
    with pytest.raises(InputError, match=r"xh0 must have 4 entries"):
        multi_discrete_controller(design, fb, 1000, xh0=[0.0])
    ctl = multi_discrete_controller(design, fb, 1000)
    with pytest.raises(InputError, match=r"step needs 2 measured value\(s\), received 1"):
        ctl.step(0.1)
    with pytest.raises(InputError, match=r"step needs finite measurements"):
        ctl.step([0.1, float("nan")])
    with pytest.raises(InputError, match=r"run needs a \(K, 2\) array"):
        ctl.run(np.zeros((3, 3)))
    data = ctl.to_dict()
    with pytest.raises(InputError, match=r"lacks \['Wo'\]"):
        MultiDiscreteController.from_dict({k: v for k, v in data.items() if k != "Wo"})
    with pytest.raises(InputError, match=r"theta must lie in \(0, 1\]"):
        MultiDiscreteController.from_dict({**data, "theta": 1.5})
    with pytest.raises(InputError, match=r"Go must have shape \(4, 4\)"):
        MultiDiscreteController.from_dict({**data, "Go": data["Go"][:3]})


def test_issue22_item4_controller_refuses_a_rate_without_unique_inclusion(drive):
    _, design, fb = drive
    data = multi_discrete_controller(design, fb, 1000).to_dict()
    # a coupled Wo: kappa = max_i l_i sum_{j != i} |W_ij| >= 1 (closed form: l_1 = 1 / 0.01, 0.02 / 0.01 = 2)
    with pytest.raises(InputError, match=r"coupled too strongly .*kappa = 2 >= 1 at this sample period"):
        MultiDiscreteController.from_dict({**data, "Wo": [[0.01, 0.02], [0.02, 0.01]]})
    with pytest.raises(StructureError, match=r"W_ii > 0 is needed"):
        MultiDiscreteController.from_dict({**data, "Wo": [[-0.01, 0.0], [0.0, 0.01]]})
    steep = FrictionModel.stribeck(Fs=0.6, Fc=0.1, vs=0.001)  # lambda = -500: 1 + W_ii lambda <= 0
    fr = [data["frictions"][0], steep.to_dict()]
    with pytest.raises(InputError, match=r"1 \+ W_ii lambda_i = .* <= 0 .* choose a higher rate"):
        MultiDiscreteController.from_dict({**data, "frictions": fr})


# -- the command line: simulate --plant / --design for p > 1 --------------------------------------
TWO_MASS = Path(__file__).resolve().parent.parent / "examples" / "two_mass.toml"
START = ["--x0", *map(str, X0), "--xhat0", *map(str, XH0)]


@pytest.fixture(scope="module")
def design_file(tmp_path_factory):
    """The design JSON that `synthesize --plant FILE --out` writes (decay fraction 0.5, the POLES)."""
    from frictobs.cli import main

    path = tmp_path_factory.mktemp("multi") / "two_mass.json"
    argv = ["synthesize", "--plant", str(TWO_MASS), "--decay-fraction", "0.5", "--poles", *map(str, POLES),
            "--out", str(path)]  # fmt: skip
    assert main(argv) == 0
    return path


def test_issue22_item4_cli_simulate_design_equals_the_library(capsys, design_file, drive):
    _, design, fb = drive
    argv = ["--rate", "5000", "--quantize", str(COUNTS), "--T", "2", "--max-torque", "6", "20", "--json"]
    code, out, err = run(capsys, "simulate", "--design", str(design_file), *START, *argv)
    assert code == 0 and err == ""
    data = json.loads(out)
    assert data["status"] == "ok" and len(data["runs"]) == 1
    got = data["runs"][0]
    # the file's design is the library's (same LMI, same solver): the same run, number for number
    lib = simulate_multi(design, fb, x0=X0, xh0=XH0, t_end=2.0, dt=1e-4, rate=5000, quantize=COUNTS,
                         max_torque=[6.0, 20.0])  # fmt: skip
    assert got["final_output"] == lib.final_output.tolist()
    assert got["elements"] == [e.to_dict() for e in lib.elements]
    assert got["rate"] == 5000.0 and got["envelope_proven"] is False
    assert got["max_torque"] == [[-6.0, 6.0], [-20.0, 20.0]]


def test_issue22_item4_cli_simulate_text_says_what_is_proven(capsys, design_file, tmp_path):
    code, out, _ = run(capsys, "simulate", "--design", str(design_file), *START, "--rate", "1000",
                       "--quantize", str(COUNTS), "--T", "3", "--compare")  # fmt: skip
    assert code == 0
    assert "sampled at 1000 Hz, implicit scheme (10 plant steps/sample)" in out
    assert "not proven (quantised measurements" in out and "(simulated)" in out
    assert "with compensation" in out and "without compensation" in out
    assert out.count("hunting no") == 4 and "simulated (not proven)" in out
    # exact measurements with dt = Ts: the envelope is proven and respected
    png = tmp_path / "run.png"
    code, out, _ = run(capsys, "simulate", "--design", str(design_file), *START, "--rate", "1000", "--dt",
                       "1e-3", "--T", "2", "--plot", str(png))  # fmt: skip
    assert code == 0 and "proven for this run; max ratio" in out and "(respected)" in out
    assert png.stat().st_size > 10_000


def test_issue22_item4_cli_simulate_refusals_and_divergence(capsys, design_file):
    for argv, msg in (
        (["--k", "1"], "--k: for plants with one friction element only"),
        (["--scheme", "zoh"], "--scheme zoh: for plants with one friction element only"),
        (["--rate", "1000", "--noise", "0.001"], "--noise: for plants with one friction element only"),
        (["--max-torque", "1", "2", "3"], "--max-torque takes 1 number U"),
        (["--rate", "3000", "--dt", "1e-4"], "is not a whole number of plant steps"),
        (["--quantize", "100"], "give a sample rate (--rate) to use it"),
        (["--plant", str(TWO_MASS)], "drop --plant"),
    ):
        code, out, err = run(capsys, "simulate", "--design", str(design_file), *START, "--T", "0.1", *argv)
        assert code == 2 and out == "" and msg in err and len(err.strip().splitlines()) == 1, (argv, err)
    code, _, err = run(capsys, "simulate", "--plant", str(TWO_MASS), "--T", "0.1", "--k", "1")
    assert code == 2 and "--k: for plants with one friction element only" in err
    code, _, err = run(capsys, "simulate", "--design", str(design_file), "--T", "0.1")
    assert code == 2 and "--x0 is needed for a p-element plant: 4 numbers" in err
    # positive position feedback: the run diverges, exit 1
    code, out, _ = run(capsys, "simulate", "--design", str(design_file), *START, "--N", "50", "0", "0", "0",
                       "0", "0", "50", "0", "--T", "10")  # fmt: skip
    assert code == 1 and "DIVERGED" in out and "Theorem 2: FAILED" in out


# -- the sampled verdict: sampled_check_multi and synthesize --plant FILE --rate ------------------
def test_issue22_item4_sampled_check_multi_settles_at_1_and_5_khz(drive):
    from frictobs.analysis.sampled_multi import START_OUTPUTS, sampled_check_multi

    _, design, fb = drive
    for rate in (1000, 5000):
        c = sampled_check_multi(design, fb, rate=rate, quantize=COUNTS)
        assert c.outcome == "settles" and c.passed and c.runs == 3 and c.hunting_elements == ()
        assert c.T == 10.0 and c.dt == 1e-4 and c.quantum == 2 * math.pi / COUNTS
        # the verdict's numbers are its runs' (the same runs, rebuilt here from their starts)
        runs = [simulate_multi(design, fb, x0=[y, 0, y, 0], xh0=[y * 1.5 / 1.57, 0, y * 1.5 / 1.57, 0],
                               t_end=10.0, dt=1e-4, rate=rate, quantize=COUNTS, record_every=100_000)
                for y in START_OUTPUTS]  # fmt: skip
        assert c.final_error == tuple(max(abs(r.final_output[i]) for r in runs) for i in range(2))
        assert c.peak_torque == tuple(max(r.elements[i].peak_torque for r in runs) for i in range(2))
        assert all(n < 1.0 for n in c.final_counts)  # regression pin (measured 0.63 to 0.87 counts)
        d = c.to_dict()
        assert d["simulated"] is True and d["passed"] is True and d["final_counts"] == list(c.final_counts)
        assert "its simulated runs decide (not proven)" in c.verdict_line()
        assert c.verdict_line().startswith(f"OK at {rate} Hz, implicit scheme")


def test_issue22_item4_sampled_check_multi_diverges_and_refuses(drive):
    from frictobs.analysis.sampled_multi import sampled_check_multi

    _, design, _ = drive
    N = np.array([[50.0, 0.0, 0.0, 0.0], [0.0, 0.0, 50.0, 0.0]])  # positive position feedback
    c = sampled_check_multi(design, N, rate=1000)
    assert c.outcome == "diverges" and not c.passed and c.diverged == 3
    assert "3 diverged" in c.describe() and c.verdict_line().startswith("DIVERGES at 1000 Hz")
    assert c.to_dict()["final_error"] == [None, None]  # no run settled
    with pytest.raises(InputError, match=r"`rate` = 2e\+06 Hz is too high to simulate 1 s"):
        sampled_check_multi(design, N, rate=2e6)


def test_issue22_item4_cli_synthesize_rate_gives_the_sampled_verdict(capsys):
    argv = ["synthesize", "--plant", str(TWO_MASS), "--decay-fraction", "0.5", "--poles", *map(str, POLES)]
    code, out, _ = run(capsys, *argv, "--rate", "5000", "--quantize", str(COUNTS))
    assert code == 0
    line = next(s for s in out.splitlines() if s.startswith("  sampled"))
    assert (
        "OK at 5000 Hz, implicit scheme, quantum 0.0003835 rad: its simulated runs decide (not proven)"
        in line
    )
    assert "all settle without hunting" in line and "counts" in line
    # 256 counts per revolution: a start of 0.05 rad ends over 4 counts (0.1 rad) away; it no longer
    # grows there, so it is not counted as diverged (issue 22: tests/test_multi_downstream.py)
    code, out, _ = run(capsys, *argv, "--rate", "1000", "--quantize", "256", "--json")
    data = json.loads(out)
    assert code == 0 and data["sampled"]["outcome"] == "settles" and data["sampled"]["diverged"] == 0
    assert data["sampled"]["final_counts"][0] > 2 * 0.05 / (2 * math.pi / 256)
    code, _, err = run(capsys, *argv, "--quantize", "256")
    assert code == 2 and "--quantize describes the sampled measurement: give --rate too" in err
    code, _, err = run(capsys, *argv, "--rate", "1000", "--gear-ratio", "2")
    assert code == 2 and "--gear-ratio: for plants with one friction element only" in err


def test_issue22_item4_cli_simulate_continuous_and_uncertified(capsys, design_file, tmp_path):
    code, out, _ = run(capsys, "simulate", "--design", str(design_file), *START, "--T", "1", "--json")
    got = json.loads(out)["runs"][0]
    assert code == 0 and got["rate"] is None and got["envelope_proven"] is True
    assert got["envelope_ratio"] <= 1.0 and got["dt"] == 1e-4
    # a hand-edited design (beta raised tenfold) fails its re-check: refused, or run marked
    data = json.loads(design_file.read_text())
    data["beta"] *= 10
    bad = tmp_path / "edited.json"
    bad.write_text(json.dumps(data))
    code, out, err = run(capsys, "simulate", "--design", str(bad), *START, "--T", "0.5")
    assert code == 1 and "fails its re-check" in err and "--uncertified" in err
    code, out, _ = run(capsys, "simulate", "--design", str(bad), *START, "--T", "0.5", "--uncertified")
    assert code == 0 and "UNCERTIFIED" in out and "re-check of (P, Theta): FAILED" in out
    assert "not proven (the design fails its re-check)" in out


def test_issue22_item4_sampled_check_multi_reports_a_hunting_stage():
    # the two-joint arm, its fastest certified observer and the default poles (-20 ... -28 rad/s), at
    # 5 kHz with 4096 counts per revolution: a persistent stick-slip cycle about the set-point
    # (simulated; the verdict, the elements and the rates are regression pins of these runs)
    from frictobs.analysis.sampled_multi import sampled_check_multi
    from frictobs.model.multi import load_multi_plant
    from frictobs.synthesis.multi_feedback import default_poles_multi

    plant = load_multi_plant(TWO_MASS.parent / "two_joint_stage.toml")
    design = synthesize_multi(plant)
    N = place_multi(plant, default_poles_multi(plant.n, 20.0)).N
    c = sampled_check_multi(design, N, rate=5000, quantize=4096)
    assert c.outcome == "hunts" and c.passed and c.hunting >= 1 and c.hunting_elements == (1, 2)
    assert all(1.0 <= r <= 10.0 for r in c.reversals_per_second)  # measured 2.5 and 3 per second
    assert c.verdict_line().startswith("HUNTS (passes, bounded) at 5000 Hz")
    # the cycle recounted from a recorded run: both angles keep crossing the set-point in the final
    # 2 s (in both halves of it), within a few counts of it
    r = simulate_multi(design, N, x0=[-1.57, 0, -1.57, 0], xh0=[-1.5, 0, -1.5, 0], t_end=10.0, dt=1e-4,
                       rate=5000, quantize=4096, record_every=2)  # fmt: skip
    assert [el.hunting for el in r.elements] == [True, True]
    for half in ((8.0, 9.0), (9.0, 10.0)):
        sel = (r.t >= half[0]) & (r.t <= half[1])
        for i in range(2):
            assert _reversals(r.y[sel, i]) >= 2
    assert np.max(np.abs(r.y[r.t >= 8.0])) < 3 * r.quantum


def test_issue22_item4_builder_refuses_a_coupled_stage_at_every_rate():
    # inertia matrix M = [[1, c], [c, 0.8]]: E B = M^-1 has the off-diagonal ratio c / 0.8 in its
    # first row (closed form), 1.0625 for c = 0.85, the limit of kappa as Ts -> 0 (W / Ts -> H B =
    # E B, C B = 0): beyond 1, so no rate gives a proven unique step
    from frictobs.model.multi import MultiPlant

    c = 0.85
    Mi = np.linalg.inv(np.array([[1.0, c], [c, 0.8]]))
    Kq = np.array([[2.0, -1.0], [-1.0, 2.0]])
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [-Mi @ Kq, -0.05 * Mi]])
    B = np.vstack([np.zeros((2, 2)), Mi])
    fr = [(0.5, 0.3, 0.1), (0.4, 0.3, 0.05)]
    models = tuple(FrictionModel.stribeck(Fs=a, Fc=b, vs=v) for a, b, v in fr)
    plant = MultiPlant(A=A, B=B, C=np.hstack([np.eye(2), np.zeros((2, 2))]),
                       E=np.hstack([np.zeros((2, 2)), np.eye(2)]), lambdas=[-(a - b) / v for a, b, v in fr],
                       frictions=models)  # fmt: skip
    design = synthesize_multi(plant, decay_fraction=0.5)
    fb = place_multi(plant, [-3.0, -4.0, -5.0, -6.0])
    assert c / 0.8 == 1.0625
    for rate in (1000, 100):
        with pytest.raises(InputError, match=r"kappa = 1\.0\d* >= 1 at this sample period.* towards about "
                                             r"1\.062 .*so no rate helps"):  # fmt: skip
            multi_discrete_controller(design, fb, rate)


# -- the Gauss-Seidel stopping rules and cap -----------------------------------------------------------
#: Regression pins (package output, recorded before the sweep cap was derived from kappa and the
#: stall rule added): the final states and torques of the two-mass drive, continuous (2 s at
#: dt = 1e-4 s) and sampled (10 s at 5 kHz, 2^14 counts), and of the two-joint stage (the same).
PIN_DRIVE_CONTINUOUS = ([-3.2469036104806513e-10, 3.750738455768465e-09, -2.412250996662418e-10,
                         2.9098467170963344e-09],
                        [-3.246903610595937e-10, 3.750738455304767e-09, -2.4122509966192724e-10,
                         2.9098467205657813e-09])  # fmt: skip
PIN_DRIVE_5K = ([-0.0002271360161560957, -7.453889935837843e-20, 0.0002480634075105205, 0.0],
                [-0.0003789414647099728, 0.0007100976348491829, 0.0003790708481013842,
                 -0.0006199633470654795],
                -6748.76436143875, [0.10511012068027475, -0.5862646011705182])  # fmt: skip
PIN_STAGE_5K = ([7.320757195262878e-05, 0.0, -1.474389465356905e-05, 0.0], -11179.760484325398,
                [-0.4773591687161146, 0.15630231099727512])  # fmt: skip


def _same(a, b) -> bool:
    return np.allclose(a, b, rtol=1e-12, atol=1e-24)


def _near(a, b) -> bool:
    # the same run to rounding: the states are O(1) at the start, so a change of the stopping
    # test (one sweep more or less, an ulp of f) moves the final ones by ~1e-17 rad
    return np.allclose(a, b, rtol=1e-12, atol=1e-15)


def test_gauss_seidel_rules_leave_the_two_mass_drive_unchanged(drive):
    # kappa ~ 1e-4 to 1e-3: every inclusion stops by the convergence test after at most 3 sweeps,
    # long before any cap, so the runs are those recorded before (regression pins): to rounding in
    # continuous time (the weighted test may stop a sweep earlier or later), bit for bit at 5 kHz
    _, design, fb = drive
    r = simulate_multi(design, fb, x0=X0, xh0=XH0, t_end=2.0, dt=1e-4)
    assert (r.max_sweeps_plant, r.max_sweeps_observer, r.solver_failures) == (3, 3, 0)
    assert _near(r.x[-1], PIN_DRIVE_CONTINUOUS[0]) and _near(r.xh[-1], PIN_DRIVE_CONTINUOUS[1])
    r = simulate_multi(design, fb, x0=X0, xh0=XH0, t_end=10.0, dt=1.0 / 5000, rate=5000, quantize=COUNTS)
    assert (r.max_sweeps_plant, r.max_sweeps_observer, r.solver_failures) == (3, 3, 0)
    x, xh, usum, ulast = PIN_DRIVE_5K
    assert _same(r.x[-1], x) and _same(r.xh[-1], xh) and _same(r.sample_u[-1], ulast)
    assert float(r.sample_u.sum()) == pytest.approx(usum, rel=1e-12)


def test_gauss_seidel_two_joint_stage_at_5khz_converges_in_the_weighted_norm():
    # unweighted, kappa = 0.99995 (plant, dt = 2e-4 s) and 0.989 (observer): the stopping test
    # kfac delta <= 8 eps |f| asked for a change below a fifth of an ulp, and two steps stalled
    # in rounding. In the max-norm weighted by powers of two (sweep_weights) the same sweeps
    # contract by 0.488 and 0.487 (about sqrt(2) sqrt(T_12 T_21) = sqrt(2) 0.349): every step
    # converges, in at most 16 sweeps, and the run is the one recorded before to rounding.
    from frictobs.model.multi import load_multi_plant

    plant = load_multi_plant(TWO_MASS.parent / "two_joint_stage.toml")
    design = synthesize_multi(plant, decay_fraction=0.5)
    fb = place_multi(plant, POLES)
    r = simulate_multi(design, fb, x0=X0, xh0=XH0, t_end=10.0, dt=1.0 / 5000, rate=5000, quantize=COUNTS)
    assert 0.349 < r.kappa_plant < 0.494 and 0.347 < r.kappa_observer < 0.491  # [rho(T), sqrt(2) rho(T)]
    assert (sweep_cap(r.kappa_plant), sweep_cap(r.kappa_observer)) == (149, 149)  # regression pins
    assert max(r.max_sweeps_plant, r.max_sweeps_observer) <= 25 and r.solver_failures == 0  # measured 16
    x, usum, ulast = PIN_STAGE_5K
    assert _near(r.x[-1], x) and _near(r.sample_u[-1], ulast)
    assert float(r.sample_u.sum()) == pytest.approx(usum, rel=1e-12)
