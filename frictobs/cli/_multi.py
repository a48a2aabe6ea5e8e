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
    "add_multiplier_argument",
    "frequency_unit",
    "multi_plant_of",
    "noise_lines",
    "noise_of",
    "per_element",
    "refuse_multiplier",
    "refuse_single_only",
    "run_synthesize_multi",
    "run_verify_multi",
]

#: (flag, argparse dest, default): the synthesize options a p-element plant does not take.
SINGLE_ONLY_OPTIONS: tuple[tuple[str, str, Any], ...] = (
    ("--lambda", "lam", None),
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


def add_multiplier_argument(parser: argparse.ArgumentParser) -> None:
    """``--multiplier {diagonal,scalar}`` of synthesize and verify (p-element plant files only)."""
    parser.add_argument(
        "--multiplier", choices=("diagonal", "scalar"), default=None,
        help="with a plant file of p friction elements: the multiplier Theta of the KYP conditions, "
        "diagonal (one theta_i per element, the default) or scalar (Theta = theta I, one for all)",
    )  # fmt: skip


def refuse_multiplier(args: argparse.Namespace, plant: Any) -> None:
    """An :class:`~frictobs.errors.InputError` when ``--multiplier`` is given for a p = 1 plant
    (one friction element: its multiplier is the one theta of eq. 18b)."""
    from frictobs.errors import InputError

    if getattr(args, "multiplier", None) is not None:
        raise InputError(
            f"--multiplier: for plant files with several friction elements ([[friction]] tables); "
            f"{plant.name!r} has one, whose multiplier is the one theta of eq. (18b)"
        )


def _multiplier_text(design: Any) -> str:
    if design.multiplier == "scalar":
        return "scalar: Theta = theta I, one for all elements"
    return "diagonal: one per element"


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
    accepted: str = (
        "--max-pole-radius, --max-k, --decay-fraction, --max-noise-gain, --poles, --multiplier, "
        "--rate, --quantize (the sampled runs), --max-torque with --x0, --xhat0 and --x0-box, --json "
        "and --out"
    ),
    allow: tuple[str, ...] = (),
) -> None:
    """An :class:`~frictobs.errors.InputError` naming the p = 1-only options given (those of
    :data:`SINGLE_ONLY_OPTIONS` and ``--scheme`` that ``args`` holds with a value other than
    their default, except the flags in ``allow``); ``command`` takes the ``accepted`` options for a
    p-element plant."""
    from frictobs.controller.discrete import DEFAULT_SCHEME
    from frictobs.errors import InputError

    options = (*SINGLE_ONLY_OPTIONS, ("--scheme", "scheme", DEFAULT_SCHEME))
    given = [flag for flag, dest, default in options
             if flag not in allow and getattr(args, dest, default) != default]  # fmt: skip
    if given:
        raise InputError(
            f"{', '.join(given)}: for plants with one friction element only; {plant.name!r} has "
            f"p = {plant.p} ({command} takes {accepted} for it)"
        )


def _vec(x: Any) -> str:
    import numpy as np

    return "[" + ", ".join(f"{v:.6g}" for v in np.ravel(x)) + "]"


def per_element(values: Any, plant: Any, quantity: str) -> str:
    """``values`` (one per element) with the unit of ``quantity`` (an attribute of
    :class:`~frictobs.model.units.Units`: ``"viscous"``, ``"force"``, ``"velocity"``) of each
    element: ``[-0.6, -2] N m s/rad`` when the elements share it, else ``[-0.6 N m s/rad, -2 N s/m]``."""
    import numpy as np

    units = [getattr(u, quantity) for u in plant.element_units]
    values = np.ravel(values)
    if len(set(units)) == 1:
        return f"{_vec(values)} {units[0]}"
    return "[" + ", ".join(f"{v:.6g} {u}" for v, u in zip(values, units, strict=True)) + "]"


