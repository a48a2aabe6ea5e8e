"""Export of the p-element controller: its JSON file (numbers and what the certificate covers),
the loader that rebuilds it, and the writer.

:func:`multi_export_dict` is the JSON object of ``frictobs export --plant FILE --json OUT``: the
numbers of :meth:`MultiDiscreteController.to_dict
<frictobs.controller.multi.MultiDiscreteController.to_dict>`, the plant (A, B, C, E, lambdas,
frictions) and L they were computed from, the units, and a ``certificate`` block:

* beta, alpha, the diagonal multiplier Theta, P and lambdas of the design, and the verdict of
  its numpy re-check (:meth:`MultiDesign.recheck <frictobs.synthesis.multi.MultiDesign.recheck>`);
  what Theorem 1 covers (the continuous-time observer error, eq. 15 with the diagonal
  multiplier, for frictions whose slopes stay above lambda_i);
* the inclusion condition at Ts (proven, from the controller's own W: ``Wo_ii > 0``,
  ``1 + Wo_ii lambda_i > 0``, ``kappa < 1``: the observer's friction force is unique and the
  Gauss-Seidel sweeps converge to it, :mod:`frictobs.controller.multi`);
* the per-sample contraction ``V(e+) <= V(e) / (1 + 2 beta Ts)`` (``V = e'Pe``) of the observer
  error against a plant stepped by the same backward Euler with exact measurements (the
  argument of :mod:`frictobs.simulation.multi`, which needs only ``B'P = Theta H`` and the decay
  LMI that the re-check establishes); against the continuous plant, and with an encoder, it is
  not proven;
* what is not covered (the continuous plant between the samples, quantisation, a torque limit's
  effect on the plant, an uncompensated controller, a friction model below its lambda_i);
* optionally the sampled verdict of :func:`~frictobs.analysis.sampled_multi.sampled_check_multi`
  at the rate (three simulated runs with the encoders and the limits: simulated, not proven).

:func:`load_multi_controller` rebuilds the controller bit for bit (JSON floats are written with
round-trip precision) and refuses a file that is not consistent: the step's matrices, kappa
and the stuck rate theta are re-derived from the plant, L, K and the rate in the file and must
agree (to 1e-9 relative; the same numbers on one machine), and the certificate (P, Theta) must
pass its numpy re-check again, with Theorem 2 for N (N, xh0, the limits and the compensation
switch are free choices: they are checked, not re-derived). The ``actuated`` mask (one boolean
per element) must equal the plant's, and N's rows of unactuated elements must be zero.
:func:`write_multi_controller` writes the file atomically (:mod:`frictobs.io.atomic`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from frictobs.errors import InputError

__all__ = [
    "MULTI_FORMAT",
    "load_multi_controller",
    "multi_certificate_summary",
    "multi_controller_json",
    "multi_export_dict",
    "multi_summary_lines",
    "write_multi_controller",
]

#: The ``format`` field of an exported p-element controller file.
MULTI_FORMAT = "frictobs multi-element controller 1"

#: Relative agreement the loader asks of a stored matrix and its re-derivation.
_RTOL = 1e-9

_EQUATIONS = {
    "r": "r = Go xh + GBo u_prev + GLo y, Go = (I - Ts (A - L C))^-1, GBo = Ts Go B, GLo = Ts Go L",
    "z": "a = H r + K y (H = E - K C); z = a - Wo fh, fh_i in F_i(z_i), Wo = H GBo: nonlinear Gauss-Seidel "
    "from the last fh, element i's scalar inclusion solved exactly (stick: z_i = 0), until "
    "kappa / (1 - kappa) times the largest change is below 8 eps max |fh_i|, at most 200 sweeps",
    "xh": "xh <- r - GBo fh",
    "w": "w_i = fh_i when z_i != 0; when z_i = 0, w_i = clip(w_i + theta (fh_i - w_i), -Fs-_i, Fs+_i)",
    "u": "u_i = sat_i(N_i xh + w_i) (held over the next period; it is u_prev of the next sample)",
}


def _units(plant: Any) -> dict[str, Any]:
    """The ``units`` of an export's numbers in the plant's units (u and max_torque per element, y
    per output, z per element, lambda per element; :mod:`frictobs.model.multi_units`)."""
    from frictobs.model.multi_units import MIXED_POSITION, output_units

    el = plant.element_units

    def one(values: list[str]) -> Any:
        return values[0] if len(set(values)) == 1 else values

    return {
        "rate": "Hz", "Ts": "s", "u": one([u.force for u in el]),
        "y": one([MIXED_POSITION if u is None else u.position for u in output_units(plant)]),
        "z": one([u.velocity for u in el]), "lambda": one([u.viscous for u in el]), "beta": "1/s",
        "max_torque": one([u.force for u in el]),
    }  # fmt: skip


def _one(unit: Any) -> str:
    """A unit of the ``units`` block as text (one per element when they differ)."""
    return unit if isinstance(unit, str) else "(" + ", ".join(unit) + ")"


def _check_pair(design: Any, ctl: Any) -> None:
    from frictobs.controller.multi import MultiDiscreteController
    from frictobs.synthesis.multi import MultiDesign

    if not isinstance(design, MultiDesign):
        raise InputError(f"design must be a MultiDesign (synthesize_multi), received {type(design).__name__}")
    if not isinstance(ctl, MultiDiscreteController):
        raise InputError(
            "ctl must be a MultiDiscreteController (multi_discrete_controller), received "
            f"{type(ctl).__name__}"
        )
    if not np.array_equal(ctl.K, design.K) or ctl.p != design.plant.p or ctl.n != design.plant.n:
        raise InputError(
            "ctl was not built from this design (its K or its sizes differ); build it from the design"
        )


def multi_certificate_summary(design: Any, ctl: Any, *, sampled: Any = None) -> dict[str, Any]:
    """What the design's certificate says about ``ctl`` (module docstring); ``sampled`` a
    :class:`~frictobs.analysis.sampled_multi.MultiSampledCheck` at the controller's rate to
    record (simulated, not proven), or None (not run: ``sampled_check`` is null)."""
    _check_pair(design, ctl)
    if sampled is not None:
        from frictobs.analysis.sampled_multi import MultiSampledCheck

        if not isinstance(sampled, MultiSampledCheck) or sampled.rate != ctl.rate:
            raise InputError(
                "sampled must be the MultiSampledCheck of sampled_check_multi at the controller's rate "
                f"({ctl.rate:g} Hz), received {type(sampled).__name__}"
            )
    plant = design.plant
    report = design.recheck()
    lam = plant.lambdas
    d = np.diag(ctl.Wo)
    own = None if plant.frictions is None else [float(f.sector_constant()) for f in plant.frictions]
    below = [] if own is None else [i + 1 for i in range(plant.p) if own[i] < float(lam[i])]
    not_covered = [
        f"the continuous plant between the samples at {ctl.rate:g} Hz: the per-sample contraction is "
        "proven against a plant stepped by the same backward Euler; against the continuous plant no "
        "bound is stated",
        "quantisation and noise of the measured positions",
    ]
    if ctl.max_torque is not None:
        not_covered.append(
            "the torque limit's effect on the plant (the observer error does not see it: both get the "
            "applied torque; the regulation can be slowed or stopped)"
        )
    if not ctl.compensation:
        not_covered.append("no compensation (w = 0): the error bound holds, the friction is not compensated")
    if below:
        not_covered.append(
            f"element(s) {below}: the friction model's sector constant lies below the certified lambda_i"
        )
    off = [i + 1 for i in plant.unactuated_indices]
    if off:
        not_covered.append(
            f"element(s) {off} have no actuator (u_i = 0, their friction is not compensated): the "
            "regulation of the loop with their frictions is not covered by Theorem 2 (see "
            "closed_loop_certificate in frictobs.synthesis.closed_loop_multi); the observer error bound holds"
        )
    factor = 1.0 / (1.0 + 2.0 * design.beta * ctl.Ts)
    return {
        "beta": design.beta,
        "alpha": design.alpha,
        "Theta": design.theta.tolist(),
        "multiplier": design.multiplier,
        "P": design.P.tolist(),
        "lambdas": lam.tolist(),
        "recheck_passed": bool(report.passed),
        "covers": (
            "the continuous-time observer error: |e(t)| <= alpha |e(0)| exp(-beta t) (eq. 15, V = e'Pe, "
            "B'P = Theta H with diagonal Theta) for frictions whose incremental slopes are >= lambda_i, "
            "whatever N and the compensation"
        ),
        "inclusion_at_Ts": {
            "Ts": ctl.Ts,
            "Wo_diag": d.tolist(),
            "kappa": ctl.kappa,
            "condition": "Wo_ii > 0, 1 + Wo_ii lambda_i > 0 and kappa < 1: the observer's friction "
            "estimate is unique and the Gauss-Seidel sweeps converge to it (proven)",
            "holds": True,  # the controller refuses a rate where it fails
        },
        "sampled_contraction": {
            "factor": factor,
            "proven": bool(report.passed),
            "scope": "V(e+) <= V(e) / (1 + 2 beta Ts) per sample for the observer error against a plant "
            "stepped by the same backward Euler with exact measurements; against the continuous plant, "
            "and with an encoder, simulated only",
        },
        "does_not_cover": not_covered,
        "sampled_check": None if sampled is None else sampled.to_dict(),
        "sampled_check_text": None if sampled is None else sampled.verdict_line(),
    }


def multi_export_dict(design: Any, ctl: Any, *, sampled: Any = None) -> dict[str, Any]:
    """The JSON object of ``frictobs export --plant FILE --json OUT`` (module docstring;
    ``sampled`` as for :func:`multi_certificate_summary`)."""
    cert = multi_certificate_summary(design, ctl, sampled=sampled)
    return {
        "format": MULTI_FORMAT,
        "equations": dict(_EQUATIONS),
        **ctl.to_dict(),
        "plant": design.plant.to_dict(),
        "L": design.L.tolist(),
        "max_pole_radius": design.max_pole_radius,
        "max_k": design.max_k,
        "units": _units(design.plant),
        "certificate": cert,
    }


def multi_controller_json(design: Any, ctl: Any, *, sampled: Any = None) -> str:
    """The strict JSON text of :func:`multi_export_dict` (floats with round-trip precision)."""
    from frictobs.io.jsonio import dumps

    return dumps(multi_export_dict(design, ctl, sampled=sampled)) + "\n"


def write_multi_controller(path: str | Path, design: Any, ctl: Any, *, sampled: Any = None) -> Path:
    """Write :func:`multi_controller_json` to ``path`` atomically; returns the path written."""
    from frictobs.io.atomic import write_text

    return write_text(path, multi_controller_json(design, ctl, sampled=sampled), what="controller file")


def multi_summary_lines(data: dict[str, Any]) -> list[str]:
    """The certificate block of an export as comment lines (the C header's), wrapped at ~92."""
    cert = data["certificate"]
    inc = cert["inclusion_at_Ts"]
    con = cert["sampled_contraction"]
    theta = ", ".join(f"{v:.6g}" for v in cert["Theta"])
    lams = ", ".join(f"{v:.6g}" for v in cert["lambdas"])
    lines = [
        f"certificate: beta = {cert['beta']:.6g} 1/s, alpha = {cert['alpha']:.4g}, Theta = diag[{theta}] "
        f"({cert['multiplier']}), lambdas = [{lams}] {_one(data['units']['lambda'])}; "
        "numpy re-check " + ("passed" if cert["recheck_passed"] else "FAILED"),
        "covers: " + cert["covers"],
        f"inclusion at Ts = {inc['Ts']:.6g} s: kappa = {inc['kappa']:.4g} < 1, Wo_ii = "
        f"[{', '.join(f'{v:.4g}' for v in inc['Wo_diag'])}] (proven: unique friction estimate, the "
        "sweeps converge)",
        f"per sample: V(e+) <= {con['factor']:.9g} V(e) ({'proven' if con['proven'] else 'NOT proven'}; "
        f"scope: {con['scope']})",
        "does not cover: " + "; ".join(cert["does_not_cover"]),
        "sampled-data check: "
        + ("not run" if cert["sampled_check_text"] is None else cert["sampled_check_text"]),
    ]
    out: list[str] = []
    for line in lines:
        cur = ""
        for w in line.split():
            if cur and len(cur) + 1 + len(w) > 92:
                out.append(cur)
                cur = "  " + w
            else:
                cur = f"{cur} {w}" if cur else w
        out.append(cur)
    return out


def _agree(name: str, stored: np.ndarray, derived: np.ndarray, source: str) -> None:
    scale = max(1.0, float(np.max(np.abs(derived))) if derived.size else 1.0)
    err = float(np.max(np.abs(stored - derived))) if derived.size else 0.0
    if not err <= _RTOL * scale:
        raise InputError(
            f"{source}: {name} differs from its value re-derived from the file's plant, L, K and rate "
            f"(by {err:.3g}, relative {err / scale:.3g}): the file was edited or is inconsistent; "
            "export it again (write_multi_controller)"
        )


def load_multi_controller(path: str | Path) -> Any:
    """The :class:`~frictobs.controller.multi.MultiDiscreteController` of a file written by
    :func:`write_multi_controller` (``frictobs export --plant FILE --json OUT``), checked for
    consistency (module docstring).

    Raises
    ------
    InputError
        Not such a file, or a number that does not agree with its re-derivation (named).
    CertificateError
        The certificate in the file fails its numpy re-check.
    """
    from frictobs.checks.multi import check_multi, theorem2_multi
    from frictobs.controller.implicit import STUCK_BANDWIDTH
    from frictobs.controller.multi import MultiDiscreteController, observer_matrices
    from frictobs.errors import CertificateError
    from frictobs.io.jsonio import read_json
    from frictobs.model.multi import MultiPlant

    data = read_json(path, what="controller file")
    source = f"controller file {str(path)!r}"
    if not isinstance(data, dict) or data.get("format") != MULTI_FORMAT:
        got = data.get("format") if isinstance(data, dict) else type(data).__name__
        raise InputError(
            f"{source} is not a frictobs p-element controller file (format {got!r}, expected "
            f"{MULTI_FORMAT!r}); write one with write_multi_controller"
        )
    ctl = MultiDiscreteController.from_dict(data, source=source)
    missing = [key for key in ("plant", "L", "certificate", "kappa", "Ts") if key not in data]
    if missing:
        raise InputError(f"{source} lacks {missing}; export it again (write_multi_controller)")
    if not isinstance(data["plant"], dict):
        raise InputError(f"{source}: plant must be a table, received {type(data['plant']).__name__}")
    plant = MultiPlant.from_dict(data["plant"], source=f"{source}: plant")
    try:
        L = np.array(data["L"], dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{source}: L must be an ({plant.n}, {plant.m}) array of numbers") from None
    if L.shape != (plant.n, plant.m) or ctl.K.shape != (plant.p, plant.m) or ctl.n != plant.n:
        raise InputError(
            f"{source}: L {L.shape}, K {ctl.K.shape} do not fit the plant (n = {plant.n}, p = {plant.p}, "
            f"m = {plant.m})"
        )
    if data["Ts"] != ctl.Ts:
        raise InputError(f"{source}: Ts = {data['Ts']!r} is not 1 / rate = {ctl.Ts!r}; export it again")
    Go, GBo, GLo, H, Wo = observer_matrices(plant.A, plant.B, plant.C, plant.E, L, ctl.K, ctl.Ts)
    for name, stored, derived in (("Go", ctl.Go, Go), ("GBo", ctl.GBo, GBo), ("GLo", ctl.GLo, GLo),
                                  ("H", ctl.H, H), ("Wo", ctl.Wo, Wo)):  # fmt: skip
        _agree(name, stored, derived, source)
    if data["kappa"] != ctl.kappa:
        raise InputError(
            f"{source}: kappa = {data['kappa']!r} is not the {ctl.kappa!r} of its Wo; export it again"
        )
    rho = float(np.max(np.abs(np.linalg.eigvals(plant.A - L @ plant.C))))
    _agree("theta", np.array([ctl.theta]), np.array([min(1.0, ctl.Ts * STUCK_BANDWIDTH * rho)]), source)
    if ctl.actuated != plant.actuated:
        raise InputError(
            f"{source}: the controller's actuated mask {list(ctl.actuated)} differs from its plant's "
            f"{list(plant.actuated)}: the file was edited; export it again"
        )
    if plant.frictions is not None and [f.to_dict() for f in plant.frictions] != [
        f.to_dict() for f in ctl.frictions
    ]:
        raise InputError(f"{source}: the controller's frictions differ from its plant's; export it again")
    cert = data["certificate"]
    if not isinstance(cert, dict) or not all(k in cert for k in ("P", "Theta", "beta")):
        raise InputError(f"{source}: certificate must be a table with P, Theta and beta; export it again")
    try:
        P = np.array(cert["P"], dtype=float)
        theta = np.array(cert["Theta"], dtype=float)
        beta = float(cert["beta"])
    except (TypeError, ValueError):
        raise InputError(f"{source}: certificate P, Theta, beta must be numbers; export it again") from None
    if P.shape != (plant.n, plant.n) or theta.shape != (plant.p,):
        raise InputError(f"{source}: certificate P {P.shape} or Theta {theta.shape} has the wrong shape")
    from frictobs._validate import as_finite

    limits = {key: None if data.get(key) is None else as_finite(f"{source}: {key}", data[key])
              for key in ("max_pole_radius", "max_k")}  # fmt: skip
    report = check_multi(plant, L, ctl.K, P, theta, beta, **limits)
    failures = list(report.failures)
    t2 = theorem2_multi(plant, ctl.N)
    if not t2.passed:
        failures.append("Theorem 2: " + "; ".join(t2.failures))
    if failures:
        raise CertificateError(
            f"{source}: its certificate fails the numpy re-check ({'; '.join(failures)}); the file "
            "was edited or the design is not certified: export it again"
        )
    return ctl
