"""A catalogue of bad and edge inputs across every sub-command and the Python API.

Each CLI case runs ``frictobs`` in-process (:mod:`tests.cli_runner`) and asserts the exit code,
that stderr is a single line (none or one warning for accepted input) without a traceback,
and, for bad input, a phrase of the message. Accepted edge cases also check the answer against
a value derived here independently: closed forms of the sector constant (eq. 6, 7), the SPR
rules of the arm (Khalil, Lemma 6.1, with Table I) and the paper's numbers.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from .cli_runner import run

ROOT = Path(__file__).resolve().parents[1]
ARM_TOML = (ROOT / "examples" / "arm.toml").read_text()
ARM_CSV = ROOT / "examples" / "arm_friction.csv"
BASELINE = ROOT / "benchmarks" / "baseline.json"

# Table I of the paper and the arm of eq. (27), written out here
J, FV_MINUS = 0.026, 0.079
FS, FC, VS = 0.57, 0.39, 0.07
LAMBDA_PAPER = -2.572


def _arm(old: str, new: str) -> str:
    assert old in ARM_TOML, old
    return ARM_TOML.replace(old, new, 1)


_SMALL = "A = [[0.0, 1.0], [0.0, -1.0]]\nB = [[0.0], [1.0]]\nC = [[1.0, 0.0]]\nE = [[0.0, 1.0]]\n"

#: name -> file content (str or bytes) of the files the cases use
FILES: dict[str, str | bytes] = {
    "binary.toml": bytes(range(256)) * 4,
    "latin1.toml": ARM_TOML.replace("rotating arm", "rotating arm \xe9").encode("latin-1"),
    "empty.toml": "",
    "truncated.toml": ARM_TOML[: len(ARM_TOML) // 2],
    "fs_bool.toml": _arm("Fs = 0.57", "Fs = true"),
    "fs_string.toml": _arm("Fs = 0.57", 'Fs = "0.57"'),
    "fs_nan.toml": _arm("Fs = 0.57", "Fs = nan"),
    "fs_huge.toml": _arm("Fs = 0.57", "Fs = 1e308"),
    "vs_zero.toml": _arm("vs = 0.07", "vs = 0.0"),
    "delta_half.toml": _arm("delta = 1.0", "delta = 0.5"),
    "form_bad.toml": _arm('form = "exp"', 'form = "cubic"'),
    "name_list.toml": _arm('name = "1-DOF rotating arm (eq. 27, Table I)"', "name = [1, 2]"),
    "a_string.toml": _arm("A = [[0.0, 1.0], [0.0, -3.0384615384615388]]", 'A = "eye"'),
    "a_ragged.toml": _arm("A = [[0.0, 1.0], [0.0, -3.0384615384615388]]", "A = [[0.0, 1.0], [0.0]]"),
    "a_inf.toml": _arm("A = [[0.0, 1.0], [0.0, -3.0384615384615388]]", "A = [[0.0, 1.0], [0.0, -inf]]"),
    "a_huge.toml": _arm("A = [[0.0, 1.0], [0.0, -3.0384615384615388]]", "A = [[0.0, 1.0], [0.0, -1e308]]"),
    "b_shape.toml": _arm("B = [[0.0], [38.46153846153846]]", "B = [[0.0, 1.0], [38.46, 0.0]]"),
    "no_b.toml": _arm("B = [[0.0], [38.46153846153846]]", ""),
    "unobservable.toml": _arm("C = [[1.0, 0.0]]", "C = [[0.0, 1.0]]"),
    "uncontrollable.toml": _arm("B = [[0.0], [38.46153846153846]]", "B = [[1.0], [0.0]]"),
    "dahl.toml": _SMALL + '[friction]\nmodel = "dahl"\nFc = 0.3\n',
    "coulomb.toml": _SMALL + '[friction]\nmodel = "coulomb"\nFc = 0.3\n',
    "coulomb_fs.toml": _SMALL + '[friction]\nmodel = "coulomb"\nFc = 0.3\nFs = 0.5\n',
    "no_friction.toml": _SMALL,
    "friction_list.toml": _SMALL + "friction = [1, 2]\n",
    "unknown_key.toml": "Q = 1\n" + _SMALL,
    "empty.csv": "",
    "header.csv": "velocity,torque\n",
    "columns.csv": "speed,force\n1,2\n-1,-2\n",
    "words.csv": "velocity,torque\n1,abc\n-1,-0.4\n",
    "nan.csv": "velocity,torque\n"
    + "".join(f"{v},{0.4 if v > 0 else -0.4}\n" for v in (1, 2, -1, -2))
    + "0.5,nan\n",
    "subnormal.csv": ARM_CSV.read_text().replace("-0.682329,", "5e-324,", 1),
    "huge_torque.csv": ARM_CSV.read_text().replace(",-0.429194", ",1e308", 1),
    "zeros.csv": "velocity,torque\n0,0.1\n0,0.2\n0,0.3\n",
    "binary.csv": b"\xff\xfe\x00\x01velocity",
    "binary.json": b"\xff\xfe{\x00",
    "truncated.json": '{"plant": {"A": [[0.0, 1.0]',
    "list.json": "[1, 2, 3]",
    "deep.json": "[" * 100_000 + "]" * 100_000,
    "null_format.json": '{"format": null}',
    # issue 18 item 15: numbers Python will not convert, nesting beyond its recursion limit
    "p_5000_digits.toml": _arm("Fs = 0.57", "Fs = " + "1" * 5000),
    "deep3000.toml": "A = " + "[" * 3000 + "]" * 3000 + "\n",
}


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> dict[str, str]:
    """Paths of :data:`FILES`, plus designs and baselines derived from real outputs."""
    folder = tmp_path_factory.mktemp("catalogue")
    paths = {}
    for name, content in FILES.items():
        path = folder / name
        if isinstance(content, bytes):
            path.write_bytes(content)
        else:
            path.write_text(content, encoding="utf-8")
        paths[name] = str(path)
    from frictobs import rotating_arm
    from frictobs.synthesis.observer import synthesize

    design = json.loads(synthesize(rotating_arm(), lam=LAMBDA_PAPER, max_pole_radius=50.0).to_json())

    def edited(name: str, **changes) -> None:
        data = json.loads(json.dumps(design))
        for key, value in changes.items():
            data[key] = value(data[key]) if callable(value) else value
        (folder / name).write_text(json.dumps(data))
        paths[name] = str(folder / name)

    edited("design.json")
    edited("d_k_low.json", k=lambda k: [0.5 * k[0]])
    edited("d_beta.json", beta=lambda b: 5 * b)
    edited("d_P.json", P=[[1.0, 0.0], [0.0, 1.0]])
    edited("d_limits.json", limits="x")
    edited("d_L_str.json", L="abc")
    edited("d_L_shape.json", L=[[1.0, 2.0]])
    edited("d_lambda_bool.json", **{"lambda": True})
    edited("d_binding.json", binding="sideways")
    edited("d_stats.json", stats=[1])
    edited("d_upper.json", upper_bound={"value": "abc"})
    edited("d_no_plant.json", plant=None)
    edited("d_beta_sup.json", beta_sup="abc")  # informative: ignored
    edited("d_no_N.json", N=None)
    edited("d_lambda_ragged.json", **{"lambda": [1, [2, 3]]})
    edited("d_P_huge.json", P=[[1e308, 0.0], [0.0, 1.0]])
    huge_vs = json.loads(json.dumps(design["plant"]))
    huge_vs["friction"]["positive"]["vs"] = 1e308
    edited("d_vs_huge.json", plant=huge_vs)
    friction = json.loads(json.dumps(design["plant"]))
    friction["friction"]["positive"]["vs"] = 0.0027
    edited("d_friction.json", plant=friction, lambda_source="given")
    text = json.dumps(design)  # k as an integer of 5000 digits (Python's limit is 4300)
    (folder / "d_5000_digits.json").write_text(
        text.replace(json.dumps(design["k"]), "[" + "9" * 5000 + "]", 1)
    )
    paths["d_5000_digits.json"] = str(folder / "d_5000_digits.json")
    from frictobs.identification import read_friction_csv

    fit = json.loads(json.dumps(_fit_of(read_friction_csv(ARM_CSV)).to_dict(), default=str))

    def fit_file(name: str, edit: Callable[[dict], object]) -> None:
        data = json.loads(json.dumps(fit))
        edit(data)
        (folder / name).write_text(json.dumps(data))
        paths[name] = str(folder / name)

    fit_file("fit.json", lambda d: None)
    fit_file("f_no_negative.json", lambda d: d.pop("negative"))
    fit_file(
        "f_negative_variance.json", lambda d: d["negative"]["covariance"]["matrix"][2].__setitem__(2, -1e-6)
    )
    fit_file("f_5000_digits.json", lambda d: None)
    raw = (folder / "f_5000_digits.json").read_text()
    (folder / "f_5000_digits.json").write_text(raw.replace('"Fs": ', '"Fs": ' + "7" * 5000 + ', "x": ', 1))
    paths["fifo"] = str(folder / "fifo")
    os.mkfifo(folder / "fifo")
    base = json.loads(BASELINE.read_text())
    base["accuracy"][0]["value"] = None
    (folder / "b_null.json").write_text(json.dumps(base))
    paths["b_null.json"] = str(folder / "b_null.json")
    paths["nodir"] = str(folder / "no" / "such" / "dir" / "out")
    paths["folder"] = str(folder)
    return paths


@dataclass(frozen=True)
class Case:
    """``frictobs *argv``: its exit code, a phrase of stderr (errors) and a check of stdout."""

    argv: tuple[str, ...]
    code: int
    needle: str = ""
    check: Callable[[str], bool] | None = None


def _json(predicate: Callable[[dict], bool]) -> Callable[[str], bool]:
    return lambda out: predicate(json.loads(out))


def _close(a: float, b: float, rtol: float = 1e-6) -> bool:
    return math.isclose(a, b, rel_tol=rtol)


# closed forms of the sector constant (eq. 5-7), derived here: the steepest slope of the drop
# (Fs - Fc) s(v / vs) is -(Fs - Fc)/vs max|s'|, s(x) = exp(-x^d) or 1 / (1 + x^d)
def _exp_factor(d: float) -> float:
    x = ((d - 1) / d) ** (1 / d)
    return d * x ** (d - 1) * math.exp(-(x**d)) if d > 1 else 1.0


def _rational_factor(d: float) -> float:
    x = ((d - 1) / (d + 1)) ** (1 / d)
    return d * x ** (d - 1) / (1 + x**d) ** 2 if d > 1 else 1.0


STRIBECK = ("--Fs", str(FS), "--Fc", str(FC), "--vs", str(VS))
K_SPR = -(LAMBDA_PAPER + FV_MINUS) / J  # k > -(lambda + Fv)/J (Khalil, Lemma 6.1)

S, V, F, FIT, SIM, B, T = "synthesize", "verify", "friction", "fit", "simulate", "bench", "tradeoff"
LAM = ("--lambda", str(LAMBDA_PAPER))
GAINS = ("--k", "98", "--L", "100", "80")  # Table II nominal gains

CASES: dict[str, Case] = {
    # -- the command itself
    "no such command": Case(("nosuch",), 2, "invalid choice"),
    "unknown option": Case((S, "--nosuch"), 2, "unrecognized arguments"),
    "option without value": Case((S, "--lambda"), 2, "expected one argument"),
    # -- synthesize: numbers
    "lambda nan": Case((S, "--lambda", "nan"), 2, "lambda"),
    "lambda inf": Case((S, "--lambda", "-inf"), 2, "lambda"),
    "lambda -1e308": Case((S, "--lambda", "-1e308"), 2, "beyond what double precision"),
    "lambda word": Case((S, "--lambda", "abc"), 2, "expected a number, received 'abc'"),
    "lambda complex": Case((S, "--lambda", "-2+1j"), 2, "lambda"),
    "radius 0": Case((S, *LAM, "--max-pole-radius", "0"), 2, "max"),
    "radius negative": Case((S, *LAM, "--max-pole-radius", "-5"), 2, "max"),
    "radius 1e308": Case((S, *LAM, "--max-pole-radius", "1e308"), 2, "beyond what double precision"),
    "radius nan": Case((S, *LAM, "--max-pole-radius", "nan"), 2, "max"),
    "max-k 1e308": Case((S, *LAM, "--max-k", "1e308"), 2, "beyond what double precision"),
    "max-k negative": Case((S, *LAM, "--max-k", "-1"), 2, "max"),
    "decay fraction 0": Case((S, *LAM, "--decay-fraction", "0"), 2, "decay"),
    "decay fraction 1.5": Case((S, *LAM, "--decay-fraction", "1.5"), 2, "decay"),
    "decay fraction word": Case((S, *LAM, "--decay-fraction", "x"), 2, "expected a number"),
    "poles huge": Case((S, *LAM, "--poles", "-1e200", "-2e200"), 2, "beyond what double precision"),
    "poles unstable": Case((S, *LAM, "--poles", "1", "2"), 2, "pole"),
    "poles count": Case((S, *LAM, "--poles", "-10"), 2, "2"),
    "poles nan": Case((S, *LAM, "--poles", "nan", "nan"), 2, "pole"),
    "noise gain negative": Case((S, *LAM, "--max-noise-gain", "-1"), 2, "noise"),
    "rate 0": Case((S, *LAM, "--rate", "0"), 2, "rate"),
    "quantize negative": Case((S, *LAM, "--rate", "1000", "--quantize", "-1"), 2, "quantize"),
    "gear ratio 0": Case((S, *LAM, "--rate", "1000", "--quantize", "4096", "--gear-ratio", "0"), 2, "gear"),
    # the closed form of the arm (C B = 0): |k| > -(lambda + Fv)/J = 95.885
    "max-k below SPR (json)": Case(
        (S, *LAM, "--max-k", "10", "--json"),
        1,
        "below what SPR needs",
        _json(lambda d: d["status"] == "infeasible" and f"{K_SPR:.5g}" in d["reason"] and d["what_to_try"]),
    ),
    "max-k below SPR": Case((S, *LAM, "--max-k", "10"), 1, f"|k| > {K_SPR:.5g}"),
    "out in a missing folder": Case(
        (S, *LAM, "--max-pole-radius", "20", "--out", "{nodir}"), 2, "cannot write"
    ),
    # -- plant files (through synthesize, friction, verify, simulate, bench, tradeoff)
    "plant missing": Case((S, "--plant", "{nodir}"), 2, "cannot read plant file"),
    "plant is a folder": Case((S, "--plant", "{folder}"), 2, "plant file"),
    "plant binary": Case((S, "--plant", "{binary.toml}"), 2, "not UTF-8"),
    "plant latin-1": Case((F, "--plant", "{latin1.toml}"), 2, "not UTF-8"),
    "plant empty": Case((S, "--plant", "{empty.toml}"), 2, "lacks"),
    "plant truncated": Case((S, "--plant", "{truncated.toml}"), 2, "truncated.toml"),
    "plant Fs = true": Case((F, "--plant", "{fs_bool.toml}"), 2, "received the boolean true"),
    "plant Fs string": Case((F, "--plant", "{fs_string.toml}"), 2, "write it without quotes"),
    "plant Fs nan": Case((F, "--plant", "{fs_nan.toml}"), 2, "Fs"),
    "plant Fs 1e308": Case((F, "--plant", "{fs_huge.toml}"), 2, "Fs"),
    "plant vs 0": Case((F, "--plant", "{vs_zero.toml}"), 2, "vs"),
    "plant delta 0.5": Case((F, "--plant", "{delta_half.toml}"), 2, "delta"),
    "plant unknown form": Case((F, "--plant", "{form_bad.toml}"), 2, "form"),
    "plant name list": Case((F, "--plant", "{name_list.toml}"), 2, "name must be a string"),
    "plant A string": Case((S, "--plant", "{a_string.toml}"), 2, "A"),
    "plant A ragged": Case((S, "--plant", "{a_ragged.toml}"), 2, "A"),
    "plant A inf": Case((S, "--plant", "{a_inf.toml}"), 2, "A"),
    "plant A 1e308": Case((S, "--plant", "{a_huge.toml}"), 2, "A"),
    "plant B shape": Case((S, "--plant", "{b_shape.toml}"), 2, "B"),
    "plant without B": Case((S, "--plant", "{no_b.toml}"), 2, "lacks B"),
    "plant unobservable": Case((S, "--plant", "{unobservable.toml}"), 2, "observable"),
    "plant uncontrollable": Case((S, "--plant", "{uncontrollable.toml}"), 2, "controllable"),
    "plant unknown model": Case((F, "--plant", "{dahl.toml}"), 2, "received 'dahl'"),
    "plant friction list": Case((F, "--plant", "{friction_list.toml}"), 2, "friction"),
    "plant unknown key": Case((S, "--plant", "{unknown_key.toml}"), 2, "Q"),
    "plant coulomb with Fs": Case((F, "--plant", "{coulomb_fs.toml}"), 2, "Fs"),
    "plant without friction": Case((F, "--plant", "{no_friction.toml}"), 2, "friction"),
    "synthesize without friction": Case((S, "--plant", "{no_friction.toml}"), 2, "lambda"),
    "verify plant binary": Case((V, *GAINS, "--plant", "{binary.toml}"), 2, "not UTF-8"),
    "simulate plant binary": Case((SIM, "--plant", "{binary.toml}"), 2, "not UTF-8"),
    "bench plant binary": Case((B, "--plant", "{binary.toml}"), 2, "not UTF-8"),
    "tradeoff plant binary": Case((T, "--plant", "{binary.toml}"), 2, "not UTF-8"),
    # Coulomb friction: a nondecreasing g, lambda = 0 (eq. 5)
    "friction of a coulomb plant": Case(
        (F, "--plant", "{coulomb.toml}", "--json"), 0, check=_json(lambda d: d["lambda"] == 0.0)
    ),
    # -- verify
    "verify without k": Case((V, "--L", "100", "80"), 2, "--k"),
    "verify Table II gains": Case(
        (V, *GAINS, *LAM, "--json"), 0, check=_json(lambda d: d["theorem1"] is True)
    ),
    # Khalil's rule l1 > k: k = 98, l1 = 97 is not SPR although l1 > -(lambda + Fv)/J
    "verify l1 below k": Case(
        (V, "--k", "98", "--L", "97", "80", *LAM, "--json"), 1, check=_json(lambda d: d["theorem1"] is False)
    ),
    # k below -(lambda + Fv)/J
    "verify k below the rule": Case(
        (V, "--k", "90", "--L", "100", "80", *LAM, "--json"), 1, check=_json(lambda d: d["theorem1"] is False)
    ),
    "verify unstable N": Case(
        (V, *GAINS, "--N", "8", "0.9", *LAM, "--json"), 1, check=_json(lambda d: d["theorem2"] is False)
    ),
    "verify L shape": Case((V, "--k", "98", "--L", "100", *LAM), 2, "L"),
    "verify k shape": Case((V, "--k", "98", "98", "--L", "100", "80", *LAM), 2, "k"),
    "verify N shape": Case((V, *GAINS, "--N", "8", *LAM), 2, "N"),
    "verify k nan": Case((V, "--k", "nan", "--L", "100", "80", *LAM), 2, "k"),
    "verify k 1e308": Case((V, "--k", "1e308", "--L", "100", "80", *LAM), 2, "beyond what double precision"),
    "verify L 1e308": Case(
        (V, "--k", "98", "--L", "1e308", "1e308", *LAM), 2, "beyond what double precision"
    ),
    "verify N 1e200": Case((V, *GAINS, "--N", "-1e200", "-1e200", *LAM), 2, "beyond what double precision"),
    "verify lambda word": Case((V, *GAINS, "--lambda", "x"), 2, "expected a number"),
    "verify rate 0": Case((V, *GAINS, *LAM, "--rate", "0"), 2, "rate"),
    # -- friction
    "friction without model": Case((F,), 2, "required"),
    "friction unknown model": Case((F, "--model", "dahl"), 2, "invalid choice"),
    "friction coulomb": Case(
        (F, "--model", "coulomb", "--Fc", "0.3", "--json"), 0, check=_json(lambda d: d["lambda"] == 0.0)
    ),
    "friction coulomb viscous": Case(
        (F, "--model", "coulomb", "--Fc", "0.3", "--Fv", "0.1", "--json"),
        0,
        check=_json(lambda d: _close(d["lambda"], 0.1)),
    ),
    "friction Table I exp": Case(
        (F, "--model", "stribeck-exp", *STRIBECK, "--delta", "1", "--json"),
        0,
        check=_json(lambda d: _close(d["lambda"], -(FS - FC) / VS)),
    ),
    "friction exp delta 2": Case(
        (F, "--model", "stribeck-exp", *STRIBECK, "--delta", "2", "--json"),
        0,
        check=_json(lambda d: _close(d["lambda"], -(FS - FC) / VS * _exp_factor(2.0))),
    ),
    "friction rational delta 2": Case(
        (F, "--model", "stribeck-rational", *STRIBECK, "--delta", "2", "--json"),
        0,
        check=_json(lambda d: _close(d["lambda"], -(FS - FC) / VS * _rational_factor(2.0))),
    ),
    "friction exp delta 1e6": Case(
        (F, "--model", "stribeck-exp", *STRIBECK, "--delta", "1e6", "--json"),
        0,
        check=_json(lambda d: _close(d["lambda"], -(FS - FC) / VS * _exp_factor(1e6), 1e-4)),
    ),
    "friction rational delta 1e6": Case(
        (F, "--model", "stribeck-rational", *STRIBECK, "--delta", "1e6", "--json"),
        0,
        check=_json(lambda d: _close(d["lambda"], -(FS - FC) / VS * _rational_factor(1e6), 1e-4)),
    ),
    "friction delta 0.5": Case((F, "--model", "stribeck-exp", *STRIBECK, "--delta", "0.5"), 2, "delta"),
    "friction delta nan": Case((F, "--model", "stribeck-exp", *STRIBECK, "--delta", "nan"), 2, "delta"),
    "friction vs 0": Case((F, "--model", "stribeck-exp", "--Fs", "0.5", "--Fc", "0.3", "--vs", "0"), 2, "vs"),
    "friction vs negative": Case(
        (F, "--model", "stribeck-exp", "--Fs", "0.5", "--Fc", "0.3", "--vs", "-1"), 2, "vs"
    ),
    "friction Fs nan": Case(
        (F, "--model", "stribeck-exp", "--Fs", "nan", "--Fc", "0.3", "--vs", "0.1"), 2, "Fs"
    ),
    "friction Fs 1e308": Case(
        (F, "--model", "stribeck-exp", "--Fs", "1e308", "--Fc", "0.3", "--vs", "0.1"), 2, "Fs"
    ),
    "friction Fc negative": Case((F, "--model", "coulomb", "--Fc", "-1"), 2, "Fc"),
    "friction without Fs": Case((F, "--model", "stribeck-exp", "--Fc", "0.3", "--vs", "0.1"), 2, "Fs"),
    "friction plot missing folder": Case(
        (F, "--model", "coulomb", "--Fc", "0.3", "--plot", "{nodir}"), 2, "cannot write"
    ),
    "friction data without plot": Case(
        (F, "--model", "coulomb", "--Fc", "0.3", "--data", "x.csv"), 2, "--plot"
    ),
    # -- fit
    "fit missing file": Case((FIT, "{nodir}"), 2, "cannot read"),
    "fit binary": Case((FIT, "{binary.csv}"), 2, "UTF-8"),
    "fit empty": Case((FIT, "{empty.csv}"), 2, "empty.csv"),
    "fit header only": Case((FIT, "{header.csv}"), 2, "header.csv"),
    "fit wrong columns": Case((FIT, "{columns.csv}"), 2, "velocity"),
    "fit words": Case((FIT, "{words.csv}"), 2, "abc"),
    "fit nan": Case((FIT, "{nan.csv}"), 2, "nan.csv"),
    "fit zero velocities": Case((FIT, "{zeros.csv}"), 2, "zeros.csv"),
    "fit velocity 5e-324": Case(
        (FIT, "{subnormal.csv}"), 2, "line 9: velocity is '5e-324', outside what the fit"
    ),
    "fit torque 1e308": Case(
        (FIT, "{huge_torque.csv}"), 2, "line 9: torque is '1e308', outside what the fit"
    ),
    "fit delta 0.5": Case((FIT, str(ARM_CSV), "--delta", "0.5"), 2, "delta"),
    "fit inertia 0": Case((FIT, str(ARM_CSV), "--inertia", "0"), 2, "inertia"),
    "fit delta and free delta": Case((FIT, str(ARM_CSV), "--delta", "2", "--free-delta"), 2, "not allowed"),
    "fit out missing folder": Case(
        (FIT, str(ARM_CSV), "--inertia", "0.026", "--name", "arm", "--out", "{nodir}"), 2, "cannot write"
    ),
    "fit out without inertia": Case((FIT, str(ARM_CSV), "--out", "{nodir}"), 2, "--out needs --inertia J"),
    # the example data are drawn from Table I: Fs+ within 0.01 of 0.57 and identified
    "fit Table I data": Case(
        (FIT, str(ARM_CSV), "--json"),
        0,
        check=_json(lambda d: d["identifiable"] is True and abs(d["positive"]["Fs"] - FS) < 0.01),
    ),
    # -- simulate
    "simulate T 1e-9": Case((SIM, "--T", "1e-9"), 2, "shorter than one integration step"),
    "simulate T 0": Case((SIM, "--T", "0"), 2, "T"),
    "simulate T negative": Case((SIM, "--T", "-1"), 2, "T"),
    "simulate T nan": Case((SIM, "--T", "nan"), 2, "T"),
    "simulate T 1e6": Case((SIM, "--T", "1e6"), 2, "work budget"),
    "simulate rate 1e-6": Case((SIM, "--rate", "1e-6", "--T", "1"), 2, "shorter than one sample period"),
    "simulate rate 5e-324": Case((SIM, "--rate", "5e-324"), 2, "shorter than one sample period"),
    "simulate T 1e308": Case((SIM, "--T", "1e308"), 2, "more than 1e308 integration steps"),
    "simulate dt 5e-324": Case((SIM, "--dt", "5e-324"), 2, "work budget"),
    "simulate rate 0": Case((SIM, "--rate", "0"), 2, "rate"),
    "simulate rate 1e12": Case((SIM, "--rate", "1e12", "--T", "1"), 2, "budget"),
    "simulate dt 0": Case((SIM, "--dt", "0"), 2, "dt"),
    "simulate dt beyond T": Case((SIM, "--dt", "1", "--T", "0.5"), 2, "shorter than one integration step"),
    "simulate x0 shape": Case((SIM, "--x0", "1"), 2, "x0"),
    "simulate x0 nan": Case((SIM, "--x0", "nan", "0"), 2, "x0"),
    "simulate x0 1e308": Case(
        (SIM, "--x0", "1e308", "0", "--T", "0.1"), 2, "x0 has an entry of magnitude 1e+308"
    ),
    "simulate k 1e200": Case((SIM, "--k", "1e200"), 2, "beyond what double precision"),
    "simulate xhat0 shape": Case((SIM, "--xhat0", "1", "2", "3"), 2, "xhat0"),
    "simulate k nan": Case((SIM, "--k", "nan"), 2, "k"),
    "simulate L shape": Case((SIM, "--L", "1"), 2, "L"),
    "simulate quantize 0": Case((SIM, "--rate", "1000", "--quantize", "0"), 2, "quantize"),
    "simulate gear ratio 0": Case(
        (SIM, "--rate", "1000", "--quantize", "4096", "--gear-ratio", "0"), 2, "gear"
    ),
    "simulate noise negative": Case((SIM, "--rate", "1000", "--noise", "-1"), 2, "noise"),
    "simulate compensation gain nan": Case((SIM, "--compensation-gain", "nan"), 2, "gain"),
    "simulate deadzone negative": Case((SIM, "--deadzone", "-1"), 2, "dead"),
    "simulate max steps 0": Case((SIM, "--max-steps", "0"), 2, "expected a positive integer"),
    "simulate max samples word": Case((SIM, "--max-samples", "x"), 2, "expected a positive integer"),
    "simulate csv missing folder": Case((SIM, "--T", "0.1", "--csv", "{nodir}"), 2, "cannot write"),
    "simulate uncertified alone": Case((SIM, "--uncertified"), 2, "--design"),
    "simulate envelope plot alone": Case((SIM, "--envelope-plot", "x.png"), 2, "--design"),
    "simulate design and gains": Case((SIM, "--design", "{design.json}", "--k", "98"), 2, "not both"),
    "simulate design missing": Case((SIM, "--design", "{nodir}"), 2, "cannot read"),
    "simulate design binary": Case((SIM, "--design", "{binary.json}"), 2, "not UTF-8"),
    "simulate design truncated": Case((SIM, "--design", "{truncated.json}"), 2, "not valid JSON"),
    "simulate design list": Case((SIM, "--design", "{list.json}"), 2, "must be a JSON object"),
    "simulate design nested": Case((SIM, "--design", "{deep.json}"), 2, "nested too deeply"),
    "simulate design limits": Case((SIM, "--design", "{d_limits.json}"), 2, "limits must be an object"),
    "simulate design L string": Case((SIM, "--design", "{d_L_str.json}"), 2, "L must be a numeric matrix"),
    "simulate design L shape": Case((SIM, "--design", "{d_L_shape.json}"), 2, "L must have shape"),
    "simulate design lambda bool": Case(
        (SIM, "--design", "{d_lambda_bool.json}"), 2, "lambda must be a real number"
    ),
    "simulate design binding": Case((SIM, "--design", "{d_binding.json}"), 2, "binding must be one of"),
    "simulate design stats": Case((SIM, "--design", "{d_stats.json}"), 2, "stats must be an object"),
    "simulate design upper bound": Case((SIM, "--design", "{d_upper.json}"), 2, "upper_bound.value"),
    "simulate design no plant": Case((SIM, "--design", "{d_no_plant.json}"), 2, "plant"),
    "simulate design k lowered": Case((SIM, "--design", "{d_k_low.json}"), 1, "fails its re-check: B'P = H"),
    "simulate design beta x5": Case((SIM, "--design", "{d_beta.json}"), 1, "PM + M'P"),
    "simulate design P = I": Case((SIM, "--design", "{d_P.json}"), 1, "fails its re-check"),
    "simulate design friction edited": Case(
        (SIM, "--design", "{d_friction.json}"), 1, "friction model's lambda covered"
    ),
    "simulate design lambda ragged": Case(
        (SIM, "--design", "{d_lambda_ragged.json}"), 2, "lambda must be a number"
    ),
    "simulate design P 1e308": Case(
        (SIM, "--design", "{d_P_huge.json}"), 2, "P has an entry of magnitude 1e+308"
    ),
    # vs = 1e308: the friction is Coulomb-like up to huge speeds, lambda = -(Fs - Fc)/vs ~ 0, the
    # arm's own lambda -1.625 (negative branch) is covered by -2.572: the design still holds
    "simulate design vs 1e308": Case(
        (SIM, "--design", "{d_vs_huge.json}", "--T", "0.01", "--json"),
        0,
        check=_json(lambda d: d["setup"]["certified"] is True and d["diverged"] is False),
    ),
    # Theorem 2 for an N given with a design: A + B N = [[0, 1], [8/J, (0.9 - Fv-)/J]] is unstable
    "simulate design with an unstable N": Case(
        (SIM, "--design", "{design.json}", "--N", "8", "0.9"), 1, "with the given N: A + B N Hurwitz"
    ),
    "simulate design with Table II N": Case(
        (SIM, "--design", "{design.json}", "--N", "-8", "-0.9", "--T", "0.1", "--json"),
        0,
        check=_json(lambda d: d["setup"]["certified"] is True and d["setup"]["N"] == [-8.0, -0.9]),
    ),
    "simulate design without N": Case(
        (SIM, "--design", "{d_no_N.json}", "--T", "0.1"), 2, "no feedback gain N"
    ),
    "simulate design beta_sup ignored": Case(
        (SIM, "--design", "{d_beta_sup.json}", "--T", "0.1", "--json"),
        0,
        check=_json(lambda d: d["diverged"] is False and "uncertified" not in d),
    ),
    "simulate design k lowered, uncertified": Case(
        (SIM, "--design", "{d_k_low.json}", "--uncertified", "--T", "0.1", "--json"),
        0,
        check=_json(lambda d: "B'P = H" in d["uncertified"]),
    ),
    # Theorem 2 fails for N = [8, 0.9] (A + B N unstable): the run diverges, exit 1
    "simulate unstable N": Case(
        (SIM, "--N", "8", "0.9", "--json"), 1, check=_json(lambda d: d["diverged"] is True)
    ),
    "simulate unstable N text": Case((SIM, "--N", "8", "0.9"), 1, check=lambda out: "DIVERGED" in out),
    # the Fig. 4 set-up by default: x(0) = [-pi/2, 0]
    "simulate defaults short": Case(
        (SIM, "--T", "0.01", "--json"),
        0,
        check=_json(lambda d: d["diverged"] is False and np.allclose(d["setup"]["x0"], [-1.57, 0.0])),
    ),
    # -- bench
    "bench case unknown": Case((B, "--case", "no.such.case"), 2, "no case matches"),
    "bench repeats 0": Case((B, "--repeats", "0"), 2, "repeats"),
    "bench ratio factor": Case((B, "--ratio-factor", "0.5"), 2, "ratio"),
    "bench quick and full": Case((B, "--quick", "--full"), 2, "not allowed"),
    "bench compare missing": Case((B, "--compare", "{nodir}"), 2, "cannot read baseline file"),
    "bench compare binary": Case((B, "--compare", "{binary.json}"), 2, "not UTF-8"),
    "bench compare truncated": Case((B, "--compare", "{truncated.json}"), 2, "not valid JSON"),
    "bench compare format": Case((B, "--compare", "{null_format.json}"), 2, "not a frictobs bench report"),
    "bench compare null value": Case((B, "--compare", "{b_null.json}"), 2, "has value null and no error"),
    "bench plant without friction": Case((B, "--plant", "{no_friction.toml}"), 2, "has no friction model"),
    "bench out missing folder": Case(
        (B, "--case", "paper.lambda_plus", "--out", "{nodir}"), 2, "cannot write"
    ),
    # -- tradeoff
    "tradeoff points 0": Case((T, "--points", "0"), 2, "points"),
    "tradeoff radius negative": Case((T, "--max-pole-radius", "-1"), 2, "max"),
    "tradeoff radius 1e308": Case((T, "--max-pole-radius", "1e308"), 2, "beyond what double precision"),
    "tradeoff noise gain 0": Case((T, "--max-noise-gain", "0"), 2, "noise"),
    "tradeoff json and csv": Case((T, "--json", "--csv"), 2, "not allowed"),
    "tradeoff lambda nan": Case((T, "--lambda", "nan"), 2, "lambda"),
    # -- issue 18 item 15: inputs that gave tracebacks, hangs or MemoryErrors
    "item15 design with a 5000-digit integer": Case(
        (SIM, "--design", "{d_5000_digits.json}", "--T", "0.01"), 2, "holds a number that cannot be read"
    ),
    "item15 plant with a 5000-digit integer": Case(
        (S, *LAM, "--plant", "{p_5000_digits.toml}"), 2, "holds a number that cannot be read"
    ),
    "item15 fit with a 5000-digit integer": Case(
        ("sweep", *GAINS, "--N", "-8", "-0.9", "--monte-carlo", "2", "--from-fit", "{f_5000_digits.json}"),
        2,
        "holds a number that cannot be read",
    ),
    "item15 toml nested 3000 deep": Case((S, *LAM, "--plant", "{deep3000.toml}"), 2, "nested too deeply"),
    "item15 from-fit a design": Case(
        ("sweep", *GAINS, "--N", "-8", "-0.9", "--monte-carlo", "2", "--from-fit", "{design.json}"),
        2,
        "it lacks the branch table(s) ['positive', 'negative']; it looks like a design file",
    ),
    "item15 from-fit a list": Case(
        ("sweep", *GAINS, "--N", "-8", "-0.9", "--monte-carlo", "2", "--from-fit", "{list.json}"),
        2,
        "fit must be the JSON object of a friction fit (FrictionFit.to_dict), received list",
    ),
    "item15 from-fit without negative": Case(
        ("sweep", *GAINS, "--N", "-8", "-0.9", "--monte-carlo", "2", "--from-fit", "{f_no_negative.json}"),
        2,
        "it lacks the branch table(s) ['negative']",
    ),
    "item15 radius 1e-300": Case(
        (S, *LAM, "--max-pole-radius", "1e-300"), 2, "--max-pole-radius 1e-300 is below what double precision"
    ),
    "item15 tradeoff radius 1e-300": Case(
        (T, "--max-pole-radius", "1e-300"), 2, "is below what double precision"
    ),
    "item15 poles 1e-300": Case(
        (S, *LAM, "--poles", "-1e-300", "-2e-300"),
        2,
        "magnitude 1e-300 are below what double precision can place",
    ),
    "item15 synthesize quantize 1e-300": Case(
        (S, *LAM, "--rate", "1000", "--quantize", "1e-300"), 2, "below one count per revolution"
    ),
    "item15 verify quantize 1e-300": Case(
        (V, *GAINS, "--N", "-8", "-0.9", "--rate", "1000", "--quantize", "1e-300"),
        2,
        "below one count per revolution",
    ),
    "item15 simulate quantize 1e-300": Case(
        (SIM, "--rate", "1000", "--quantize", "1e-300", "--T", "0.01"), 2, "below one count per revolution"
    ),
    "item15 plant /dev/zero": Case(
        (S, *LAM, "--plant", "/dev/zero"), 2, "is a character device, not a regular file"
    ),
    "item15 plant a FIFO": Case(
        (S, *LAM, "--plant", "{fifo}"), 2, "is a FIFO (named pipe), not a regular file"
    ),
    "item15 plant a folder": Case((S, *LAM, "--plant", "{folder}"), 2, "is a folder, not a regular file"),
    "item15 design /dev/zero": Case((SIM, "--design", "/dev/zero"), 2, "is a character device"),
    "item15 fit data /dev/zero": Case((FIT, "/dev/zero"), 2, "is a character device"),
    "item15 fit data a FIFO": Case((FIT, "{fifo}"), 2, "is a FIFO"),
    "item15 simulate max-samples 1e9": Case(
        (SIM, "--T", "1e5", "--max-steps", "1e10", "--max-samples", "1e9"),
        2,
        "needs 34 GiB, beyond the recording budget of 4 GiB; lower --max-samples",
    ),
    # issue 18, item 8: a gear ratio <= 0 was accepted (and tradeoff ignored any gear ratio)
    "tradeoff gear ratio -5": Case((T, "--gear-ratio", "-5"), 2, "--gear-ratio: expected a positive number"),
    "tradeoff gear ratio 0": Case((T, "--gear-ratio", "0"), 2, "--gear-ratio: expected a positive number"),
    "synthesize gear ratio -5 without quantize": Case((S, *LAM, "--gear-ratio", "-5"), 2, "--gear-ratio"),
    "verify gear ratio 0": Case((V, *GAINS, "--gear-ratio", "0"), 2, "--gear-ratio"),
}


@pytest.mark.parametrize("name", list(CASES))
def test_cli_case(name, files, capsys):
    case = CASES[name]
    argv = [files[a[1:-1]] if a.startswith("{") and a.endswith("}") else a for a in case.argv]
    try:
        code, out, err = run(capsys, *argv)
    except SystemExit as exc:  # usage errors: argparse
        captured = capsys.readouterr()
        code, out, err = exc.code, captured.out, captured.err
    assert "Traceback" not in err
    assert code == case.code, (code, err)
    if case.needle:  # an error: one line that says what
        assert err.count("\n") == 1 and err.endswith("\n"), err
        assert case.needle in err, err
    else:  # a result (exit 1: a decision on stdout): at most one warning line
        assert err.count("\n") <= 1, err
    if case.check is not None:
        assert case.check(out), out[:2000]


# -- the Python API ------------------------------------------------------------------------------
def _api_cases() -> dict[str, tuple[Callable[[], object], type[Exception], str]]:
    """name -> (call, the FrictobsError subclass it must raise, a phrase of the message)."""
    import frictobs
    from frictobs.analysis.lab import lab_report
    from frictobs.checks.verification import verify
    from frictobs.errors import InputError, NonFiniteError, PlantFileError, ShapeError
    from frictobs.identification import draw_frictions
    from frictobs.interop.control import plant_from_statespace
    from frictobs.model.friction import FrictionModel, StribeckBranch
    from frictobs.model.plant import Plant
    from frictobs.model.problem import Gains, Limits, Problem
    from frictobs.simulation import (
        Integrator,
        Recording,
        Sampling,
        perturbed_frictions,
        simulate,
        simulate_design,
    )
    from frictobs.synthesis.design import Design, load_design
    from frictobs.synthesis.observer import synthesize

    arm = frictobs.rotating_arm()
    A, B_, C, E = arm.A, arm.B, arm.C, arm.E
    tg = {"k": [98.0], "L": [[100.0], [80.0]]}
    return {
        "complex A": (lambda: Plant(A=A + 1j, B=B_, C=C, E=E), InputError, "must be real"),
        "A with nan": (lambda: Plant(A=[[0, 1], [0, np.nan]], B=B_, C=C, E=E), NonFiniteError, "A"),
        "A of strings": (lambda: Plant(A=[["a", "b"], ["c", "d"]], B=B_, C=C, E=E), InputError, "A"),
        "A 1e200": (lambda: Plant(A=[[0, 1], [0, -1e200]], B=B_, C=C, E=E), InputError, "beyond"),
        "B wrong shape": (lambda: Plant(A=A, B=[[1.0, 2.0]], C=C, E=E), ShapeError, "B"),
        "plant name int": (lambda: Plant(A=A, B=B_, C=C, E=E, name=5), InputError, "name"),
        "friction not a model": (lambda: Plant(A=A, B=B_, C=C, E=E, friction="x"), InputError, "friction"),
        "lam True": (lambda: synthesize(arm, lam=True), InputError, "lam must be a real number"),
        "lam string": (lambda: synthesize(arm, lam="-2.5"), InputError, "lam must be a real number"),
        "lam 1e200": (lambda: synthesize(arm, lam=-1e200), InputError, "beyond"),
        "poles string": (lambda: synthesize(arm, lam=-2.572, poles="-1 -2"), InputError, "poles"),
        "poles object": (lambda: synthesize(arm, lam=-2.572, poles=object()), InputError, "poles"),
        "poles 2-D": (lambda: synthesize(arm, lam=-2.572, poles=[[-10, -20]]), InputError, "flat"),
        "decay fraction string": (
            lambda: synthesize(arm, lam=-2.572, decay_fraction="x"),
            InputError,
            "decay_fraction",
        ),
        "max_k string": (lambda: synthesize(arm, lam=-2.572, max_k="10"), InputError, "max_k"),
        "plant not a Plant": (
            lambda: synthesize("arm"),
            InputError,
            "problem must be a frictobs Problem or Plant, received str",
        ),
        "verify lam True": (lambda: verify(arm, **tg, lam=True), InputError, "lam"),
        "verify complex k": (
            lambda: verify(arm, k=[98 + 1j], L=tg["L"], lam=-2.5),
            InputError,
            "must be real",
        ),
        "verify k 1e200": (lambda: verify(arm, k=[1e200], L=tg["L"], lam=-2.5), InputError, "beyond"),
        "Gains N shape": (lambda: Gains(L=tg["L"], k=tg["k"], N=[1.0]), ShapeError, "N"),
        "Problem lam bool": (lambda: Problem(arm, True), InputError, "lam must be a real number"),
        "Limits bool": (lambda: Limits(max_k=True), InputError, "max_k"),
        "Stribeck vs 0": (lambda: StribeckBranch(Fs=0.5, Fc=0.3, vs=0.0), InputError, "vs"),
        "Stribeck delta 0.5": (
            lambda: StribeckBranch(Fs=0.5, Fc=0.3, vs=0.1, delta=0.5),
            InputError,
            "delta",
        ),
        "Stribeck Fs string": (lambda: StribeckBranch(Fs="0.5", Fc=0.3, vs=0.1), InputError, "Fs"),
        "Coulomb Fc nan": (lambda: FrictionModel.coulomb(np.nan), InputError, "Fc"),
        "from_dict list": (lambda: Design.from_dict([1]), InputError, "must be a JSON object"),
        "from_dict empty": (lambda: Design.from_dict({}), InputError, "lacks"),
        "from_dict plant int": (
            lambda: Design.from_dict({"plant": 5, "lambda": -2.5, "L": 1, "k": 1, "P": 1, "beta": 1}),
            PlantFileError,
            "plant",
        ),
        "load_plant binary": (
            lambda: frictobs.load_plant(ROOT / "frictobs" / "__init__.py.nope"),
            PlantFileError,
            "cannot read",
        ),
        "simulate plant string": (lambda: simulate("arm", gains=None), InputError, "plant"),
        "simulate gains missing": (lambda: simulate(arm, gains="x"), InputError, "gains"),
        "simulate T string": (
            lambda: simulate(arm, gains=Gains(**tg, N=[[-8, -0.9]]), T="1"),
            InputError,
            "T",
        ),
        "simulate sampling dict": (
            lambda: simulate(arm, gains=Gains(**tg, N=[[-8, -0.9]]), sampling={"rate": 1}),
            InputError,
            "Sampling",
        ),
        "Sampling rate -1": (lambda: Sampling(rate=-1.0), InputError, "rate"),
        "Integrator dt 0": (lambda: Integrator(dt=0.0), InputError, "dt"),
        "Recording max_samples 0": (lambda: Recording(max_samples=0), InputError, "max_samples"),
        "x0 a 400-digit integer": (
            lambda: simulate(arm, gains=Gains(**tg, N=[[-8, -0.9]]), x0=[10**400, 0], T=0.01),
            InputError,
            "x0 must be",
        ),
        "verify certificate_fraction string": (
            lambda: verify(arm, **tg, lam=-2.572, certificate_fraction="x"),
            InputError,
            "certificate_fraction",
        ),
        "perturbed count 10**400": (
            lambda: perturbed_frictions(arm.friction, 10**400),
            InputError,
            "received more than 1e15",
        ),
        "perturbed seed -1": (lambda: perturbed_frictions(arm.friction, 2, seed=-1), InputError, "seed"),
        "load_design None": (lambda: load_design(None), InputError, "named by a path"),
        "load_plant int": (lambda: frictobs.load_plant(5), PlantFileError, "named by a path"),
        "simulate_design not a design": (lambda: simulate_design({"k": 1}), InputError, "Design"),
        "item15 lab_report quantize below one count": (
            lambda: lab_report(Problem(arm, -2.572), Gains(**tg, N=[[-8, -0.9]]), rate=1000, quantize=0.5),
            InputError,
            "below one count per revolution",
        ),
        "item16 fit negative variance": (
            lambda: draw_frictions(
                _fit_with(lambda d: d["positive"]["covariance"]["matrix"][0].__setitem__(0, -1e-4)), 2
            ),
            InputError,
            "negative variances {'Fs': -0.0001}",
        ),
        "item16 fit covariance not PSD": (
            lambda: draw_frictions(_fit_with(_not_psd), 2),
            InputError,
            "not a covariance (positive semidefinite)",
        ),
        "item16 fit list": (lambda: draw_frictions([1, 2], 2), InputError, "received list"),
        "item16 from_statespace complex A": (
            lambda: plant_from_statespace(_ss(A=A + 0.5j), E=E),
            InputError,
            "A must be real, received complex entries",
        ),
        "item16 from_statespace complex D": (
            lambda: plant_from_statespace(_ss(D=[[1j]]), E=E),
            InputError,
            "D must be real",
        ),
        "item16 controller_system rate 1e-300": (
            lambda: _design().controller_system(1e-300),
            InputError,
            "is not finite in double precision",
        ),
        "item16 step None": (lambda: _controller().step(None), InputError, "received None"),
        "item16 step 1j": (lambda: _controller().step(1j), InputError, "received 1j"),
        "item16 step 10**400": (lambda: _controller().step(10**400), InputError, "1329-bit integer"),
        "item16 step True": (lambda: _controller().step(True), InputError, "received True"),
        "item16 step -1e308": (lambda: _controller().step(-1e308), InputError, "the observer state is left"),
        "item16 design L bool": (
            lambda: _edited_design(L=[[True], [1.0]]),
            InputError,
            "L must be a numeric",
        ),
        "item16 design N bool": (lambda: _edited_design(N=[[True, -1.0]]), InputError, "N must be a numeric"),
        "item16 design P bool": (
            lambda: _edited_design(P=[[True, 0], [0, 1]]),
            InputError,
            "P must be a numeric",
        ),
        "item16 xh0 1e101": (lambda: _controller(xh0=[1e101, 0.0]), InputError, "at most 1e+100"),
    }


def _ss(**changes):
    import control

    from frictobs import rotating_arm

    arm = rotating_arm()
    sys = control.ss(arm.A, arm.B, arm.C, 0)
    for name, value in changes.items():  # python-control's constructor casts to float itself
        setattr(sys, name, np.asarray(value))
    return sys


_DESIGN: list = []


def _design():
    if not _DESIGN:
        from frictobs import rotating_arm
        from frictobs.synthesis.observer import synthesize

        _DESIGN.append(synthesize(rotating_arm(), lam=LAMBDA_PAPER, max_pole_radius=50.0))
    return _DESIGN[0]


def _controller(**kwargs):
    from frictobs.controller.discrete import discrete_controller

    return discrete_controller(_design(), 5000.0, **kwargs)


def _edited_design(**changes):
    from frictobs.synthesis.design import Design

    data = json.loads(_design().to_json())
    data.update(changes)
    return Design.from_dict(data)


def _fit_of(data):
    from frictobs.identification import fit_friction

    return fit_friction(data.velocity, data.torque, source=data.source)


def _fit_with(edit: Callable[[dict], object]) -> dict:
    from frictobs.identification import read_friction_csv

    data = json.loads(json.dumps(_fit_of(read_friction_csv(ARM_CSV)).to_dict(), default=str))
    edit(data)
    return data


def _not_psd(d: dict) -> None:
    # variances 1 and a covariance 2 between Fs and Fc: the eigenvalues of [[1, 2], [2, 1]] are 3, -1
    m = [[1.0 if i == j else 0.0 for j in range(5)] for i in range(5)]
    m[0][1] = m[1][0] = 2.0
    d["negative"]["covariance"]["matrix"] = m


API_CASES = _api_cases()


@pytest.mark.parametrize("name", list(API_CASES))
def test_api_case(name):
    call, error, needle = API_CASES[name]
    with pytest.raises(error) as info:
        call()
    assert needle in str(info.value) and "\n" not in str(info.value).strip()


def test_simulate_design_defaults_to_the_fig4_set_up():
    """The API's default initial state is the CLI's (Fig. 4): x(0) = [-1.57, 0], xh(0) = [-1.5, 0]."""
    from frictobs import rotating_arm
    from frictobs.simulation import simulate_design
    from frictobs.synthesis.observer import synthesize

    design = synthesize(rotating_arm(), lam=LAMBDA_PAPER, max_pole_radius=20.0)
    res = simulate_design(design, T=0.05)
    np.testing.assert_array_equal(res.setup.x0, [-1.57, 0.0])
    np.testing.assert_array_equal(res.setup.xhat0, [-1.5, 0.0])
    assert res.setup.certified is True and not res.metrics.diverged


def test_item15_noise_rms_is_linear_in_sigma_without_overflow():
    """sigma = 1e200 (sigma**2 overflows a double) gives 1e200 times the RMS of sigma = 1, and
    sigma = 1e-3 a thousandth of it: the RMS of a linear system is linear in the noise level."""
    from frictobs import rotating_arm
    from frictobs.analysis.noise import noise_rms
    from frictobs.model.problem import Gains, Problem

    problem, gains = (
        Problem(rotating_arm(), LAMBDA_PAPER),
        Gains(L=[[100.0], [80.0]], k=[98.0], N=[[-8.0, -0.9]]),
    )
    one = noise_rms(problem, gains, rate=5000.0, sigma=1.0)
    big = noise_rms(problem, gains, rate=5000.0, sigma=1e200)
    small = noise_rms(problem, gains, rate=5000.0, sigma=1e-3)
    assert math.isfinite(one.rms) and one.rms > one.feedthrough == 98.0
    assert big.rms == pytest.approx(1e200 * one.rms, rel=1e-15) and big.feedthrough == pytest.approx(
        98e200, rel=1e-15
    )
    assert small.rms == pytest.approx(1e-3 * one.rms, rel=1e-15)


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs /dev/full")
@pytest.mark.parametrize("extra", [(), ("--json",)])
def test_item15_stdout_on_dev_full_is_one_line_exit_2(extra):
    import subprocess
    import sys

    with open("/dev/full", "w") as full:
        proc = subprocess.run(
            [sys.executable, "-m", "frictobs.cli", "friction", "--model", "coulomb", "--Fc", "0.4", *extra],
            stdout=full, stderr=subprocess.PIPE, text=True, timeout=120,
        )  # fmt: skip
    assert proc.returncode == 2, proc.stderr
    assert (
        proc.stderr == "frictobs friction: error: cannot write to standard output: No space left on device\n"
    )


def test_item15_a_closed_stdout_is_one_line_exit_2():
    import subprocess
    import sys

    proc = subprocess.run(
        [sys.executable, "-m", "frictobs.cli", "friction", "--model", "coulomb", "--Fc", "0.4"],
        stdout=None, stderr=subprocess.PIPE, text=True, timeout=120,
        preexec_fn=lambda: os.close(1),
    )  # fmt: skip
    assert proc.returncode == 2
    assert proc.stderr == "frictobs: error: standard output is closed; redirect it to a file or /dev/null\n"


def test_item16_a_step_that_would_overflow_leaves_the_state_and_a_nan_gives_nan():
    """step(-1e308) is refused and the next step equals that of a fresh controller; the
    controller_system's output for a NaN measurement is NaN, as the simulator's kernel's is."""
    from frictobs.controller.compensation import compensation, friction_rows

    ctl, fresh = _controller(), _controller()
    ctl.step(0.01)
    fresh.step(0.01)
    with pytest.raises(Exception, match="left as it was"):
        ctl.step(-1e308)
    assert ctl.step(0.02) == fresh.step(0.02) and np.array_equal(ctl.state, fresh.state)
    d = _design()
    u = d.controller_system().output(0.0, np.zeros(2), np.array([np.nan]))
    assert u.shape == (1,) and math.isnan(u[0])
    assert math.isnan(compensation(friction_rows(d.plant.friction), math.nan, 0.0, 0.0, 1.0))
    rows = friction_rows(d.plant.friction)
    assert compensation(rows, 0.0, 0.3, 0.0, 1.0) == 0.3  # v_hat = 0: clipped N xh (Remark 1)


def test_item16_a_tampered_upper_bound_below_beta_fails_the_recheck(tmp_path):
    from frictobs.errors import CertificateError
    from frictobs.synthesis.design import load_design

    design = _design()
    assert design.upper_bound is not None and design.beta < design.upper_bound.value  # 50: the disk
    assert design.recheck(plant_friction=True).passed
    data = json.loads(design.to_json())
    data["upper_bound"] = {"value": 0.5 * design.beta, "source": "edited"}
    path = tmp_path / "tampered.json"
    path.write_text(json.dumps(data))
    with pytest.raises(CertificateError, match=r"beta below its proven upper bound"):
        load_design(path)
    assert not load_design(path, recheck=False).recheck().passed