def frequency_unit(plant: Any) -> str:
    """The unit of a pole radius: 1/s when every element is linear (as for a linear p = 1 axis),
    else rad/s (:func:`frictobs.model.multi_units.frequency_unit`)."""
    from frictobs.model.multi_units import frequency_unit as unit

    return unit(plant)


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


def noise_of(design: Any) -> tuple[Any, str | None]:
    """(the :class:`~frictobs.analysis.noise_multi.MultiNoiseGain` of a design's gains, None) or
    (None, why it could not be bracketed in double precision)."""
    from frictobs.analysis.noise_multi import noise_gain_multi
    from frictobs.errors import NumericalError

    try:
        return noise_gain_multi(design.plant, design.L, design.K), None
    except NumericalError as exc:
        return None, " ".join(str(exc).split())


def noise_lines(noise: Any, reason: str | None = None) -> list[str]:
    """The summary's lines of the p-element noise gain (gamma and each element's), or of why it
    is not known."""
    import math

    if noise is None:
        return [f"  noise gain   not known: {reason}"]
    hz = noise.frequency_unit
    where = (
        "the feedthrough sigma_max(K), approached at high frequency"
        if math.isinf(noise.frequency)
        else f"peak at {noise.frequency:.4g} {hz}; sigma_max(K) = {noise.feedthrough:.6g}"
    )
    if noise.upper > noise.gamma * (1.0 + 1e-6):  # the six digits are not all proven
        where += f"; proven below {noise.upper:.6g}, double precision cannot decide closer"
    mixed = len({noise.row_unit(i) for i in range(len(noise.elements))}) > 1  # then each row's unit
    parts = [
        f"{e.gamma:.6g}{f' {noise.row_unit(i)}' if mixed else ''} "
        f"({'w -> inf' if math.isinf(e.frequency) else f'at {e.frequency:.4g} {hz}'})"
        for i, e in enumerate(noise.elements)
    ]
    return [
        f"  noise gain   gamma = {noise.gamma:.6g} {noise.unit}, from w in y = C x + w to s = E x - z "
        f"({where})",
        f"               per element (row i of T_w: the noise reaching friction i): {', '.join(parts)}",
    ]


