"""One home for the sampled controller (issue 17, item 1): frictobs.controller holds the one ZOH,
the one builder of A + B N - L C and the one eq. (11) compensation, and every user (simulator,
export, python-control bridge, sampled check) runs that controller.

The implementation counts read the package source with ``ast`` and ``re`` only; each counter is
first shown to count the shapes it looks for on a snippet written like the code it replaced.
"""

from __future__ import annotations

import ast
import hashlib
import io
import math
import re
import tokenize
from pathlib import Path

import control
import numpy as np
import pytest

import frictobs
from frictobs.errors import InputError
from frictobs.model.friction import FrictionModel
from frictobs.simulation import Sampling, simulate_design

from .sim_designs import arm_design

PACKAGE = Path(frictobs.__file__).resolve().parent
RATE = 5000.0


def _sources() -> dict[str, str]:
    return {str(p.relative_to(PACKAGE.parent)): p.read_text(encoding="utf-8") for p in PACKAGE.rglob("*.py")}


def _calls(fn: ast.AST, name: str) -> bool:
    for node in ast.walk(fn):
        if isinstance(node, ast.Call):
            f = node.func
            if (isinstance(f, ast.Name) and f.id == name) or (
                isinstance(f, ast.Attribute) and f.attr == name
            ):
                return True
    return False


def _fills_an_off_diagonal_block(fn: ast.AST) -> bool:
    """An assignment to ``X[:n, n:]``: the B block of the augmented matrix [[A, B], [0, 0]]."""
    for node in ast.walk(fn):
        targets = node.targets if isinstance(node, ast.Assign) else []
        for t in targets:
            for sub in ast.walk(t):
                if isinstance(sub, ast.Subscript) and isinstance(sub.slice, ast.Tuple):
                    parts = sub.slice.elts
                    slices = len(parts) == 2 and all(isinstance(p, ast.Slice) for p in parts)
                    if (
                        slices
                        and parts[0].lower is None
                        and parts[1].lower is not None
                        and parts[1].upper is None
                    ):
                        return True
    return False


def expm_functions(sources: dict[str, str]) -> dict[tuple[str, str], bool]:
    """{(file, function): whether it is a ZOH via the augmented matrix} for every function that
    calls ``expm``."""
    out = {}
    for path, text in sources.items():
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef) and _calls(node, "expm"):
                inner = [n for n in ast.walk(node) if n is not node and isinstance(n, ast.FunctionDef)]
                if not any(_calls(n, "expm") for n in inner):
                    out[(path, node.name)] = _fills_an_off_diagonal_block(node)
    return out


#: ``X.B @ [gains.]N - [gains.]L @``: the observer matrix A + B N - L C written out.
OBSERVER = re.compile(r"\bB\s*@\s*(?:\w+\s*\.\s*)*N\s*-\s*(?:\w+\s*\.\s*)*L\s*@")
#: The linear control clipped to the static levels: eq. (11) at v_hat = 0 (Remark 1).
REMARK_1 = re.compile(r"(?:min\s*\(\s*max\s*\(|np\s*\.\s*clip\s*\()\s*(?:ulin|u_lin|ulc)\b")


def compensation_defs(sources: dict[str, str]) -> list[tuple[str, str]]:
    return [
        (path, node.name)
        for path, text in sources.items()
        for node in ast.walk(ast.parse(text))
        if isinstance(node, ast.FunctionDef) and node.name == "compensation"
    ]


def _code(text: str) -> str:
    """``text`` without its strings and comments (docstrings, messages and the C header's text
    describe the formulas; only Python code computes them)."""
    toks = tokenize.generate_tokens(io.StringIO(text).readline)
    return " ".join(t.string for t in toks if t.type not in (tokenize.STRING, tokenize.COMMENT))


def _count(pattern: re.Pattern, sources: dict[str, str]) -> dict[str, int]:
    out = {path: len(pattern.findall(_code(text))) for path, text in sources.items()}
    return {k: v for k, v in out.items() if v}


def test_item1_the_counters_count_the_shapes_they_look_for():
    """The shapes of the code before the redesign: two ZOHs (one a copy), the observer matrix
    written in two ways, two compensations (scalar and vectorised)."""
    before = {
        "a.py": (
            "def zoh(A, B, Ts):\n    aug = np.zeros((3, 3))\n    aug[:n, :n], aug[:n, n:] = A * Ts, B * Ts\n"
            "    return expm(aug)\n"
            "def loop(p, N, L):\n    return zoh(p.A + p.B @ N - L @ p.C, L, 1.0)\n"
        ),
        "b.py": (
            "def _zoh(A, B, h, explicit):\n    aug[:n, :n] = A * h\n    aug[:n, n:] = B * h\n"
            "    return expm(aug)\n"
            "def stuck(A, h):\n    return expm(A * h)\n"
            "Ao = model.A + model.B @ gains.N - gains.L @ model.C\n"
            "def compensation(fc, vh, ulin, deadzone, gain):\n    w = min(max(ulin, -fc[1, 0]), fc[0, 0])\n"
        ),
        "c.py": "class F:\n    def compensation(self, v_hat, u_lin):\n        z = np.clip(u_lin, -1, 1)\n",
        "d.py": '"""min(max(ulin, -Fs-), Fs+) and A + B @ N - L @ C, described"""  # min(max(ulin\n',
    }
    assert expm_functions(before) == {("a.py", "zoh"): True, ("b.py", "_zoh"): True, ("b.py", "stuck"): False}
    assert _count(OBSERVER, before) == {"a.py": 1, "b.py": 1}
    assert compensation_defs(before) == [("b.py", "compensation"), ("c.py", "compensation")]
    assert _count(REMARK_1, before) == {"b.py": 1, "c.py": 1}


