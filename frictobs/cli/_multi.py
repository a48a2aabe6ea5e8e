"""``frictobs synthesize --plant FILE`` and ``frictobs verify --plant FILE`` for a plant file with p
friction elements: the certified observer of :func:`frictobs.synthesis.multi.synthesize_multi`
(diagonal multiplier), N by :func:`frictobs.synthesis.multi_feedback.place_multi` and Theorem 2,
the numpy re-check of (P, Theta); for given gains the best (P, Theta) of
:func:`frictobs.synthesis.multi.verify_multi`. The options that exist for p = 1 plants only are
refused with one line."""

from __future__ import annotations

import argparse
from typing import Any

__all__ = [
    "SINGLE_ONLY_OPTIONS",
    "multi_plant_of",
    "refuse_single_only",
    "run_synthesize_multi",
    "run_verify_multi",
]

#: (flag, argparse dest, default): the synthesize options a p-element plant does not take.
SINGLE_ONLY_OPTIONS: tuple[tuple[str, str, Any], ...] = (
    ("--lambda", "lam", None),
    ("--max-noise-gain", "max_noise_gain", None),
    ("--rate", "rate", None),
    ("--quantize", "quantize", None),
    ("--gear-ratio", "gear_ratio", 1.0),
    ("--coverage", "coverage", None),
    ("--band-spread", "band_spread", None),
    ("--band-sweep", "band_sweep", None),
    ("--band-plot", "band_plot", None),
    ("--max-torque", "max_torque", None),
    ("--x0", "x0", None),
    ("--xhat0", "xhat0", None),
    ("--x0-box", "x0_box", None),
    ("--estimate-load", "estimate_load", False),
    ("--no-knee", "no_knee", False),
    ("--plot", "plot", None),
)


def multi_plant_of(path: str | None) -> Any:
    """The :class:`~frictobs.model.multi.MultiPlant` of the plant file ``path`` when it is in the
    p-element layout (:func:`frictobs.model.multi.is_multi_table`), else None (no file, or a
    p = 1 file, which the p = 1 commands read as before)."""
    if path is None:
        return None
    from frictobs.model.multi import MultiPlant, is_multi_table
    from frictobs.model.plant import read_plant_table

    data = read_plant_table(path)
    return MultiPlant.from_dict(data, source=str(path)) if is_multi_table(data) else None


def refuse_single_only(
    args: argparse.Namespace,
    plant: Any,
    *,
    command: str = "synthesize",
    accepted: str = "--max-pole-radius, --max-k, --decay-fraction, --poles, --json and --out",
) -> None:
    """An :class:`~frictobs.errors.InputError` naming the p = 1-only options given (those of
    :data:`SINGLE_ONLY_OPTIONS` and ``--scheme`` that ``args`` holds with a value other than
    their default); ``command`` takes the ``accepted`` options for a p-element plant."""
    from frictobs.controller.discrete import DEFAULT_SCHEME
    from frictobs.errors import InputError

    options = (*SINGLE_ONLY_OPTIONS, ("--scheme", "scheme", DEFAULT_SCHEME))
    given = [flag for flag, dest, default in options if getattr(args, dest, default) != default]
    if given:
        raise InputError(
            f"{', '.join(given)}: for plants with one friction element only; {plant.name!r} has "
            f"p = {plant.p} ({command} takes {accepted} for it)"
        )


def _vec(x: Any) -> str:
    import numpy as np

    return "[" + ", ".join(f"{v:.6g}" for v in np.ravel(x)) + "]"


def _mat(x: Any) -> str:
    import numpy as np

    return "[" + ", ".join(_vec(row) for row in np.atleast_2d(x)) + "]"


def _poles(z: Any) -> str:
    from frictobs.cli._common import fmt_poles

    return fmt_poles(z)


def _decay_line(design: Any, scope: str = "under the limits") -> str:
    head = f"beta = {design.beta:.6g} 1/s"
    if design.upper_bound is None:
        return head + "   (no upper bound proven: how far below the supremum this is, is not known)"
    gap = 1.0 - design.beta / design.upper_bound
    pct = f"{100 * gap:.2f}" if gap >= 1e-3 else f"{100 * gap:.1g}"
    return (
        head + f"   (supremum {scope} < {design.upper_bound:.6g}, proven: "
        f"{design.upper_bound_source}; within {pct} %)"
    )


