"""Shared reference experiment of the identification tests (section V.A, Table I).

40 constant velocities per sign on a log-spaced grid in +/-[0.005, 2] rad/s, Gaussian torque
noise of 0.005 N m, Table I as the truth. Tolerances (absolute, both branches), about 4
Monte-Carlo standard deviations of the estimators at this noise level:

    Fs, Fc: 0.012 N m   vs: 0.02 rad/s   Fv: 0.015 N m s/rad   lambda: 0.5 N m s/rad

The rational form (eq. 4) spreads Fc and vs about twice as much; its tolerances are doubled.
"""

from __future__ import annotations

import os
import resource
import signal
import subprocess
import sys
from pathlib import Path

from frictobs.model.friction import FrictionModel, StribeckBranch

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "arm_friction.csv"
TOL = {"Fs": 0.012, "Fc": 0.012, "vs": 0.02, "Fv": 0.015, "lambda": 0.5}
TOL_RATIONAL = {k: 2 * v for k, v in TOL.items()}
SIDES = ("positive", "negative")


def true_value(model: FrictionModel, side: str, p: str) -> float:
    """The value of parameter ``p`` (or "lambda") of the true model on ``side``."""
    b = getattr(model, side)
    return b.sector_constant() if p == "lambda" else getattr(b, p)


def estimate(fit, side: str, p: str) -> tuple[float, float]:
    """(estimate, standard error) of ``p`` (or "lambda") on ``side``."""
    b = getattr(fit, side)
    if p == "lambda":
        return b.sector_constant, b.sector_constant_se
    return b.value(p), b.stderr[p]


def worst_error(fit, model: FrictionModel, tol: dict[str, float]) -> float:
    """Largest |estimate - truth| / tolerance over all parameters of both branches."""
    return max(abs(estimate(fit, s, p)[0] - true_value(model, s, p)) / tol[p] for s in SIDES for p in tol)


def with_form(model: FrictionModel, form: str, delta: float | None = None) -> FrictionModel:
    def conv(b: StribeckBranch) -> StribeckBranch:
        d = b.delta if delta is None else delta
        return StribeckBranch(Fs=b.Fs, Fc=b.Fc, vs=b.vs, delta=d, Fv=b.Fv, form=form)

    return FrictionModel(conv(model.positive), conv(model.negative))


#: The environment of a child under a file-size limit: no bytecode written. CPython renames a
#: .pyc into place without checking that the whole file was written, so a child that imports a
#: module under RLIMIT_FSIZE would leave a truncated .pyc ("marshal data too short") that breaks
#: every later import of that module.
LIMITED_ENV = {**os.environ, "PYTHONDONTWRITEBYTECODE": "1"}


def frictobs_subprocess(*argv: str, fsize: int | None = None) -> subprocess.CompletedProcess:
    """``python -m frictobs.cli *argv`` in a subprocess, optionally under a file-size limit.

    With ``fsize`` the child ignores SIGXFSZ and has RLIMIT_FSIZE = fsize bytes, so that a
    write beyond the limit fails with EFBIG (an OSError) instead of killing the process; it
    writes no bytecode then (:data:`LIMITED_ENV`).
    """

    def limit() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (fsize, fsize))

    return subprocess.run(
        [sys.executable, "-m", "frictobs.cli", *argv],
        capture_output=True,
        text=True,
        preexec_fn=None if fsize is None else limit,
        env=None if fsize is None else LIMITED_ENV,
        check=False,
    )
