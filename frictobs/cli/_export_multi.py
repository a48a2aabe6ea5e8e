"""``frictobs export --plant FILE`` for a plant file with p friction elements: the controller of
:func:`frictobs.controller.multi.multi_discrete_controller` at ``--rate`` as JSON (``--json OUT``,
:mod:`frictobs.io.export_multi`) and/or a C99 header (``--header OUT.h``,
:mod:`frictobs.io.c_header_multi`). The design is the ``--design`` file of ``synthesize --plant
FILE --out`` (re-checked on load) or, without it, the one ``synthesize --plant FILE`` finds at its
defaults (re-checked). The options of the p = 1 export that do not apply are refused with one
line."""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np

__all__ = ["MULTI_REFUSED", "close_matrices", "run_export_multi"]

#: (flag, argparse dest, default): the export options a p-element plant does not take.
MULTI_REFUSED: tuple[tuple[str, str, Any], ...] = (
    ("--format", "fmt", None),
    ("--out", "out", None),
    ("--compensation-gain", "compensation_gain", 1.0),
    ("--deadzone", "deadzone", 0.0),
)


def close_matrices(a: Any, b: Any) -> bool:
    """Equal shapes and entries within 1e-9 of the larger matrix's size (a plant file's decimal
    entries and the same plant computed from its physical parameters agree to rounding)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    scale = max(float(np.max(np.abs(a), initial=0.0)), float(np.max(np.abs(b), initial=0.0)), 1e-300)
    return a.shape == b.shape and bool(np.all(np.abs(a - b) <= 1e-9 * scale))


def _same_plant(a: Any, b: Any) -> bool:
    same = all(close_matrices(getattr(a, k), getattr(b, k)) for k in ("A", "B", "C", "E", "lambdas"))
    fa = None if a.frictions is None else [f.to_dict() for f in a.frictions]
    fb = None if b.frictions is None else [f.to_dict() for f in b.frictions]
    return same and fa == fb


def _checked(design: Any, N: Any, what: str) -> None:
    """CertificateError (exit 1) when the certificate or Theorem 2 fails its numpy re-check."""
    from frictobs.checks.multi import theorem2_multi
    from frictobs.errors import CertificateError

    failures = list(design.recheck().failures)
    if not theorem2_multi(design.plant, N).passed:
        failures.append("Theorem 2: A + B N is not Hurwitz")
    if failures:
        raise CertificateError(
            f"{what} fails its re-check: {'; '.join(failures)}. Synthesise it again; nothing written"
        )


def _feedback_of(data: dict[str, Any], plant: Any, path: str) -> np.ndarray:
    """The feedback N (p x n) of a design file, checked."""
    from frictobs.errors import InputError

    fb = data.get("feedback")
    N = fb.get("N") if isinstance(fb, dict) else None
    if N is None:
        raise InputError(
            f"design file {path!r} has no feedback N: write it with synthesize --plant FILE --out"
        )
    try:
        N = np.array(N, dtype=float)
    except (TypeError, ValueError):
        N = np.zeros(0)
    if N.shape != (plant.p, plant.n) or not np.all(np.isfinite(N)):
        raise InputError(f"design file {path!r}: feedback N must be a finite {plant.p} x {plant.n} array")
    return N


def _design(plant: Any, args: argparse.Namespace) -> tuple[Any, np.ndarray, str]:
    """(design, N, where it came from), re-checked (CertificateError, exit 1, when it fails)."""
    from frictobs.cli._common import DEFAULT_K, DEFAULT_RADIUS
    from frictobs.cli._multi_simulate import multi_design_from_dict
    from frictobs.errors import InputError
    from frictobs.io.jsonio import read_json
    from frictobs.synthesis.multi import synthesize_multi
    from frictobs.synthesis.multi_feedback import default_poles_multi, place_multi

    if args.design is not None:
        data = read_json(args.design, what="design file")
        if not isinstance(data, dict):
            raise InputError(
                f"design file {args.design!r} must be a JSON object, received {type(data).__name__}"
            )
        design = multi_design_from_dict(data, source=f"design file {args.design!r}")
        N = _feedback_of(data, design.plant, args.design)
        if plant is not None and not _same_plant(design.plant, plant):
            raise InputError(
                f"design file {args.design!r} was made for another plant than {args.plant!r} (A, B, C, E, "
                "lambdas or frictions differ); synthesise it for this plant file"
            )
        _checked(design, N, f"design file {args.design!r}")
        return design, N, f"design file {args.design} (re-checked)"
    design = synthesize_multi(plant, max_pole_radius=DEFAULT_RADIUS, max_k=DEFAULT_K)
    N = place_multi(plant, default_poles_multi(plant.n, DEFAULT_RADIUS / 5.0)).N
    _checked(design, N, f"the design synthesised for {plant.name!r}")
    return (
        design,
        N,
        (
            f"synthesised as synthesize --plant does at its defaults (--max-pole-radius {DEFAULT_RADIUS:g}, "
            f"--max-k {DEFAULT_K:g}, poles -R/5 (1, 1.2, ...)); for others give --design"
        ),
    )


def run_export_multi(plant: Any, args: argparse.Namespace) -> int:
    """The export command for a :class:`~frictobs.model.multi.MultiPlant` (module docs), or for
    ``plant`` None a p-element ``--design`` file given without ``--plant`` (its own plant)."""
    from frictobs.analysis.sampled_multi import sampled_check_multi
    from frictobs.cli._multi_simulate import (
        _limits,  # simulate's reading of --max-torque for p > 1
        limit_text,
    )
    from frictobs.controller.multi import multi_discrete_controller
    from frictobs.errors import InputError, SamplingError
    from frictobs.io.atomic import commit_outputs, write_text
    from frictobs.io.c_header import DEFAULT_PREFIX
    from frictobs.io.c_header_multi import multi_c_header
    from frictobs.io.export_multi import multi_export_dict, multi_summary_lines
    from frictobs.io.jsonio import dumps

    if plant is None:  # a p-element --design without --plant: the design's own plant
        from frictobs.cli._multi_simulate import multi_design_from_dict
        from frictobs.io.jsonio import read_json

        data = read_json(args.design, what="design file")
        mp = multi_design_from_dict(data, source=f"design file {args.design!r}").plant
    else:
        mp = plant
    given = [flag for flag, dest, default in MULTI_REFUSED if getattr(args, dest, default) != default]
    if given:
        raise InputError(
            f"{', '.join(given)}: for plants with one friction element only; {mp.name!r} has p = "
            f"{mp.p} (export takes --rate, --design, --quantize, --max-torque, --xhat0, --json OUT, "
            "--header OUT.h, --prefix, --tracking and --ignore-sampled-check for it)"
        )
    if args.json_out is None and args.header is None:
        raise InputError("give --json OUT and/or --header OUT.h: where to write the p-element controller")
    if args.header is None and args.prefix != DEFAULT_PREFIX:
        raise InputError("--prefix names the C header's functions and constants: use it with --header")
    if args.xhat0 is not None and len(args.xhat0) != mp.n:
        raise InputError(f"--xhat0 needs {mp.n} numbers (the observer state), received {len(args.xhat0)}")
    design, N, origin = _design(plant, args)
    ctl = multi_discrete_controller(
        design, N, args.rate, xh0=args.xhat0, max_torque=_limits(args.max_torque, mp.p),
        scheme=args.scheme,
    )  # fmt: skip
    quantize = args.quantize
    check = sampled_check_multi(design, N, rate=ctl.rate, quantize=quantize, max_torque=ctl.max_torque)
    if not check.passed and not args.ignore_sampled_check:
        raise SamplingError(
            f"the design {check.verdict_line()}; nothing written (--ignore-sampled-check exports it anyway)"
        )
    data = multi_export_dict(design, ctl, sampled=check)
    if args.tracking:  # the step takes (xr, uff): MultiDiscreteController.step(y, reference=(xr, uff))
        data["tracking"] = True
    written = []
    if args.json_out is not None:
        text = dumps(data) + "\n"
        write_text(args.json_out, text, what="controller file")
        written.append((args.json_out, "JSON", len(text.encode())))
    if args.header is not None:
        text = multi_c_header(ctl, summary="\n".join(multi_summary_lines(data)), prefix=args.prefix,
                              units=mp.element_units, tracking=args.tracking)  # fmt: skip
        write_text(args.header, text, what="C header")
        written.append((args.header, "C99 header", len(text.encode())))
    commit_outputs()  # in place before the summary says they were written
    cert = data["certificate"]
    inc, con = cert["inclusion_at_Ts"], cert["sampled_contraction"]
    for path, kind, size in written:
        print(
            f"frictobs export: wrote {path} ({kind}, {size} bytes): {design.plant.name}, n = {ctl.n}, "
            f"p = {ctl.p}, m = {ctl.m}, {ctl.rate:g} Hz, implicit scheme"
            + (", step takes the reference (xr, uff)" if args.tracking else "")
        )
    theta = ", ".join(f"{v:.6g}" for v in cert["Theta"])
    limit = "none" if ctl.max_torque is None else limit_text(ctl.max_torque, mp)
    noun = "force limit " if all(u.force_noun == "force" for u in mp.element_units) else "torque limit"
    print(f"  design       {origin}")
    print(
        f"  certificate  beta = {design.beta:.6g} 1/s, alpha = {design.alpha:.4g} (continuous, eq. 15), "
        f"Theta = diag[{theta}]; numpy re-check {'passed' if cert['recheck_passed'] else 'FAILED'}"
    )
    print(
        f"  at Ts        kappa = {inc['kappa']:.4g} < 1 (proven: a unique friction estimate, the sweeps "
        f"converge); V(e+) <= {con['factor']:.9g} V(e) per sample (proven against a plant stepped by the "
        "same backward Euler with exact measurements)"
    )
    print(f"  {noun} {limit}")
    print(f"  sampled      {check.verdict_line()}")
    print("  not covered  " + "; ".join(cert["does_not_cover"]))
    return 0
