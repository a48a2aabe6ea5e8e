"""Designs (frictobs.synthesis.design): JSON round trip, re-check on load, tampered files refused."""

from __future__ import annotations

import json

import numpy as np
import pytest

from frictobs.errors import CertificateError, InputError
from frictobs.model.paper import PAPER_LAMBDA
from frictobs.model.problem import Binding
from frictobs.synthesis.design import Design, load_design
from frictobs.synthesis.observer import synthesize

from .independent import independent_check


@pytest.fixture(scope="module")
def design(arm):
    return synthesize(arm, lam=PAPER_LAMBDA, max_pole_radius=50.0, decay_fraction=0.9)


def _write(tmp_path, data, name="d.json"):
    path = tmp_path / name
    path.write_text(json.dumps(data))
    return path


def test_round_trip_is_exact_and_rechecks(design, tmp_path):
    data = json.loads(design.to_json())
    back = load_design(_write(tmp_path, data))
    np.testing.assert_array_equal(back.certificate.P, design.certificate.P)
    np.testing.assert_array_equal(back.L, design.L)
    assert back.binding is design.binding and back.beta == design.beta
    assert back.upper_bound == design.upper_bound
    assert back.stats == design.stats
    assert back.recheck().passed
    p = back.plant
    assert (
        independent_check(p.A, p.B, p.C, p.E, back.lam, back.L, back.k, back.certificate.P, back.beta) == []
    )


def test_json_uses_the_api_shapes(design):
    data = json.loads(design.to_json())
    assert np.shape(data["L"]) == (2, 1) and np.shape(data["k"]) == (1,) and np.shape(data["N"]) == (1, 2)


def _edited(design, **changes):
    data = json.loads(design.to_json())
    for key, value in changes.items():
        if callable(value):
            data[key] = value(data[key])
        else:
            data[key] = value
    return data


@pytest.mark.parametrize(
    ("change", "failing"),
    [
        ({"k": lambda k: [0.9 * k[0]]}, "B'P = H"),
        ({"beta": lambda b: 5 * b}, "PM + M'P"),
        ({"P": [[1.0, 0.0], [0.0, 1.0]]}, "B'P = H"),
        ({"lambda": lambda lam: lam - 20.0}, "PM + M'P"),
        ({"N": [[8.0, 0.9]]}, "Hurwitz"),
    ],
    ids=["k lowered", "beta x5", "P = I", "lambda edited", "unstable N"],
)
def test_tampered_design_files_are_refused(design, tmp_path, change, failing):
    path = _write(tmp_path, _edited(design, **change))
    with pytest.raises(CertificateError, match="fails its re-check") as info:
        load_design(path)
    assert failing in str(info.value)
    assert not load_design(path, recheck=False).recheck().passed


@pytest.mark.parametrize("source", ["friction model", "given"])
def test_edited_friction_is_caught(design, tmp_path, source):
    """The friction edited to a steeper Stribeck drop (vs+ = 0.0027 rad/s): the certificate,
    for lambda = -2.572, no longer covers the plant's friction, whether lambda was the model's
    or given. The edited branch's lambda is the closed form of eq. (6) for delta = 1, the
    slope of Fc + (Fs - Fc) exp(-v/vs) + Fv v at v = 0+, from Table I's Fs and Fc."""
    data = json.loads(design.to_json())
    data["lambda_source"] = source
    data["plant"]["friction"]["positive"]["vs"] = 0.0027
    fs, fc, fv = 0.57, 0.39, data["plant"]["friction"]["positive"]["Fv"]
    expected = -(fs - fc) / 0.0027 + fv
    path = _write(tmp_path, data)
    with pytest.raises(CertificateError, match="friction model's lambda covered") as info:
        load_design(path)
    assert f"= {expected:.4g} (needs >= {PAPER_LAMBDA:.6g})" in str(info.value)
    unchecked = load_design(path, recheck=False)
    assert unchecked.recheck(plant_friction=True).passed is False
    assert unchecked.verify().theorem1  # the gains still satisfy Theorem 1 for lambda = -2.572


def test_a_given_lambda_above_the_model_is_refused_on_load(arm, tmp_path):
    """`synthesize --lambda` above the model's sector constant -2.568 certifies another friction:
    the file carries the arm's, which the certificate does not cover."""
    above = synthesize(arm, lam=-1.0, max_pole_radius=50.0)
    assert above.recheck().passed and above.covers_friction is False
    path = _write(tmp_path, json.loads(above.to_json()))
    with pytest.raises(CertificateError, match="needs >= -1"):
        load_design(path)


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"limits": "x"}, "limits must be an object"),
        ({"info": [1], "stats": None}, None),
        ({"stats": [1]}, "stats must be an object"),
        ({"beta_sup": "abc"}, None),
        ({"upper_bound": {"value": "abc"}}, "upper_bound.value must be a real number"),
        ({"binding": "sideways"}, "binding must be one of"),
        ({"L": [[1.0, 2.0]]}, "L must have shape"),
        ({"lambda": True}, "lambda must be a real number"),
    ],
)
def test_bad_fields_are_input_errors(design, change, match):
    data = _edited(design, **change)
    if match is None:  # informative fields only: ignored, the design still reads
        assert Design.from_dict(data).recheck().passed
        return
    with pytest.raises(InputError, match=match):
        Design.from_dict(data)


def test_undecodable_or_malformed_files(tmp_path):
    bad = tmp_path / "bin.json"
    bad.write_bytes(b"\xff\xfe{")
    with pytest.raises(InputError, match="not UTF-8"):
        load_design(bad)
    bad.write_text("{not json")
    with pytest.raises(InputError, match="not valid JSON"):
        load_design(bad)
    with pytest.raises(InputError, match="cannot read"):
        load_design(tmp_path / "missing.json")


def test_binding_values_are_actionable():
    for b in Binding:
        assert len(b.advice) > 20
