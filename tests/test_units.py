"""Issue 21 item 2: a plant's units (rotary or linear) carried to every printed number, file and
figure; and item 4's band certificate on a linear axis.

The linear example is ``examples/linear_axis.toml`` (a ballscrew stage: M = 40 kg, Stribeck
friction in N, a 1 um linear scale, a 600 N drive). What is asserted against an independent
source: the example's matrices from its stated M and Fv (written again here), the encoder
quantum of a linear scale (1 / counts per metre), the band's worst slope by the closed form of
eq. (6) at its corner, the joint certificate of the band bound re-checked with plain numpy, and
simulated runs over the band inside the proven bounds. The rotary outputs are unchanged: the
docs runner checks every documented rotary command's output byte for byte.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from frictobs.analysis.band_sweep import band_sweep
from frictobs.analysis.mismatch import mismatch_bound
from frictobs.controller.discrete import DiscreteController
from frictobs.errors import InputError, PlantFileError
from frictobs.identification import fit_friction, synthetic_experiment
from frictobs.identification.band import band_from_fit
from frictobs.model.encoder import encoder_quantum
from frictobs.model.friction import FrictionModel, StribeckBranch
from frictobs.model.plant import Plant, load_plant, rotating_arm
from frictobs.model.units import LINEAR, ROTARY, units_of
from frictobs.simulation import Sampling
from frictobs.synthesis.observer import synthesize
from tests.cli_runner import run

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "linear_axis.toml"
#: The example's stated numbers (its comment block), written again here.
MASS, FV_A = 40.0, 110.0
STATED = {
    "positive": {"Fs": 45.0, "Fc": 32.0, "vs": 0.004, "delta": 1.0, "Fv": 120.0},
    "negative": {"Fs": 42.0, "Fc": 30.0, "vs": 0.005, "delta": 1.0, "Fv": 110.0},
}
START = ("--x0", "-0.02", "0", "--xhat0", "-0.019", "0")
#: What a linear axis's text must never say: the rotary units (rad as a word, N m, kg m^2).
ROTARY_WORDS = re.compile(r"\brad\b|rad/s|N m\b|N m s/rad|kg m\^2")
SIDES = ("positive", "negative")


def rotary_words(text: str) -> list[str]:
    return sorted({m.group(0) for m in ROTARY_WORDS.finditer(text)})


def full_model() -> FrictionModel:
    """The example's friction with each branch's full viscous coefficient (as a test bench measures)."""
    b = {s: StribeckBranch(form="exp", **STATED[s]) for s in SIDES}
    return FrictionModel(b["positive"], b["negative"])


@pytest.fixture(scope="module")
def linear_fit_json():
    """A seeded constant-velocity experiment on the stage (80 points, 0.3 N noise) fitted in linear
    units, exactly as the file of ``frictobs fit --units linear --inertia 40 --json``."""
    v, tau = synthetic_experiment(full_model(), n_per_side=40, speed_range=(5e-4, 0.2), noise=0.3, seed=1)
    fit = fit_friction(v, tau, source="stage.csv", units="linear")
    out = json.loads(json.dumps(fit.to_dict()))
    out["inertia"] = MASS
    return out


@pytest.fixture(scope="module")
def linear_band(linear_fit_json):
    band = band_from_fit(linear_fit_json, spread=0.05)
    design = synthesize(band.plant(), lam=band.worst_slope()[0])
    return band, design, mismatch_bound(design, band, quantize=1e6)


# -- the units and the plant file ----------------------------------------------------------------
def test_issue21_item2_unit_strings_of_both_systems():
    assert (ROTARY.position, ROTARY.velocity, ROTARY.force, ROTARY.viscous, ROTARY.inertia) == (
        "rad", "rad/s", "N m", "N m s/rad", "kg m^2",
    )  # fmt: skip
    assert (LINEAR.position, LINEAR.velocity, LINEAR.force, LINEAR.viscous, LINEAR.inertia) == (
        "m", "m/s", "N", "N s/m", "kg",
    )  # fmt: skip
    assert LINEAR.friction_parameters() == {"Fs": "N", "Fc": "N", "vs": "m/s", "Fv": "N s/m", "delta": "-",
                                            "lambda": "N s/m"}  # fmt: skip
    assert units_of(None) is ROTARY and units_of("linear") is LINEAR
    with pytest.raises(InputError, match=r"received 'metric'"):
        units_of("metric")


def test_issue21_item2_linear_plant_file_round_trip(tmp_path):
    p = load_plant(EXAMPLE)
    assert p.units == "linear" and p.unit is LINEAR
    # the example's matrices are those of its stated mass and viscous coefficient
    assert np.array_equal(p.A, [[0.0, 1.0], [0.0, -FV_A / MASS]])
    assert np.array_equal(p.B, [[0.0], [1.0 / MASS]])
    assert p.max_torque == (-600.0, 600.0)
    assert p.friction.positive.Fv == STATED["positive"]["Fv"] - FV_A
    path = tmp_path / "again.toml"
    path.write_text(p.to_toml())
    q = load_plant(path)
    assert q.units == "linear" and q.to_dict() == p.to_dict() and p.to_dict()["units"] == "linear"
    assert Plant.from_dict(json.loads(json.dumps(p.to_dict()))).units == "linear"
    # the copies keep the units
    assert p.with_max_torque(700.0).units == p.with_load_torque(-3.0).units == "linear"
    assert p.with_units("rotary").units == "rotary"
    # a rotary plant's file and dict are as before (no key)
    assert "units" not in rotating_arm().to_dict() and "units" not in rotating_arm().to_toml()


@pytest.mark.parametrize("value", ["metric", 1, True])
def test_issue21_item2_bad_units_are_refused_with_the_value(tmp_path, value):
    text = EXAMPLE.read_text().replace('units = "linear"', f"units = {json.dumps(value)}")
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(PlantFileError, match=re.escape(repr(value))):
        load_plant(path)


def test_issue21_item2_linear_encoder_counts_per_metre():
    assert encoder_quantum(1e6, units="linear") == 1e-6  # a 1 um scale
    assert encoder_quantum(4096, 1 / 0.005, units="linear") == pytest.approx(0.005 / 4096)  # 5 mm lead
    assert encoder_quantum(20000) == 2 * math.pi / 20000  # rotary as before
    assert Sampling(rate=5000, quantize=1e6).for_units("linear").quantum == 1e-6
    with pytest.raises(InputError, match="per metre"):
        Sampling(rate=5000, quantize=1e6, units="linear").for_units("rotary")


# -- every command's text for the linear example ---------------------------------------------------
def test_issue21_item2_cli_text_of_a_linear_axis_is_in_m_and_n(capsys, tmp_path):
    design = tmp_path / "design.json"
    code, out, err = run(capsys, "synthesize", "--plant", str(EXAMPLE), *START, "--rate", "5000",
                         "--quantize", "1e6", "--no-knee", "--out", str(design))  # fmt: skip
    assert code == 0, err
    texts = {"synthesize": out}
    assert "lambda       -3240 N s/m" in out  # -(45 - 32) / 0.004 + 10: eq. (6) with delta = 1, the element
    assert "force limit  [-600, 600] N" in out and "q = 1e-06 m" in out and "m/s per m" in out
    d = json.loads(design.read_text())
    k, L, N = (np.ravel(d[key]).tolist() for key in ("k", "L", "N"))
    commands = {
        "verify": ("verify", "--plant", str(EXAMPLE), "--k", *map(repr, k), "--L", *map(repr, L),
                   "--N", *map(repr, N), *START, "--rate", "5000", "--quantize", "1e6"),
        "simulate": ("simulate", "--design", str(design), *START, "--T", "1", "--rate", "5000",
                     "--quantize", "1e6"),
        "simulate reference": ("simulate", "--design", str(design), "--T", "1", "--reference",
                               "scurve:0.02,0.05,0.5", "--compare"),
        "friction": ("friction", "--plant", str(EXAMPLE)),
        "sweep": ("sweep", "--design", str(design), "--monte-carlo", "3", "--spread", "5", *START,
                  "--T", "1"),
        "tradeoff": ("tradeoff", "--plant", str(EXAMPLE), *START, "--points", "3"),
    }  # fmt: skip
    for name, argv in commands.items():
        code, out, err = run(capsys, *argv)
        assert code == 0, (name, err)
        texts[name] = out + err
    for name, text in texts.items():
        assert rotary_words(text) == [], (name, rotary_words(text))
        assert re.search(r"\d m\b|\d N\b|N s/m|m/s", text), name
    assert "steady-state error |y(T)|" in texts["simulate"] and " m\n" in texts["simulate"]
    assert "peak / RMS force" in texts["simulate"] and "quantum 1e-06 m" in texts["simulate"]
    assert "tracking error max / RMS" in texts["simulate reference"]
    assert "lambda = -3240 N s/m" in texts["friction"]
    assert "robustness" in texts["verify"] and "N s/m" in texts["verify"]


def test_issue21_item2_fit_in_linear_units_and_its_plant_file(capsys, tmp_path):
    v, tau = synthetic_experiment(full_model(), n_per_side=20, speed_range=(5e-4, 0.2), noise=0.3, seed=3)
    data = tmp_path / "stage.csv"
    rows = "".join(f"{1e3 * float(a)!r},{float(b)!r}\n" for a, b in zip(v, tau, strict=True))
    data.write_text("velocity,torque\n" + rows)
    plant = tmp_path / "stage.toml"
    code, out, err = run(capsys, "fit", str(data), "--velocity-unit", "mm/s", "--inertia", "40", "--name",
                         "stage", "--out", str(plant))  # fmt: skip
    assert code == 0, err
    assert rotary_words(out + err) == [], rotary_words(out + err)
    assert "Fs [N]" in out and "vs [m/s]" in out and "lambda [N s/m]" in out
    p = load_plant(plant)
    assert p.units == "linear" and p.B[1, 0] == pytest.approx(1.0 / MASS)
    assert "M = 40.0 kg" in plant.read_text()
    code, out, _ = run(capsys, "fit", str(data), "--velocity-unit", "mm/s", "--json")
    d = json.loads(out)
    assert d["unit_system"] == "linear" and d["units"]["lambda"] == "N s/m"
    # the velocity column was read in mm/s: vs comes out in m/s (the stated 4 mm/s within 20 %)
    assert d["positive"]["vs"] == pytest.approx(STATED["positive"]["vs"], rel=0.2)
    code, _, err = run(capsys, "fit", str(data), "--velocity-unit", "rpm", "--units", "linear")
    assert code == 2 and "rotary unit" in err and err.count("\n") == 1


def test_issue21_item2_friction_vs_has_no_silent_default(capsys):
    code, out, err = run(capsys, "friction", "--model", "stribeck-exp", "--Fs", "0.5", "--Fc", "0.3")
    assert code == 2 and out == "" and "needs --vs" in err and "no default" in err
    code, out, _ = run(capsys, "friction", "--model", "stribeck-exp", "--Fs", "45", "--Fc", "32", "--vs",
                       "0.004", "--units", "linear")  # fmt: skip
    assert code == 0 and out.startswith("lambda = -3250 N s/m")  # -(45 - 32) / 0.004, eq. (6) delta = 1


# -- item 4 on a linear axis: the band certificate in m ---------------------------------------------
def test_issue21_item4_linear_band_is_in_linear_units(linear_band, linear_fit_json):
    band, design, bound = linear_band
    assert band.units == "linear" and band.plant().units == "linear"
    assert band.plant().B[1, 0] == pytest.approx(1.0 / MASS)
    f = linear_fit_json
    fvA = min(f["positive"]["Fv"], f["negative"]["Fv"])
    lam = min(
        0.95 * f[s]["Fv"] - (1.05 * f[s]["Fs"] - 0.95 * f[s]["Fc"]) / (0.95 * f[s]["vs"]) for s in SIDES
    )
    assert design.lam == pytest.approx(lam - fvA, rel=1e-12)  # eq. (6) at the band's corner
    assert bound.quantum == 1e-6 and bound.units == "linear"
    assert bound.position_counts == pytest.approx(bound.position_error / 1e-6)
    text = "\n".join(bound.lines())
    assert rotary_words(text) == [] and " m (" in text and " counts)" in text
    assert bound.to_dict()["units"]["position_error"] == "m"


def test_issue21_item4_linear_joint_certificate_rechecked_with_plain_numpy(linear_band):
    _, design, bound = linear_band
    assert bound.proven and bound.method == "joint"
    p = design.problem.plant
    A, B, C, E = (np.asarray(x, float) for x in (p.A, p.B, p.C, p.E))
    L, k, N = design.gains.L.reshape(2, 1), design.gains.k.reshape(1, 1), design.gains.N.reshape(1, 2)
    H = E - k @ C
    M = A - L @ C - design.lam * B @ H
    Pj, S, a, omega = bound.P_joint, bound.S, bound.nu, bound.omega
    assert np.linalg.eigvalsh(Pj).min() > 0 and np.linalg.eigvalsh(S).min() > 0
    t = float(B[:, 0] @ Pj @ B[:, 0]) / (H @ B).item()
    assert t > 0 and np.allclose(B.T @ Pj, t * H, rtol=1e-9, atol=0)
    for delta in (bound.level.eps, -bound.level.eps):
        Md = M - delta * B @ k @ C
        X12 = -delta * Pj @ B @ E + C.T @ L.T @ S
        X22 = S @ (A + B @ N) + (A + B @ N).T @ S + a * S
        X = np.block([[Pj @ Md + Md.T @ Pj + a * Pj, X12], [X12.T, X22]])
        g = np.concatenate([-(Pj @ B)[:, 0], np.zeros(2)])
        full = np.block([[X, g[:, None]], [g[None, :], np.array([[-omega * (1 + 1e-9)]])]])
        assert np.linalg.eigvalsh(0.5 * (full + full.T)).max() <= 1e-9 * np.abs(full).max()
    r = math.sqrt(omega / a) * bound.level.d
    c = C[0]
    assert bound.position_error <= r * math.sqrt(c @ np.linalg.solve(Pj, c) + c @ np.linalg.solve(S, c)) * (
        1 + 1e-9
    )
    assert bound.observer_error <= r * math.sqrt(c @ np.linalg.solve(Pj, c)) * (1 + 1e-9)


def test_issue21_item4_linear_band_sweep_lies_inside_the_proven_bounds(linear_band):
    band, design, bound = linear_band
    sweep = band_sweep(design, band, bound, count=3, seed=2, T=4.0, window=1.0, x0=[-0.02, 0.0],
                       xhat0=[-0.019, 0.0])  # fmt: skip
    assert all(band.contains(m) for m in sweep.models) and len(sweep.models) == 6
    assert sweep.worst_position <= bound.position_error
    assert sweep.worst_observer <= bound.observer_error
    assert sweep.inside
    assert sweep.position[0] > 0.0  # not vacuous: the mismatch shows (a corner sticks off the set-point)
    text = "\n".join(sweep.lines())
    assert rotary_words(text) == [] and f"{sweep.worst_position:.3g} m" in text


def test_issue21_item4_cli_from_fit_on_a_linear_fit_prints_m_and_counts(capsys, tmp_path, linear_fit_json):
    path = tmp_path / "fit.json"
    path.write_text(json.dumps(linear_fit_json))
    code, out, err = run(capsys, "synthesize", "--from-fit", str(path), "--band-spread", "5", "--quantize",
                         "1e6", "--no-knee")  # fmt: skip
    assert code == 0, err
    assert rotary_words(out) == [], rotary_words(out)
    line = next(x for x in out.splitlines() if x.startswith("  band bound"))
    observer_m = float(line.split("|C e| <= ")[1].split(" m")[0])
    observer_counts = float(line.split(" m (")[1].split(" counts")[0])
    assert observer_counts == pytest.approx(observer_m / 1e-6, rel=5e-3)
    assert "(proven)" in line and "N s/m" in out


def _strings(obj, path=""):
    """Every string of a JSON object with its path."""
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _strings(v, f"{path}.{k}")
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _strings(v, f"{path}[{i}]")
    elif isinstance(obj, str):
        yield path, obj


def test_issue21_item2_json_of_a_linear_axis_names_no_rotary_unit(capsys, tmp_path):
    design = tmp_path / "design.json"
    code, out, err = run(capsys, "synthesize", "--plant", str(EXAMPLE), *START, "--rate", "5000",
                         "--quantize", "1e6", "--no-knee", "--json", "--out", str(design))  # fmt: skip
    assert code == 0, err
    found = {"synthesize": json.loads(out)}
    assert found["synthesize"]["plant"]["units"] == "linear"
    assert found["synthesize"]["implicit_iss_bound"]["units"]["quantum"] == "m"
    code, out, err = run(capsys, "simulate", "--design", str(design), *START, "--T", "0.5", "--json")
    assert code == 0, err
    found["simulate"] = json.loads(out)
    assert found["simulate"]["setup"]["units"] == "linear"
    assert found["simulate"]["units"]["steady_state_error"] == "m"
    assert found["simulate"]["units"]["peak_torque"] == "N"
    code, out, err = run(capsys, "export", "--design", str(design), "--rate", "5000", "--format", "json")
    assert code == 0, err
    found["export"] = json.loads(out)
    assert found["export"]["units"]["u"] == "N" and found["export"]["units"]["lambda"] == "N s/m"
    for name, data in found.items():
        bad = [(p, s) for p, s in _strings(data) if rotary_words(s)]
        assert bad == [], (name, bad[:3])


def test_issue21_item2_c_header_of_a_linear_axis_comments_in_n_and_m(capsys, tmp_path):
    design = tmp_path / "design.json"
    code, _, err = run(
        capsys, "synthesize", "--plant", str(EXAMPLE), *START, "--no-knee", "--out", str(design)
    )
    assert code == 0, err
    header = tmp_path / "stage.h"
    code, out, err = run(capsys, "export", "--design", str(design), "--rate", "5000", "--format", "c",
                         "--out", str(header))  # fmt: skip
    assert code == 0, err
    text = header.read_text()
    assert rotary_words(text + out) == [], rotary_words(text + out)
    assert "#define FROBS_POS_FS 45.0  /* static level [N] */" in text
    assert "/* force limit [N] */" in text and re.search(r"vs = 0\.004\d* m/s \*/", text)
    code, out, err = run(capsys, "export", "--design", str(design), "--rate", "5000", "--format", "json")
    assert DiscreteController.from_dict(json.loads(out)).units == "linear"


def test_issue21_item2_figures_of_a_linear_axis_are_labelled_in_m_and_n(linear_band):
    from frictobs.plotting.identification import plot_fit, plot_friction
    from frictobs.plotting.simulation import plot_response
    from frictobs.simulation import simulate

    band, design, _ = linear_band
    v, tau = synthetic_experiment(full_model(), n_per_side=10, speed_range=(5e-4, 0.2), noise=0.3, seed=4)
    figures = {
        "fit": plot_fit(fit_friction(v, tau, delta=1.0, units="linear")),
        "friction": plot_friction(full_model(), units="linear"),
        "response": plot_response(
            simulate(band.plant(), gains=design.gains, x0=[-0.02, 0.0], xhat0=[-0.019, 0.0], T=0.2)
        ),
    }
    for name, fig in figures.items():
        words = [ax.get_xlabel() + " " + ax.get_ylabel() + " " + ax.get_title() for ax in fig.axes]
        text = " ".join(words) + " " + (fig._suptitle.get_text() if fig._suptitle else "")
        assert rotary_words(text) == [], (name, rotary_words(text))
        assert "[m/s]" in text or "[m]" in text, name
        assert "[N]" in text or "N s/m" in text, name


def test_issue21_item2_a_linear_axis_has_no_default_start(capsys, tmp_path):
    """The Fig. 4 start (-1.57, the arm's angle) is refused as a stage's move: one line each."""
    design = tmp_path / "design.json"
    code, _, err = run(capsys, "synthesize", "--plant", str(EXAMPLE), "--no-knee")
    assert code == 2 and err.count("\n") == 1 and "--x0 and --xhat0" in err and "in m and m/s" in err
    code, _, err = run(
        capsys, "synthesize", "--plant", str(EXAMPLE), *START, "--no-knee", "--out", str(design)
    )
    assert code == 0, err
    code, _, err = run(capsys, "simulate", "--design", str(design), "--T", "0.1")
    assert code == 2 and err.count("\n") == 1 and "--x0" in err and "linear axis" in err
    assert rotary_words(err) == []


def test_issue21_item2_sweep_draws_only_from_a_fit_in_the_plant_units(capsys, tmp_path, linear_fit_json):
    fit = tmp_path / "fit.json"
    fit.write_text(json.dumps(linear_fit_json))
    rotary = dict(linear_fit_json)
    del rotary["unit_system"]
    arm_fit = tmp_path / "arm_fit.json"
    arm_fit.write_text(json.dumps(rotary))
    design = tmp_path / "design.json"
    code, _, err = run(capsys, "synthesize", "--plant", str(EXAMPLE), *START, "--no-knee", "--out",
                       str(design))  # fmt: skip
    assert code == 0, err
    common = ("sweep", "--design", str(design), "--monte-carlo", "2", *START, "--T", "0.5")
    code, out, err = run(capsys, *common, "--from-fit", str(fit))
    assert code == 0, err
    assert rotary_words(out) == [] and "max |y| over the final window <= 0.001 m" in out
    code, out, err = run(capsys, *common, "--from-fit", str(arm_fit))
    assert code == 2 and out == "" and err.count("\n") == 1 and "is a fit in rotary units" in err


def test_issue21_item2_a_linear_fit_refuses_in_n():
    from frictobs.errors import DataError

    v, tau = synthetic_experiment(full_model(), n_per_side=10, speed_range=(5e-4, 0.2), noise=0.3, seed=5)
    with pytest.raises(DataError, match=r"sign\(v\)\*torque is -\d+(\.\d+)? N \(") as info:
        fit_friction(v, -tau, units="linear")  # the force opposes the motion
    assert rotary_words(str(info.value)) == [] and "flip its sign" in str(info.value)
    with pytest.raises(InputError, match="received 'metric'"):
        fit_friction(v, tau, units="metric")


def test_issue21_item2_a_rotary_design_does_not_run_a_linear_plant(capsys, tmp_path):
    design = tmp_path / "arm.json"
    code, _, err = run(capsys, "synthesize", "--no-knee", "--out", str(design))
    assert code == 0, err
    code, out, err = run(capsys, "simulate", "--design", str(design), "--plant", str(EXAMPLE), *START,
                         "--T", "0.1")  # fmt: skip
    assert code == 2 and out == "" and err.count("\n") == 1 and "rotary units" in err


def test_issue21_item2_a_linear_fit_has_no_default_mass(linear_fit_json):
    v, tau = synthetic_experiment(full_model(), n_per_side=10, speed_range=(5e-4, 0.2), noise=0.3, seed=6)
    fit = fit_friction(v, tau, delta=1.0, units="linear")
    with pytest.raises(InputError, match="moving mass"):
        fit.plant()
    assert fit.plant(inertia=MASS).B[1, 0] == pytest.approx(1.0 / MASS)
    no_mass = {k: v for k, v in linear_fit_json.items() if k != "inertia"}
    with pytest.raises(InputError, match="no mass M"):
        band_from_fit(no_mass, spread=0.05)
    with pytest.raises(InputError, match=r"mass M \[kg\]"):
        band_from_fit(linear_fit_json, spread=0.05, inertia=-1.0)