def format_multi(
    design: Any,
    feedback: Any,
    theorem2: Any,
    *,
    poles_note: str,
    defaults: list[str],
    fraction: float = 1.0,
    noise: tuple[Any, str | None] | None = None,
    noise_limit: Any = None,
    torque: Any = None,
) -> str:
    """The readable summary of a p-element design, its feedback and the re-checks (with
    ``noise_limit``, a :class:`~frictobs.analysis.noise_limit_multi.MultiNoiseLimitedDesign`: the
    limits it used and the bound among gains with gamma <= G; with ``torque``, a
    :class:`~frictobs.analysis.torque_multi.MultiTorqueReport`: its lines after the feedback's, and
    N chosen for the limits when it was)."""
    import numpy as np

    from frictobs.cli._torque_multi import torque_lines

    p = design.plant
    report = design.recheck()
    lim = (
        "observer poles |s| < "
        + ("none" if design.max_pole_radius is None else f"{design.max_pole_radius:g} {frequency_unit(p)}")
        + ", |K_ij| <= "
        + ("none" if design.max_k is None else f"{design.max_k:g}")
        + (f"   (defaults: {', '.join(defaults)})" if defaults else "")
    )
    lines = [
        f"frictobs synthesize: {p.name} (n = {p.n} states, p = {p.p} friction "
        f"element{'s' if p.p > 1 else ''}, "
        f"m = {p.m} output{'s' if p.m > 1 else ''})",
        f"  lambdas      {per_element(p.lambdas, p, 'viscous')} ({_lambdas_note(p)})",
        f"  limits       {lim}",
        f"  decay rate   {_decay_line(design)}",
    ]
    if noise_limit is not None:
        G = noise_limit.max_noise_gain
        lines[2] = lines[2].replace("  limits       ", "  limits used  ")
        lines.insert(
            3,
            f"  noise limit  gamma <= {G:g}: the fastest design found in {len(noise_limit.trials)} syntheses "
            f"over the pole radius and the K limit (gamma proven below {noise_limit.noise.upper:.6g})",
        )
        lines[4] = "  decay rate   " + _decay_line(design, f"among gains with gamma <= {G:g} is")
    lines += [
        f"  overshoot    alpha = {design.alpha:.4g}   |e(t)| <= alpha |e(0)| exp(-beta t)  (eq. 15)",
        f"  multiplier   Theta = diag{_vec(design.theta)} ({_multiplier_text(design)})",
        f"  observer     K = {_mat(design.K)} (p x m)",
        f"               L = {_mat(design.L)} (n x m)",
        f"               poles of M = A - L C - B Lambda H: {_poles(design.observer_poles)}",
        *([] if noise is None else noise_lines(*noise)),
        f"  feedback     N = {_mat(feedback.N)} (p x n)",
        f"               poles of A + B N: {_poles(feedback.achieved)} ("
        + (
            f"{poles_note}; pole placement, error {feedback.placement_error:.1e}"
            if torque is None or torque.feedback != "chosen for the limit"
            else "torque-limit LMI: N = Y Q^-1"
        )
        + (
            f"); Theorem 2: {'PASSED' if theorem2.passed else 'FAILED'}"
            if p.fully_actuated
            else f"); A + B N Hurwitz: {'yes' if theorem2.passed else 'NO'} (Theorem 2's conclusion "
            "needs every friction compensated: see closed loop)"
        ),
        *([] if torque is None else torque_lines(torque, p)),
        *closed_loop_lines(p, getattr(feedback, "closed_loop", None)),
        "  P            " + np.array2string(design.P, precision=6, prefix="               "),
        f"  verification (numpy, independent of the solver): {'PASSED' if report.passed else 'FAILED'}",
    ]
    for c in report.checks:
        mark = "ok" if c.passed else "FAIL"
        if c.requirement == "true":
            lines.append(f"    [{mark}] {c.name}: {'yes' if c.passed else 'no'}")
        else:
            lines.append(f"    [{mark}] {_check_name(c.name, p)}: {c.shown_value()} (needs {c.requirement})")
    lines.append(f"  solver       {design.solves} solves, {design.seconds * 1e3:.0f} ms in all")
    if design.alpha > 100 and fraction == 1.0 and noise_limit is None:
        lines.append(
            "  note         alpha is large at the maximal decay rate; --decay-fraction 0.9 trades 10 % of "
            "beta for a better conditioned certificate"
        )
    return "\n".join(lines)


def _units_json(plant: Any) -> dict[str, Any]:
    """The JSON ``units`` block of a p-element plant (:func:`frictobs.model.multi_units.units_dict`)."""
    from frictobs.model.multi_units import units_dict

    return units_dict(plant)


def _in_units(checks: Any, plant: Any) -> list[Any]:
    """The re-check's checks with their names in the plant's units (:func:`_check_name`)."""
    from dataclasses import replace

    return [replace(c, name=_check_name(c.name, plant)) for c in checks]


def _check_name(name: str, plant: Any) -> str:
    """A re-check's name with its pole-radius unit in the plant's units (1/s on a linear plant)."""
    return name.replace("[rad/s]", f"[{frequency_unit(plant)}]")