def test_item1_one_zoh_one_observer_builder_one_compensation():
    sources = _sources()
    zohs = expm_functions(sources)
    assert zohs == {
        ("frictobs/controller/zoh.py", "zoh"): True,
        ("frictobs/controller/zoh.py", "transition"): False,
    }
    assert sum(zohs.values()) == 1  # one ZOH via the exponential of the augmented matrix
    assert _count(OBSERVER, sources) == {"frictobs/controller/observer.py": 1}
    assert compensation_defs(sources) == [("frictobs/controller/compensation.py", "compensation")]
    assert _count(REMARK_1, sources) == {"frictobs/controller/compensation.py": 1}
    assert not hasattr(FrictionModel, "compensation")


@pytest.fixture(scope="module")
def design(arm):
    return arm_design(arm, 98.0, (100.0, 80.0))


@pytest.fixture(scope="module")
def lab_run(design):
    """The simulator's 5 kHz run with the 2e4-count encoder over 1 s (5001 samples)."""
    return simulate_design(design, sampling=Sampling(rate=RATE, quantize=20000, scheme="zoh"), T=1.0)


def test_item1_controller_system_applies_the_simulators_torque_bit_for_bit(design, lab_run):
    """Fed the simulator's measurements, python-control's run of ``controller_system(rate)``
    returns the torques the simulator applied, to the last bit, as DiscreteController does."""
    from frictobs.controller.discrete import discrete_controller

    r = lab_run
    ys = r.y_meas[:, 0]
    T = np.arange(len(ys)) / RATE
    resp = control.input_output_response(design.controller_system(RATE, scheme="zoh"), T, U=ys, X0=r.xhat[0])
    assert np.array_equal(resp.outputs, r.u), float(np.max(np.abs(resp.outputs - r.u)))
    assert np.array_equal(discrete_controller(design, RATE, xh0=r.xhat[0], scheme="zoh").run(ys), r.u)
    z = r.v_hat
    assert np.sum(z > 0) > 100 and np.sum(z < 0) > 100  # both branches of eq. (11)


def test_item1_a_nan_measurement_gives_the_kernels_nan_torque(design, lab_run):
    """A NaN measurement: the kernel's compensation (compiled and plain) gives NaN, and so do the
    sampled and the continuous ``controller_system`` (before, the bridge's own compensation
    returned the clipped N xh, a finite torque); DiscreteController.step refuses it."""
    from frictobs.controller.compensation import friction_rows
    from frictobs.controller.discrete import discrete_controller
    from frictobs.simulation._kernel import kernels

    r = lab_run
    rows = friction_rows(design.plant.friction)
    N = design.N.ravel()
    for backend in ("numba", "python"):
        comp = kernels(backend).compensation
        for xh in r.xhat[[0, 100, 2000]]:
            ulin = float(N @ xh)
            assert math.isnan(ulin + comp(rows, math.nan, ulin, 0.0, 1.0)), backend
    k = 300
    ys = r.y_meas[:, 0].copy()
    ys[k] = np.nan
    T = np.arange(len(ys)) / RATE
    resp = control.input_output_response(design.controller_system(RATE, scheme="zoh"), T, U=ys, X0=r.xhat[0])
    u = resp.outputs
    assert np.array_equal(u[:k], r.u[:k]) and np.isnan(u[k:]).all()  # the observer state turns NaN too
    cont = design.controller_system()
    for xh in r.xhat[[0, 100, 2000]]:
        assert np.isnan(cont.output(0.0, xh, np.array([np.nan]))).all()
    ctl = discrete_controller(design, RATE, xh0=r.xhat[0], scheme="zoh")
    with pytest.raises(InputError, match="finite measurements"):
        ctl.step(math.nan)


def test_item1_compiled_and_plain_compensation_agree_with_the_bridges_output(design, lab_run):
    """The continuous and the sampled bridge evaluate the same output function; on the run's
    observer states and measurements it equals N xh + c F(z) of the compiled kernel's own
    compensation, bit for bit."""
    from frictobs.controller.compensation import friction_rows
    from frictobs.simulation._kernel import kernels

    r = lab_run
    rows = friction_rows(design.plant.friction)
    comp = kernels("numba").compensation
    p = design.plant
    cont, samp = design.controller_system(), design.controller_system(RATE, scheme="zoh")
    N, E, C, kv = design.N.ravel(), p.E.ravel(), p.C.ravel(), float(design.k[0])
    for i in range(0, len(r.t), 97):
        xh, y = r.xhat[i], r.y_meas[i, 0]
        ulin = N[0] * xh[0] + N[1] * xh[1]
        vh = E[0] * xh[0] + E[1] * xh[1] + kv * (y - (C[0] * xh[0] + C[1] * xh[1]))
        want = ulin + comp(rows, vh, ulin, 0.0, 1.0)
        assert cont.output(0.0, xh, np.array([y]))[0] == want == samp.output(0.0, xh, np.array([y]))[0]


def test_the_compiled_kernels_cache_is_keyed_on_the_helpers_source():
    """numba's cache checks only the kernel's own file; the stamp carries the SHA-256 of the
    controller's compensation, implicit-step and saturation modules as well, so an edit there recompiles."""
    from frictobs.simulation._kernel import HAVE_NUMBA, kernels

    if not HAVE_NUMBA:
        pytest.skip("numba is not installed")
    h = hashlib.sha256()
    for name in ("compensation.py", "implicit.py", "saturation.py"):
        h.update((PACKAGE / "controller" / name).read_bytes())
    digest = h.hexdigest()
    kern = kernels("numba")
    for dispatcher in (kern.run_chunk, kern.batch_chunk, kern.compensation, kern.implicit_step):
        stamp = dispatcher._cache._cache_file._source_stamp
        assert stamp[1] == digest, dispatcher
