"""Issue 18, item 18: the store of compiled LMIs (frictobs.synthesis.store).

The stored affine map must reproduce cvxpy's own conic data (``get_problem_data``, the
reference: it shares no code with the map but the probes it was built from) at random
parameter points; designs through the store must equal those of cvxpy's DPP path; a damaged or
foreign store file is never trusted and never a crash; an unusable cache folder means no disk
store; and with the store in place the main command does not import cvxpy at all.
"""

from __future__ import annotations

import json
import subprocess
import sys
import warnings

import numpy as np
import pytest

from frictobs.synthesis import store
from frictobs.synthesis.kyp import fixed_gain_certificate, fixed_gain_lmi
from frictobs.synthesis.lmi import Structure, conditioning_lmi, margin_lmi
from frictobs.synthesis.observer import synthesize
from frictobs.synthesis.solve import compiled_lmi

STRUCTURES = [Structure(2, 1, True, True), Structure(3, 1, False, True), Structure(3, 1, True, False),
              Structure(4, 2, True, True)]  # fmt: skip


@pytest.fixture
def cache_dir(tmp_path, monkeypatch):
    folder = tmp_path / "cache"
    monkeypatch.setenv("FRICTOBS_CACHE_DIR", str(folder))
    return folder


def _random_values(params: dict, rng: np.random.Generator) -> dict:
    out = {}
    for name, par in params.items():
        if not par.shape:
            out[name] = float(rng.uniform(0.1, 3.0))
        elif par.attributes.get("symmetric"):
            X = rng.standard_normal(par.shape)
            out[name] = X + X.T
        else:
            out[name] = rng.standard_normal(par.shape)
    return out


def _cvxpy_data(problem, params: dict, values: dict):
    for name, value in values.items():
        params[name].value = value
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        data, _, _ = problem.get_problem_data("CLARABEL", solver_opts={})
    return data["A"].toarray(), np.asarray(data["b"]), np.asarray(data["c"])


def _dense(A) -> np.ndarray:
    out = np.zeros(A.shape)
    for j in range(A.shape[1]):
        rows = A.indices[A.indptr[j] : A.indptr[j + 1]]
        out[rows, j] = A.data[A.indptr[j] : A.indptr[j + 1]]
    return out


@pytest.mark.parametrize("structure", STRUCTURES, ids=str)
@pytest.mark.parametrize("kind", ["margin", "conditioning"])
def test_item18_stored_map_reproduces_cvxpy_problem_data(cache_dir, kind, structure):
    """At 5 seeded random parameter points (not the validation point) the map's A, b, c equal
    cvxpy's get_problem_data of a freshly posed problem to 1e-12 relative."""
    lmi = compiled_lmi(kind, structure)
    assert lmi is not None
    fresh = (margin_lmi if kind == "margin" else conditioning_lmi)(structure)
    params = {**fresh.params, "beta": fresh.beta}
    rng = np.random.default_rng(hash((kind, structure.n, structure.m, structure.disk)) % 2**32)
    for _ in range(5):
        values = _random_values(params, rng)
        A_ref, b_ref, c_ref = _cvxpy_data(fresh.problem, params, values)
        A, b, c = lmi.data(values)
        scale = max(1.0, float(np.max(np.abs(A_ref))))
        assert np.max(np.abs(_dense(A) - A_ref)) <= 1e-12 * scale
        assert np.max(np.abs(b - b_ref)) <= 1e-12 * max(1.0, float(np.max(np.abs(b_ref))))
        assert np.array_equal(c, c_ref)


@pytest.mark.parametrize("n", [2, 4])
def test_item18_stored_fixed_gain_map_reproduces_cvxpy_problem_data(cache_dir, n):
    from frictobs.synthesis.kyp import _compiled

    lmi = _compiled(n)
    assert lmi is not None
    fresh = fixed_gain_lmi(n)
    rng = np.random.default_rng(n)
    for _ in range(5):
        values = _random_values(fresh.params, rng)
        A_ref, b_ref, c_ref = _cvxpy_data(fresh.problem, fresh.params, values)
        A, b, c = lmi.data(values)
        assert np.max(np.abs(_dense(A) - A_ref)) <= 1e-12 * max(1.0, float(np.max(np.abs(A_ref))))
        assert np.allclose(b, b_ref, rtol=0, atol=1e-12) and np.array_equal(c, c_ref)