def closed_loop_lines(plant: Any, cert: Any) -> list[str]:
    """The summary's lines for elements without an actuator: which, and the closed-loop
    certificate for their frictions (:mod:`frictobs.synthesis.closed_loop_multi`), or none."""
    off = [i + 1 for i in plant.unactuated_indices]
    if not off:
        return []
    lines = [f"  actuators    element(s) {off} have none: u = 0 there and their friction is not compensated"]
    if cert is None:
        return lines
    lines.append(f"  closed loop  {cert.reason}")
    if cert.certified:
        lines.append(
            f"               |x(t)| <= {cert.alpha:.4g} |x(0)| exp(-{cert.a:.4g} t) with the state known and "
            "the actuated frictions compensated (P, Theta_u re-checked in numpy)"
        )
    elif cert.proven_not_certifiable:
        lines.append(
            "               the state-feedback loop is not proven to converge to 0 (a stuck unactuated "
            "element can hold it away); its regulation is simulated only"
        )
        if cert.rest is not None:
            shown = ", ".join(f"{v:.4g}" for v in cert.rest)
            units = {u.position for u in plant.element_units}
            unit = units.pop() if len(units) == 1 else "(each output in its units)"
            lines.append(
                f"  rest set     proven: the loop rests at |y| up to [{shown}] {unit} "
                "(x = (A + B N)^-1 B_u f, f within the unactuated stiction): the worst-case final error is "
                "at least that"
            )
    else:
        lines.append(
            "               (the solver's answer, not a proof); the loop's regulation is simulated only"
        )
    return lines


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
    from frictobs.cli._multi_simulate import sampled_verdict, split_sampled
    from frictobs.cli._torque_multi import TORQUE_FLAGS
    from frictobs.errors import CertificateError, InfeasibleError
    from frictobs.io.atomic import commit_outputs
    from frictobs.synthesis.multi import synthesize_multi
    from frictobs.synthesis.multi_feedback import default_poles_multi, place_multi

    args, sampled = split_sampled(args)  # --rate, --quantize: the sampled verdict (simulated runs)
    refuse_single_only(args, plant, allow=TORQUE_FLAGS)
    defaults = []
    if args.max_pole_radius == DEFAULT_RADIUS:
        defaults.append(f"--max-pole-radius {DEFAULT_RADIUS:g}")
    if args.max_k == DEFAULT_K:
        defaults.append(f"--max-k {DEFAULT_K:g}")
    if args.poles is not None:
        poles, poles_note = args.poles, "given by --poles"
    else:
        defaults.append("--poles -R/5*(1, 1.2, ...)")
    limited = None
    try:
        if args.max_noise_gain is None:
            design = synthesize_multi(plant, max_pole_radius=args.max_pole_radius, max_k=args.max_k,
                                      decay_fraction=args.decay_fraction,
                                      multiplier=args.multiplier or "diagonal")  # fmt: skip
        else:
            limited = _noise_limited(plant, args)
            design = limited.design
    except (InfeasibleError, CertificateError) as exc:
        if args.json:
            status = "infeasible" if isinstance(exc, InfeasibleError) else "certificate_failed"
            print_json({
                "status": status,
                "reason": as_flags(" ".join(str(exc).split())),
                "what_to_try": "relax --max-pole-radius / --max-k, or lower --decay-fraction",
            })  # fmt: skip
        raise
    if args.poles is None:  # the default poles follow the radius the design uses
        poles = default_poles_multi(plant.n, design.max_pole_radius / 5.0)
        poles_note = "default poles -R/5 (1, 1.2, 1.4, ...) with R = " + (
            "--max-pole-radius" if limited is None else f"{design.max_pole_radius:.6g}, the radius it uses"
        )
    feedback = place_multi(plant, poles, certify=True)  # certify: the closed loop of unactuated elements
    torque = _torque(design, args, feedback)
    if torque is not None and torque.feedback == "chosen for the limit":
        feedback = _chosen(plant, torque)
    theorem2 = theorem2_multi(plant, feedback.N)
    noise = noise_of(design) if limited is None else (limited.noise, None)
    out = {
        "status": "ok" if torque is None or torque.inside else "outside_region",
        **design.to_dict(),
        "noise_gain": _noise_json(*noise),
        "feedback": {**feedback.to_dict(), "theorem2_passed": theorem2.passed},
        "recheck_passed": design.recheck().passed,
        "defaults_used": defaults,
        "units": _units_json(plant),
    }
    if limited is not None:
        out["noise_limit"] = limited.to_dict()
    if torque is not None:
        out["feedback"]["source"] = (
            "torque-limit LMI" if torque.feedback == "chosen for the limit" else "pole placement"
        )
        out["torque"] = torque.to_dict()
        if not torque.inside:  # the region of the given poles' N does not hold the start: exit 1
            from frictobs.cli._torque_multi import outside_message

            if args.json:
                print_json({**out, "reason": outside_message(torque, plant)})
                return 1
            raise InfeasibleError(outside_message(torque, plant))
    check = sampled_verdict(design, feedback.N, sampled, max_torque=None if torque is None else torque.limits)
    if check is not None:
        out["sampled"] = check.to_dict()
    code = 1 if check is not None and not check.passed else 0  # a diverging run: exit 1 (as p = 1)
    if args.out is not None:
        write_output(args.out, out, what="design file")
    commit_outputs()
    if args.json:
        print_json(out)
        return code
    print(format_multi(design, feedback, theorem2, poles_note=poles_note, defaults=defaults,
                       fraction=args.decay_fraction, noise=noise, noise_limit=limited,
                       torque=torque))  # fmt: skip
    if check is not None:
        print(f"  sampled      {as_flags(check.verdict_line())}")
    if args.out is not None:
        print(f"  wrote the design to {args.out}")
    return code