def format_multi(
    design: Any, feedback: Any, theorem2: Any, *, poles_note: str, defaults: list[str], fraction: float = 1.0
) -> str:
    """The readable summary of a p-element design, its feedback and the re-checks."""
    import numpy as np

    p = design.plant
    report = design.recheck()
    lim = (
        "observer poles |s| < "
        + ("none" if design.max_pole_radius is None else f"{design.max_pole_radius:g} rad/s")
        + ", |K_ij| <= "
        + ("none" if design.max_k is None else f"{design.max_k:g}")
        + (f"   (defaults: {', '.join(defaults)})" if defaults else "")
    )
    lines = [
        f"frictobs synthesize: {p.name} (n = {p.n} states, p = {p.p} friction elements, "
        f"m = {p.m} output{'s' if p.m > 1 else ''})",
        f"  lambdas      {_vec(p.lambdas)} N m s/rad ({_lambdas_note(p)})",
        f"  limits       {lim}",
        f"  decay rate   {_decay_line(design)}",
        f"  overshoot    alpha = {design.alpha:.4g}   |e(t)| <= alpha |e(0)| exp(-beta t)  (eq. 15)",
        f"  multiplier   Theta = diag{_vec(design.theta)} ({design.multiplier}: one per element)",
        f"  observer     K = {_mat(design.K)} (p x m)",
        f"               L = {_mat(design.L)} (n x m)",
        f"               poles of M = A - L C - B Lambda H: {_poles(design.observer_poles)}",
        f"  feedback     N = {_mat(feedback.N)} (p x n)",
        f"               poles of A + B N: {_poles(feedback.achieved)} ({poles_note}; pole placement, "
        f"error {feedback.placement_error:.1e}); Theorem 2: {'PASSED' if theorem2.passed else 'FAILED'}",
        "  P            " + np.array2string(design.P, precision=6, prefix="               "),
        f"  verification (numpy, independent of the solver): {'PASSED' if report.passed else 'FAILED'}",
    ]
    for c in report.checks:
        mark = "ok" if c.passed else "FAIL"
        if c.requirement == "true":
            lines.append(f"    [{mark}] {c.name}: {'yes' if c.passed else 'no'}")
        else:
            lines.append(f"    [{mark}] {c.name}: {c.value:.4g} (needs {c.requirement})")
    lines.append(f"  solver       {design.solves} solves, {design.seconds * 1e3:.0f} ms in all")
    if design.alpha > 100 and fraction == 1.0:
        lines.append(
            "  note         alpha is large at the maximal decay rate; --decay-fraction 0.9 trades 10 % of "
            "beta for a better conditioned certificate"
        )
    return "\n".join(lines)


def _lambdas_note(plant: Any) -> str:
    """Where the plant's lambdas come from: the friction models' sector constants (eq. 5) or,
    for the elements whose lambda differs from it, the plant file."""
    if plant.frictions is None:
        return "given in the plant file (no friction models)"
    given = [i + 1 for i, (f, v) in enumerate(zip(plant.frictions, plant.lambdas, strict=True))
             if float(f.sector_constant()) != float(v)]  # fmt: skip
    if not given:
        return "sector constants of the friction models, eq. 5"
    if len(given) == plant.p:
        return "given in the plant file, each below its model's sector constant"
    return f"element(s) {given} given in the plant file, the others their models' sector constants (eq. 5)"


def run_synthesize_multi(plant: Any, args: argparse.Namespace) -> int:
    """The synthesize command for a :class:`~frictobs.model.multi.MultiPlant` (module docs)."""
    from frictobs.checks.multi import theorem2_multi
    from frictobs.cli._common import DEFAULT_K, DEFAULT_RADIUS, print_json, write_output
    from frictobs.cli._flags import as_flags
    from frictobs.errors import CertificateError, InfeasibleError
    from frictobs.io.atomic import commit_outputs
    from frictobs.synthesis.multi import synthesize_multi
    from frictobs.synthesis.multi_feedback import default_poles_multi, place_multi

    refuse_single_only(args, plant)
    defaults = []
    if args.max_pole_radius == DEFAULT_RADIUS:
        defaults.append(f"--max-pole-radius {DEFAULT_RADIUS:g}")
    if args.max_k == DEFAULT_K:
        defaults.append(f"--max-k {DEFAULT_K:g}")
    if args.poles is None:
        poles = default_poles_multi(plant.n, args.max_pole_radius / 5.0)
        poles_note = "default poles -R/5 (1, 1.2, 1.4, ...) with R = --max-pole-radius"
        defaults.append("--poles -R/5*(1, 1.2, ...)")
    else:
        poles, poles_note = args.poles, "given by --poles"
    try:
        design = synthesize_multi(plant, max_pole_radius=args.max_pole_radius, max_k=args.max_k,
                                  decay_fraction=args.decay_fraction)  # fmt: skip
    except (InfeasibleError, CertificateError) as exc:
        if args.json:
            status = "infeasible" if isinstance(exc, InfeasibleError) else "certificate_failed"
            print_json({
                "status": status,
                "reason": as_flags(" ".join(str(exc).split())),
                "what_to_try": "relax --max-pole-radius / --max-k, or lower --decay-fraction",
            })  # fmt: skip
        raise
    feedback = place_multi(plant, poles)
    theorem2 = theorem2_multi(plant, feedback.N)
    out = {
        "status": "ok",
        **design.to_dict(),
        "feedback": {**feedback.to_dict(), "theorem2_passed": theorem2.passed},
        "recheck_passed": design.recheck().passed,
        "defaults_used": defaults,
    }
    if args.out is not None:
        write_output(args.out, out, what="design file")
    commit_outputs()
    if args.json:
        print_json(out)
        return 0
    print(format_multi(design, feedback, theorem2, poles_note=poles_note, defaults=defaults,
                       fraction=args.decay_fraction))  # fmt: skip
    if args.out is not None:
        print(f"  wrote the design to {args.out}")
    return 0