@pytest.mark.parametrize("case", ["arm", (3, 2), (4, 2), (5, 3)], ids=str)
def test_item18_store_path_designs_equal_the_cvxpy_paths(cache_dir, arm, case):
    """The same problem through the store ("direct") and through cvxpy's DPP solve ("dpp"), on
    the arm and seeded random plants (frictobs.bench.random_plant, default limits): beta and the
    gains' exact rate agree within the search's tolerance (rtol = 1e-3: the solvers' last digits
    steer the search to other points of that bracket), both designs re-checked; on the arm,
    where the disk makes the optimum unique, the same gains to 1e-4."""
    from frictobs.bench import random_plant

    if case == "arm":
        plant, lam = arm, -2.572
    else:
        pr = random_plant(*case)
        plant, lam = pr.plant, pr.lam
    mine = synthesize(plant, lam=lam, path="direct")
    ref = synthesize(plant, lam=lam, path="dpp")
    assert mine.recheck().passed and ref.recheck().passed
    assert mine.stats.path == "direct" and ref.stats.path == "dpp"
    assert abs(mine.beta - ref.beta) <= 1e-3 * ref.beta
    assert abs(mine.stats.exact_rate - ref.stats.exact_rate) <= 1e-3 * ref.stats.exact_rate
    if case == "arm":  # a unique optimum (the disk binds): the same gains too
        assert np.allclose(mine.k, ref.k, rtol=1e-4)
        assert np.allclose(mine.L, ref.L, rtol=1e-4)


@pytest.mark.parametrize("case", [(3, 2), (4, 2), (5, 3), (4, 1, 2)], ids=str)
@pytest.mark.parametrize("kind", ["margin", "conditioning"])
def test_item18_store_solves_equal_cvxpy_solves(cache_dir, kind, case):
    """One LMI solve of the same data and beta through the store and through cvxpy (DPP): the
    same status, the same objective to 1e-6 and the variables to solver accuracy (n up to 5,
    m = 2 included)."""
    from frictobs.bench import random_plant
    from frictobs.model.problem import Limits
    from frictobs.synthesis.lmi import initial_coordinates
    from frictobs.synthesis.solve import LMISolver

    n, seed, m = (*case, 1)[:3]
    pr = random_plant(n, seed, m=m).with_limits(Limits(100.0, 1000.0))
    coords = initial_coordinates(pr)
    mine = LMISolver(kind, coords.structure, path="direct")
    ref = LMISolver(kind, coords.structure, path="dpp")
    assert mine.compiled is not None and ref.compiled is None
    for beta in (0.05, 0.5):
        a, b = mine.solve(coords, beta), ref.solve(coords, beta)
        assert (a is None) == (b is None) and mine.last_status == ref.last_status
        if a is None:
            continue
        tol = 1e-6 if a.status == "optimal" else 1e-4  # "optimal_inaccurate": to Clarabel's reduced accuracy
        assert abs(a.objective - b.objective) <= tol * max(1.0, abs(b.objective))
        # the objective is unique (the optimal P is not): the store's point satisfies, in numpy,
        # the constraints it was read from
        assert np.allclose(a.P, a.P.T)
        Bt, Es, Cs = coords.Bs.T, coords.Es, coords.Cs
        assert np.allclose(Bt @ a.P - a.t * Es + a.kappa[None, :] @ Cs, 0.0, atol=1e-7)
        PM = a.P @ coords.As - a.Y @ Cs
        decay = PM + PM.T + 2 * beta / coords.w0 * a.P
        if kind == "margin":
            assert abs(np.trace(a.P) + a.t - 1.0) <= 1e-7
            assert np.linalg.eigvalsh(a.P)[0] >= a.objective - 1e-7
            assert np.linalg.eigvalsh(decay)[-1] <= -a.objective + 1e-7


def test_item18_fixed_gain_certificate_through_the_store_equals_the_rebuilt_one(cache_dir, arm):
    from frictobs.model.problem import Problem

    d = synthesize(arm, lam=-2.572, max_pole_radius=20.0)
    problem = Problem(arm, -2.572)
    mine = fixed_gain_certificate(problem, d.gains, 0.9 * d.beta, path="direct")
    ref = fixed_gain_certificate(problem, d.gains, 0.9 * d.beta, path="rebuild")
    assert mine is not None and ref is not None
    assert np.allclose(mine.P, ref.P, rtol=1e-5)
    assert mine.alpha == pytest.approx(ref.alpha, rel=1e-5)


