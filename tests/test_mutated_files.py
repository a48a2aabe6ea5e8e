"""Property: a mutated plant TOML, design JSON or friction data CSV file (a value of another
type or size, a key removed, the file truncated, bytes replaced) never gives a traceback, and
the exit code is always one of 0 (still valid), 1 (a design that fails its re-check, or a run
that diverges) or 2 (bad input)."""

from __future__ import annotations

import contextlib
import io
import json
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from frictobs.cli import main

ROOT = Path(__file__).resolve().parents[1]
ARM_TOML = (ROOT / "examples" / "arm.toml").read_bytes()

#: TOML right-hand sides of other types and sizes
TOML_VALUES = st.sampled_from(
    [
        "true", '"0.5"', '"exp"', '"dahl"', "[1, 2]", "[[1.0]]", "[]", "{}", "{ a = 1 }", "nan", "inf",
        "-inf", "1e308", "-1e308", "1e-320", "0", "-1", "0.0", "1", "10", "[[0.0, 1.0], [0.0]]",
        '[["a", "b"]]', "1979-05-27", "[[1e308, 1e308], [1e308, 1e308]]", '""',
    ]
)  # fmt: skip

JSON_VALUES = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-(10**6), 10**6)
    | st.floats(allow_nan=False, allow_infinity=False)
    | st.sampled_from([1e308, -1e308, 5e-324, 0.0])
    | st.text(max_size=5),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=4), inner, max_size=3),
    max_leaves=6,
)


def _exit(argv: list[str]) -> tuple[int, str]:
    """(exit code, stderr) of ``frictobs *argv`` in-process; any other exception propagates."""
    err = io.StringIO()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as exc:  # argparse usage errors
            code = exc.code
    return code, err.getvalue()


def _assert_clean(code: int, err: str) -> None:
    assert code in (0, 1, 2), (code, err)
    assert "Traceback" not in err
    if code == 2:
        assert err.count("\n") == 1, err


@st.composite
def mutated_toml(draw) -> bytes:
    lines = ARM_TOML.split(b"\n")
    kind = draw(st.sampled_from(["value", "drop", "truncate", "bytes"]))
    if kind in ("value", "drop"):
        at = draw(st.sampled_from([i for i, line in enumerate(lines) if b"=" in line]))
        if kind == "drop":
            del lines[at]
        else:
            key = lines[at].split(b"=")[0]
            lines[at] = key + b"= " + draw(TOML_VALUES).encode()
        return b"\n".join(lines)
    if kind == "truncate":
        return ARM_TOML[: draw(st.integers(0, len(ARM_TOML) - 1))]
    data = bytearray(ARM_TOML)
    for _ in range(draw(st.integers(1, 4))):
        at = draw(st.integers(0, len(data) - 1))
        data[at] = draw(st.integers(0, 255))
    return bytes(data)


@pytest.fixture(scope="module")
def design_text() -> str:
    from frictobs import rotating_arm
    from frictobs.synthesis.observer import synthesize

    return synthesize(rotating_arm(), lam=-2.572, max_pole_radius=30.0).to_json()


def _paths(data) -> list[tuple]:
    """Every key path of a JSON value (dict keys and list indices)."""
    out = []
    if isinstance(data, dict):
        items = data.items()
    elif isinstance(data, list):
        items = enumerate(data)
    else:
        return out
    for key, value in items:
        out.append((key,))
        out += [(key, *rest) for rest in _paths(value)]
    return out


@st.composite
def mutated_json(draw, text: str) -> bytes:
    kind = draw(st.sampled_from(["value", "value", "drop", "truncate", "bytes"]))
    if kind in ("value", "drop"):
        data = json.loads(text)
        path = draw(st.sampled_from(_paths(data)))
        parent = data
        for key in path[:-1]:
            parent = parent[key]
        if kind == "drop":
            del parent[path[-1]]
        else:
            parent[path[-1]] = draw(JSON_VALUES)
        return json.dumps(data).encode()
    raw = text.encode()
    if kind == "truncate":
        return raw[: draw(st.integers(0, len(raw) - 1))]
    data = bytearray(raw)
    for _ in range(draw(st.integers(1, 4))):
        data[draw(st.integers(0, len(data) - 1))] = draw(st.integers(0, 255))
    return bytes(data)


_SETTINGS = settings(
    max_examples=100, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow]
)


@_SETTINGS
@given(content=mutated_toml(), command=st.sampled_from(["friction", "verify", "simulate"]))
def test_mutated_plant_files_never_crash(content, command):
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "plant.toml"
        path.write_bytes(content)
        argv = {
            "friction": ["friction", "--plant", str(path), "--json"],
            "verify": ["verify", "--plant", str(path), "--k", "98", "--L", "100", "80", "--lambda", "-2.572"],
            "simulate": ["simulate", "--plant", str(path), "--T", "0.01"],
        }[command]
        _assert_clean(*_exit(argv))


def test_mutated_design_files_never_crash(design_text):
    @_SETTINGS
    @given(content=mutated_json(design_text), uncertified=st.booleans())
    def check(content, uncertified):
        with tempfile.TemporaryDirectory() as folder:
            path = Path(folder) / "design.json"
            path.write_bytes(content)
            flag = ["--uncertified", "--json"] if uncertified else []
            code, err = _exit(["simulate", "--design", str(path), "--T", "0.01", *flag])
            _assert_clean(code, err)
            if code == 1 and not uncertified:  # refused on load, or diverged (said on stdout)
                assert "fails its re-check" in err or err == "", err
            if code == 1 and uncertified:  # nothing is refused for its certificate: it diverged
                assert "fails its re-check" not in err, err

    check()


ARM_CSV = (ROOT / "examples" / "arm_friction.csv").read_bytes()
CSV_CELLS = st.sampled_from(
    [b"nan", b"inf", b"1e308", b"-1e308", b"", b"abc", b"0", b"1e-320", b"5e-324", b"1,2", b'"1"',
     b"\xff", b"1e100", b"-1e-100"]
)  # fmt: skip


@st.composite
def mutated_csv(draw) -> bytes:
    lines = ARM_CSV.split(b"\n")
    kind = draw(st.sampled_from(["cell", "cell", "truncate", "bytes", "duplicate"]))
    if kind == "cell":
        for _ in range(draw(st.integers(1, 3))):
            at = draw(st.integers(1, len(lines) - 2))
            cells = lines[at].split(b",")
            cells[draw(st.integers(0, len(cells) - 1))] = draw(CSV_CELLS)
            lines[at] = b",".join(cells)
        return b"\n".join(lines)
    if kind == "duplicate":  # one speed only: nothing to identify
        return b"\n".join(
            [lines[0]] + [lines[draw(st.integers(1, len(lines) - 2))]] * draw(st.integers(1, 30))
        )
    if kind == "truncate":
        return ARM_CSV[: draw(st.integers(0, len(ARM_CSV) - 1))]
    data = bytearray(ARM_CSV)
    for _ in range(draw(st.integers(1, 4))):
        data[draw(st.integers(0, len(data) - 1))] = draw(st.integers(0, 255))
    return bytes(data)


@settings(max_examples=40, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(content=mutated_csv(), options=st.sampled_from([[], ["--form", "rational"], ["--loss", "huber"]]))
def test_mutated_friction_data_never_crash(content, options):
    """The same for ``frictobs fit`` on mutated constant-velocity data (exit 0 or 2)."""
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "data.csv"
        path.write_bytes(content)
        code, err = _exit(["fit", str(path), *options])
        _assert_clean(code, err)
        assert code in (0, 2)