def _gain(flag: str, values: Any, rows: int, cols: int, what: str) -> Any:
    """The numbers of ``flag`` as a (rows, cols) matrix, row by row; else an InputError."""
    import numpy as np

    from frictobs.errors import InputError

    if len(values) != rows * cols:
        raise InputError(
            f"{flag} takes {rows}*{cols} = {rows * cols} numbers ({what} is {rows} x {cols}, row by row) "
            f"for this plant, received {len(values)}"
        )
    return np.asarray(values, dtype=float).reshape(rows, cols)


def run_verify_multi(plant: Any, args: argparse.Namespace) -> int:
    """The verify command for a :class:`~frictobs.model.multi.MultiPlant`: the largest decay rate
    a (P, Theta) with diagonal Theta certifies for the given K (``--k``, p x m) and L, re-checked
    in numpy, and Theorem 2 for ``--N`` (p x n). Exit 0 when certified (and Theorem 2 holds),
    1 otherwise (InfeasibleError: M not Hurwitz, proven; or no certificate found, not a proof)."""
    from frictobs.checks.multi import theorem2_multi
    from frictobs.cli._common import print_json
    from frictobs.synthesis.multi import verify_multi

    refuse_single_only(args, plant, command="verify", accepted="--k (p x m), --L, --N (p x n) and --json")
    K = _gain("--k", args.k, plant.p, plant.m, "K")
    L = _gain("--L", args.L, plant.n, plant.m, "L")
    N = None if args.N is None else _gain("--N", args.N, plant.p, plant.n, "N")
    design = verify_multi(plant, L, K)
    report = design.recheck()
    theorem2 = None if N is None else theorem2_multi(plant, N)
    ok = report.passed and (theorem2 is None or theorem2.passed)
    if args.json:
        print_json({
            "status": "ok" if ok else "failed",
            **design.to_dict(),
            "recheck_passed": report.passed,
            "N": None if N is None else N.tolist(),
            "theorem2_passed": None if theorem2 is None else theorem2.passed,
        })  # fmt: skip
        return 0 if ok else 1
    lines = [
        f"frictobs verify: {plant.name} (n = {plant.n} states, p = {plant.p} friction elements, "
        f"m = {plant.m} output{'s' if plant.m > 1 else ''})",
        f"  lambdas      {_vec(plant.lambdas)} N m s/rad ({_lambdas_note(plant)})",
        f"  gains        K = {_mat(K)} (p x m)   L = {_mat(L)} (n x m)",
        f"  decay rate   {_decay_line(design, 'for these gains')}",
        f"  overshoot    alpha = {design.alpha:.4g}   |e(t)| <= alpha |e(0)| exp(-beta t)  (eq. 15)",
        f"  multiplier   Theta = diag{_vec(design.theta)} ({design.multiplier}: one per element)",
        f"               poles of M = A - L C - B Lambda H: {_poles(design.observer_poles)}",
    ]
    if theorem2 is not None:
        lines.append(f"  Theorem 2    A + B N Hurwitz: {'yes' if theorem2.passed else 'NO'}")
    lines.append(
        f"  verification (numpy, independent of the solver): {'PASSED' if report.passed else 'FAILED'}"
    )
    for c in report.checks:
        mark = "ok" if c.passed else "FAIL"
        value = (
            ("yes" if c.passed else "no")
            if c.requirement == "true"
            else f"{c.value:.4g} (needs {c.requirement})"
        )
        lines.append(f"    [{mark}] {c.name}: {value}")
    print("\n".join(lines))
    return 0 if ok else 1