def _entry(folder, kind="margin"):
    jsons = sorted(folder.glob(f"{kind}-*.json"))
    assert len(jsons) == 1, list(folder.iterdir())
    return jsons[0], jsons[0].with_suffix(".npz")


@pytest.mark.parametrize("damage", ["truncated npz", "garbage npz", "foreign version", "bad json", "shape"])
def test_item18_damaged_store_file_is_ignored_and_rebuilt(cache_dir, damage, monkeypatch):
    s = Structure(2, 1, True, True)
    first = compiled_lmi("margin", s)
    meta, npz = _entry(cache_dir)
    good = npz.read_bytes()
    if damage == "truncated npz":
        npz.write_bytes(good[: len(good) // 2])
    elif damage == "garbage npz":
        npz.write_bytes(b"\x00" * len(good))
    elif damage == "foreign version":
        data = json.loads(meta.read_text())
        data["format"] = store.FORMAT + 1
        meta.write_text(json.dumps(data))
    elif damage == "bad json":
        meta.write_text("{not json")
    else:  # a consistent-looking file whose arrays do not fit the layout: hash updated too
        import hashlib
        import io

        with np.load(npz) as z:
            arrays = {k: z[k] for k in z.files}
        arrays["b_map"] = arrays["b_map"][:-1]
        buffer = io.BytesIO()
        np.savez(buffer, **arrays)
        npz.write_bytes(buffer.getvalue())
        data = json.loads(meta.read_text())
        data["npz_sha256"] = hashlib.sha256(buffer.getvalue()).hexdigest()
        meta.write_text(json.dumps(data))
    monkeypatch.setattr(store, "_MEMORY", {})  # a new process
    again = compiled_lmi("margin", s)
    assert again is not None
    assert np.array_equal(again.A_map, first.A_map) and np.array_equal(again.b_map, first.b_map)
    assert npz.read_bytes() == good  # rebuilt and written again
    monkeypatch.setattr(store, "_MEMORY", {})
    third = store._read(cache_dir, npz.stem, json.loads(meta.read_text())["key"])
    assert third is not None and np.array_equal(third.z_map, first.z_map)


def test_item18_unusable_cache_folder_means_no_store_and_no_error(tmp_path, monkeypatch, arm):
    blocker = tmp_path / "a file"
    blocker.write_text("not a folder")
    monkeypatch.setenv("FRICTOBS_CACHE_DIR", str(blocker / "cache"))
    monkeypatch.setattr(store, "_MEMORY", {})
    d = synthesize(arm, lam=-2.572, max_pole_radius=20.0)
    assert d.recheck().passed and 0.99 * 20.0 <= d.beta < 20.0
    assert blocker.read_text() == "not a folder"


def test_item18_main_command_with_the_store_does_not_import_cvxpy(cache_dir):
    """The first run builds the store (cvxpy compiles); the second finds it and never imports
    cvxpy, and prints the same design."""
    code = (
        "import sys, runpy; sys.argv = ['frictobs', 'synthesize', '--lambda', '-2.572'];\n"
        "try:\n    runpy.run_module('frictobs.cli', run_name='__main__')\n"
        "except SystemExit as e:\n    assert not e.code, e.code\n"
        "print('CVXPY' if 'cvxpy' in sys.modules else 'NO-CVXPY')"
    )
    env = {**__import__("os").environ, "FRICTOBS_CACHE_DIR": str(cache_dir)}
    runs = [
        subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
        for _ in range(2)
    ]
    for r in runs:
        assert r.returncode == 0, r.stderr[-2000:]
    first, second = (r.stdout.strip().splitlines() for r in runs)
    assert first[-1].startswith("CVXPY")
    assert second[-1].strip() == "NO-CVXPY"
    strip = [line for line in first[:-1] if not line.lstrip().startswith("solver")]
    assert strip == [line for line in second[:-1] if not line.lstrip().startswith("solver")]
    assert any(p.suffix == ".npz" for p in cache_dir.iterdir())