def _torque(design: Any, args: argparse.Namespace, feedback: Any) -> Any:
    """The torque-limit report of the options (:mod:`frictobs.cli._torque_multi`), or None."""
    from frictobs.cli._torque_multi import torque_multi

    return torque_multi(design, args, None if args.poles is None else feedback.poles)


def _chosen(plant: Any, torque: Any) -> Any:
    """The :class:`~frictobs.synthesis.multi_feedback.MultiFeedback` of the N chosen for the torque
    limits (its poles are those it has; no placement)."""
    import numpy as np

    from frictobs.synthesis.multi_feedback import MultiFeedback

    N = np.array(torque.N, dtype=float)
    N.setflags(write=False)
    achieved = np.linalg.eigvals(plant.A + plant.B @ N)
    return MultiFeedback(N=N, poles=achieved, achieved=achieved, placement_error=0.0)


def _noise_limited(plant: Any, args: argparse.Namespace) -> Any:
    """:func:`~frictobs.analysis.noise_limit_multi.synthesize_noise_limited_multi` for the options."""
    from frictobs.analysis.noise_limit_multi import synthesize_noise_limited_multi
    from frictobs.errors import InputError

    if args.decay_fraction != 1.0:
        raise InputError("--decay-fraction and --max-noise-gain do not combine (the noise limit sets beta)")
    return synthesize_noise_limited_multi(plant, max_noise_gain=args.max_noise_gain,
                                          max_pole_radius=args.max_pole_radius, max_k=args.max_k)  # fmt: skip


