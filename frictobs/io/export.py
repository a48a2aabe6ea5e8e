"""Export files: the controller's JSON (numbers and what the certificate covers), and its loader.

:func:`export_dict` is the JSON object of ``frictobs export --format json``: the numbers of the
:class:`~frictobs.controller.discrete.DiscreteController` (API shapes), and a ``certificate`` block
with beta, alpha, lambda, what Theorem 1 covers (the continuous-time observer error, eq. 15,
for friction whose incremental slope stays above lambda) and what it does not (sampling,
quantisation, the lab remedies), with the sampled-data check of :mod:`frictobs.analysis.sampled` at the
rate. :func:`load_controller` re-creates the controller from that file bit for bit (JSON floats
are written with round-trip precision).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from frictobs.controller.discrete import DiscreteController
from frictobs.errors import InputError

__all__ = [
    "FORMAT",
    "certificate_summary",
    "controller_json",
    "export_dict",
    "load_controller",
    "summary_lines",
]

#: The ``format`` field of an exported controller file.
FORMAT = "frictobs discrete controller 1"


def certificate_summary(design: Any, ctl: DiscreteController) -> dict[str, Any]:
    """What the design's certificate says about ``ctl`` (module docstring)."""
    from frictobs.analysis.sampled import sampled_check

    check = sampled_check(design.problem, design.gains, rate=ctl.rate, scheme=ctl.scheme)
    implicit = None
    if ctl.scheme == "implicit":
        from frictobs.controller.implicit import implicit_certificate

        p = design.plant
        implicit = implicit_certificate(
            p.A, p.B, p.C, p.E, design.L, design.k, beta=design.beta, lam=design.lam, rate=ctl.rate
        )
        not_covered = [
            f"the continuous plant between the samples at {ctl.rate:g} Hz: the implicit error map's "
            "contraction (implicit_certificate) is proven against a plant stepped by the same backward "
            "Euler; against the continuous plant it is an input-to-state statement, no bound stated",
        ]
    else:
        not_covered = [
            f"sampling at {ctl.rate:g} Hz with zero-order hold (Theorem 1 is a continuous-time result); "
            "the sampled-data check proves the linear loops at the friction's slopes and simulates "
            "the rest, it is not a proof of the loop with friction",
        ]
    not_covered.append("quantisation and noise of the measured position")
    if ctl.compensation_gain != 1.0:
        not_covered.append(f"compensation gain c = {ctl.compensation_gain:g} != 1 (eq. 11 scaled)")
    if ctl.deadzone > 0.0:
        not_covered.append(f"dead-zone |z| < {ctl.deadzone:g} {design.plant.unit.velocity} (eq. 11 modified)")
    if design.covers_friction is False:
        not_covered.append("the model's own friction: its sector constant lies below the certified lambda")
    return {
        "beta": design.beta,
        "alpha": design.alpha,
        "lambda": design.lam,
        "lambda_source": design.lambda_source,
        "recheck_passed": bool(design.recheck().passed),
        "covers": (
            "the continuous-time observer of eq. (12): |e(t)| <= alpha |e(0)| exp(-beta t) (eq. 15) "
            "for every friction whose incremental slope is >= lambda (eq. 5), with the compensation "
            "F(z) of eq. (11) of that friction; Theorem 2 with A + B N Hurwitz"
        ),
        "does_not_cover": not_covered,
        "sampled_check": check.to_dict(),
        "sampled_check_text": check.describe(units=design.plant.unit),
        **({} if implicit is None else {"implicit_certificate": implicit.to_dict()}),
    }


def export_dict(design: Any, ctl: DiscreteController) -> dict[str, Any]:
    """The JSON object of ``frictobs export --format json``."""
    if ctl.scheme == "implicit":
        equations = {
            "r": "r = G xh + GB u_prev + GL y, G = (I - Ts (A - L C))^-1, GB = Ts G B, GL = Ts G L",
            "v": "a = H r + k y (H = E - k C); v = a - b f, f in F(v), b = H GB: v = 0, f = a / b when "
            "-b Fs- <= a <= b Fs+, else the root of |v| + b g(|v|) = |a| on the side of sign(a)",
            "xh": "xh <- r - GB f",
            "w": "w = c f when v != 0; when v = 0, w = clip(w_prev + theta (c f - w_prev), -c Fs-, c Fs+), "
            "w_prev = u_prev - N xh_prev (the compensation held over the last period)",
            "u": "u = N xh + w (held over the next period; it is u_prev of the next sample)",
        }
    else:
        equations = {
            "z": "z = E xh + k (y - C xh)  (eq. 10)",
            "u": "u = N xh + c F(z), F(z) = g+(z) (z > 0), -g-(-z) (z < 0), "
            "min(max(N xh, -Fs-), Fs+) (z = 0)",
            "xh": "xh <- Phi xh + Gam y  (ZOH of eq. 12 with y held: Phi = exp((A + B N - L C) Ts))",
        }
    if ctl.tracking:
        equations = {
            **equations,
            "reference": "each step takes the reference sample (xr, uff): rho = uff - N xr, N xh becomes "
            "N xh + rho (u = N (xh - xr) + uff + c F(z)); the ZOH observer adds GamB (rho + sat(u) - u), the "
            "implicit one keeps w_prev = u_prev - rho_prev - N xh_prev",
        }
    return {
        "format": FORMAT,
        "equations": equations,
        **ctl.to_dict(),
        "L": design.L.tolist(),
        "units": _units(design),
        "certificate": certificate_summary(design, ctl),
    }


def _units(design: Any) -> dict[str, str]:
    """The units of the export's numbers (a linear axis: u [N], the dead-zone [m/s], lambda [N s/m])."""
    u = design.plant.unit
    out = {"rate": "Hz", "Ts": "s", "u": u.force, "deadzone": u.velocity}
    if u.system != "rotary":  # the rotary export as it was before plants had units
        out.update(system=u.system, y=u.position, **{"lambda": u.viscous})
    return out


def controller_json(design: Any, ctl: DiscreteController) -> str:
    """The strict JSON text of :func:`export_dict` (floats with round-trip precision)."""
    from frictobs.io.jsonio import dumps

    return dumps(export_dict(design, ctl)) + "\n"


def summary_lines(data: dict[str, Any]) -> list[str]:
    """The certificate block of an export as comment lines (the C header's)."""
    cert = data["certificate"]
    sc = cert["sampled_check"]
    lines = [
        f"certificate: beta = {cert['beta']:.6g} 1/s, alpha = {cert['alpha']:.4g}, "
        f"lambda = {cert['lambda']:.6g} {data['units'].get('lambda', 'N m s/rad')} "
        f"({cert['lambda_source']}); numpy re-check " + ("passed" if cert["recheck_passed"] else "FAILED"),
        "covers: " + cert["covers"],
        "does not cover: " + "; ".join(cert["does_not_cover"]),
        f"sampled-data check: {str(sc['verdict']).upper()} {cert['sampled_check_text']}",
    ]
    imp = cert.get("implicit_certificate")
    if imp is not None:
        lines.append(
            f"implicit scheme: V(e+) <= V(e) / (1 + 2 beta h) = {imp['factor']:.9g} V(e) per sample "
            f"(V = e'Pe); scope: {imp['scope']}"
        )
    out: list[str] = []
    for line in lines:  # wrap at ~96 columns
        words, cur = line.split(), ""
        for w in words:
            if cur and len(cur) + 1 + len(w) > 92:
                out.append(cur)
                cur = "  " + w
            else:
                cur = f"{cur} {w}" if cur else w
        out.append(cur)
    return out


def load_controller(path: str | Path) -> DiscreteController:
    """Re-create the controller of a file written by ``frictobs export --format json``."""
    from frictobs.io.jsonio import read_json

    data = read_json(path, what="controller file")
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        got = data.get("format") if isinstance(data, dict) else type(data).__name__
        raise InputError(
            f"{str(path)!r} is not a frictobs controller file (format {got!r}, expected {FORMAT!r}); "
            "write one with export_dict (frictobs export `format` = json)"
        )
    return DiscreteController.from_dict(data, source=str(path))