def _noise_json(noise: Any, reason: str | None) -> dict:
    """The JSON of the noise gain: :meth:`MultiNoiseGain.to_dict`, or why it is not known."""
    if noise is None:
        return {"gamma": None, "reason": reason}
    return noise.to_dict()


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
    1 otherwise (InfeasibleError: M not Hurwitz, proven; or no certificate found, not a proof).
    With ``--rate R [--quantize Q]`` (and ``--N``) the sampled verdict of the gains
    (:func:`frictobs.analysis.sampled_multi.sampled_check_multi`, simulated runs); a run that
    diverges is exit 1, as for synthesize."""
    from frictobs.checks.multi import theorem2_multi
    from frictobs.cli._common import print_json
    from frictobs.cli._flags import as_flags
    from frictobs.cli._multi_simulate import sampled_verdict, split_sampled
    from frictobs.errors import InputError
    from frictobs.synthesis.multi import verify_multi

    args, sampled = split_sampled(args)  # --rate, --quantize: the sampled verdict (simulated runs)
    refuse_single_only(
        args, plant, command="verify",
        accepted="--k (p x m), --L, --N (p x n), --multiplier, --rate, --quantize (with --N: the sampled "
        "runs) and --json",
    )  # fmt: skip
    if sampled[0] is not None and args.N is None:
        raise InputError("--rate: the sampled verdict runs the closed loop: give --N (p x n) too")
    K = _gain("--k", args.k, plant.p, plant.m, "K")
    L = _gain("--L", args.L, plant.n, plant.m, "L")
    N = None if args.N is None else _gain("--N", args.N, plant.p, plant.n, "N")
    design = verify_multi(plant, L, K, multiplier=args.multiplier or "diagonal")
    report = design.recheck()
    theorem2 = None if N is None else theorem2_multi(plant, N)
    ok = report.passed and (theorem2 is None or theorem2.passed)
    noise = noise_of(design)
    check = None if N is None else sampled_verdict(design, N, sampled)  # None without --rate
    ok = ok and (check is None or check.passed)
    if args.json:
        print_json({
            "status": "ok" if ok else "failed",
            **design.to_dict(),
            "noise_gain": _noise_json(*noise),
            "units": _units_json(plant),
            "recheck_passed": report.passed,
            "N": None if N is None else N.tolist(),
            "theorem2_passed": None if theorem2 is None else theorem2.passed,
            **({} if check is None else {"sampled": check.to_dict()}),
        })  # fmt: skip
        return 0 if ok else 1
    lines = [
        f"frictobs verify: {plant.name} (n = {plant.n} states, p = {plant.p} friction "
        f"element{'s' if plant.p > 1 else ''}, "
        f"m = {plant.m} output{'s' if plant.m > 1 else ''})",
        f"  lambdas      {per_element(plant.lambdas, plant, 'viscous')} ({_lambdas_note(plant)})",
        f"  gains        K = {_mat(K)} (p x m)   L = {_mat(L)} (n x m)",
        f"  decay rate   {_decay_line(design, 'for these gains')}",
        f"  overshoot    alpha = {design.alpha:.4g}   |e(t)| <= alpha |e(0)| exp(-beta t)  (eq. 15)",
        f"  multiplier   Theta = diag{_vec(design.theta)} ({_multiplier_text(design)})",
        f"               poles of M = A - L C - B Lambda H: {_poles(design.observer_poles)}",
        *noise_lines(*noise),
    ]
    if theorem2 is not None and plant.fully_actuated:
        lines.append(f"  Theorem 2    A + B N Hurwitz: {'yes' if theorem2.passed else 'NO'}")
    elif theorem2 is not None:  # elements without an actuator: N's rows there must be zero
        hurwitz = theorem2.checks[0].passed
        lines.append(f"  feedback     A + B N Hurwitz: {'yes' if hurwitz else 'NO'}")
        lines += [f"               FAILED {f}" for f in theorem2.failures if "unactuated" in f]
        if theorem2.passed:
            from frictobs.synthesis.closed_loop_multi import closed_loop_certificate

            lines += closed_loop_lines(plant, closed_loop_certificate(plant, N))
    lines.append(
        f"  verification (numpy, independent of the solver): {'PASSED' if report.passed else 'FAILED'}"
    )
    for c in _in_units(report.checks, plant):
        mark = "ok" if c.passed else "FAIL"
        value = (
            ("yes" if c.passed else "no")
            if c.requirement == "true"
            else f"{c.shown_value()} (needs {c.requirement})"
        )
        lines.append(f"    [{mark}] {c.name}: {value}")
    if check is not None:
        lines.append(f"  sampled      {as_flags(check.verdict_line())}")
    print("\n".join(lines))
    return 0 if ok else 1
