"""``frictobs simulate --plant FILE`` (and ``--design FILE``) for a plant with p friction elements.

The closed loop of :func:`frictobs.simulation.multi.simulate_multi`: continuous (the controller
at dt) or, with ``--rate``, the sampled controller of :mod:`frictobs.controller.multi` with the
encoders of ``--quantize`` and the torque limits of ``--max-torque``. The design is read from
``--design FILE`` (the JSON of ``frictobs synthesize --plant FILE --out``, re-checked on load) or
synthesised with the defaults of ``frictobs synthesize --plant FILE``. The metrics are simulated;
the envelope line says whether the bound it compares with is proven for the run. The options
that exist for p = 1 plants only are refused with one line.
"""

from __future__ import annotations

import argparse
import math
from typing import Any

__all__ = [
    "SIMULATE_SINGLE_ONLY",
    "limit_text",
    "multi_design_from_dict",
    "multi_simulation_of",
    "per_output",
    "run_simulate_multi",
]

#: (flag, argparse dest, default): the simulate options a p-element plant does not take.
SIMULATE_SINGLE_ONLY: tuple[tuple[str, str, Any], ...] = (
    ("--k", "k", None),
    ("--L", "L", None),
    ("--gear-ratio", "gear_ratio", 1.0),
    ("--noise", "noise", 0.0),
    ("--seed", "seed", 0),
    ("--velocity-feedback-only", "velocity_feedback_only", False),
    ("--load-torque", "load_torque", None),
    ("--estimate-load", "estimate_load", False),
    ("--load-rate", "load_rate", None),
    ("--compensation-gain", "compensation_gain", 1.0),
    ("--deadzone", "deadzone", 0.0),
    ("--max-steps", "max_steps", None),
    ("--max-samples", "max_samples", None),
    ("--envelope-plot", "envelope_plot", None),
    ("--csv", "csv", None),
)
_ACCEPTED = (
    "--design, --N, --x0, --xhat0, --T, --dt, --rate, --quantize, --max-torque, --no-compensation, "
    "--reference, --reversal-window, --compare, --plot, --json"
)
#: The largest plant step [s] when --dt is not given (as p = 1's default).
_DEFAULT_DT = 1e-4


def multi_design_from_dict(data: Any, *, source: str = "design file") -> Any:
    """The :class:`~frictobs.synthesis.multi.MultiDesign` of the JSON that ``frictobs synthesize
    --plant FILE --out`` writes (``MultiDesign.to_dict`` and the feedback), not yet re-checked."""
    from frictobs.errors import FrictobsError, InputError
    from frictobs.model.multi import MultiPlant
    from frictobs.synthesis.multi import MultiDesign

    keys = ("plant", "L", "K", "P", "theta", "beta")
    missing = [k for k in keys if k not in data]
    if missing:
        raise InputError(f"{source} lacks {missing}; write it with frictobs synthesize --plant FILE --out")
    try:
        plant = MultiPlant.from_dict(data["plant"], source=f"{source}: plant")
    except FrictobsError as exc:
        raise InputError(f"{source}: {exc}") from None
    if plant.frictions is None:
        raise InputError(f"{source}: its plant has no friction models; the simulation needs them")

    def limit(key: str) -> float | None:
        v = data.get(key)
        return None if v is None else float(v)

    try:
        return MultiDesign(
            plant=plant, L=data["L"], K=data["K"], P=data["P"], theta=data["theta"], beta=float(data["beta"]),
            multiplier=str(data.get("multiplier", "diagonal")), max_pole_radius=limit("max_pole_radius"),
            max_k=limit("max_k"), upper_bound=limit("upper_bound"),
            upper_bound_source=str(data.get("upper_bound_source", "")),
            search_hi=math.inf if data.get("search_hi") is None else float(data["search_hi"]),
            solves=int(data.get("solves", 0)),
        )  # fmt: skip
    except (TypeError, ValueError) as exc:
        raise InputError(f"{source}: a number or matrix is malformed ({exc})") from None


def _design_json(path: str) -> Any:
    from frictobs.io.jsonio import read_json

    return read_json(path, what="design file")


def _is_multi_design(data: Any) -> bool:
    """The JSON of a MultiDesign (a theta per element and K p x m; p = 1 designs have neither)."""
    return isinstance(data, dict) and "theta" in data and "K" in data and isinstance(data.get("plant"), dict)


def multi_simulation_of(args: argparse.Namespace) -> tuple[Any, Any] | None:
    """(plant, design JSON or None) when ``--design FILE`` is a p-element design or ``--plant
    FILE`` a p-element plant file; None for the p = 1 command."""
    if args.design is not None:
        data = _design_json(args.design)
        if not _is_multi_design(data):
            return None
        return None, data
    if args.plant is None:
        return None
    from frictobs.model.multi import MultiPlant, is_multi_table
    from frictobs.model.plant import read_plant_table

    data = read_plant_table(args.plant)
    return (MultiPlant.from_dict(data, source=str(args.plant)), None) if is_multi_table(data) else None


def _refuse(args: argparse.Namespace, name: str, p: int) -> None:
    from frictobs.errors import InputError

    given = [flag for flag, dest, default in SIMULATE_SINGLE_ONLY if getattr(args, dest, default) != default]
    if getattr(args, "scheme", "implicit") != "implicit":
        given.append(f"--scheme {args.scheme}")
    if given:
        raise InputError(
            f"{', '.join(given)}: for plants with one friction element only; {name!r} has p = {p} "
            f"(simulate takes {_ACCEPTED} for it; the controller steps by the implicit scheme)"
        )


def _vector(flag: str, values: Any, size: int, what: str) -> Any:
    import numpy as np

    from frictobs.errors import InputError

    if len(values) != size:
        raise InputError(f"{flag} takes {size} numbers ({what}), received {len(values)}")
    return np.asarray(values, dtype=float)


def _limits(values: Any, p: int) -> Any:
    """--max-torque: U (every element [-U, U]), p numbers U_i, or 2 p numbers lo_1 hi_1 ..."""
    from frictobs.errors import InputError

    if values is None:
        return None
    if len(values) == 1:
        return float(values[0])
    if len(values) == p:
        return [float(v) for v in values]
    if len(values) == 2 * p:
        return [(float(values[2 * i]), float(values[2 * i + 1])) for i in range(p)]
    raise InputError(
        f"--max-torque takes 1 number U (every element [-U, U]), {p} numbers (U_i per element) or "
        f"{2 * p} numbers (lo_i hi_i per element) for this plant, received {len(values)}"
    )


def _design(args: argparse.Namespace, plant: Any, data: Any) -> tuple[Any, Any, str]:
    """(design, N, where they came from)."""
    from frictobs.cli._common import DEFAULT_K, DEFAULT_RADIUS
    from frictobs.errors import CertificateError, InputError
    from frictobs.synthesis.multi import synthesize_multi
    from frictobs.synthesis.multi_feedback import default_poles_multi, place_multi

    if data is not None:
        if args.plant is not None:
            raise InputError(
                "--plant with a p-element --design: the simulation runs the design's own plant (its "
                "friction models are in the design file); drop --plant"
            )
        design = multi_design_from_dict(data, source=f"design file {args.design!r}")
        report = design.recheck()
        if not report.passed and not args.uncertified:
            failed = "; ".join(c.name for c in report.checks if not c.passed)
            raise CertificateError(
                f"design file {args.design!r} fails its re-check ({failed}); synthesise it again, or run "
                "it knowingly uncertified (`uncertified`)"
            )
        N = (data.get("feedback") or {}).get("N")
        where = f"from {args.design}" + ("" if report.passed else " (UNCERTIFIED: fails its re-check)")
        if args.N is None and N is None:
            raise InputError(f"design file {args.design!r} has no feedback N; give --N ({plant_pn(design)})")
        return design, N, where
    if args.uncertified:
        raise InputError("--uncertified applies to a design; give --design FILE")
    design = synthesize_multi(plant, max_pole_radius=DEFAULT_RADIUS, max_k=DEFAULT_K)
    N = place_multi(plant, default_poles_multi(plant.n, DEFAULT_RADIUS / 5.0)).N
    where = (
        f"synthesised as `frictobs synthesize --plant FILE` with its defaults (--max-pole-radius "
        f"{DEFAULT_RADIUS:g}, --max-k {DEFAULT_K:g}, poles -R/5*(1, 1.2, ...)); --design FILE for another"
    )
    return design, N, where


def plant_pn(design: Any) -> str:
    return f"p*n = {design.plant.p}*{design.plant.n} numbers, row by row"


def _dt_and_stride(args: argparse.Namespace) -> tuple[float, int]:
    """The plant step (default: the largest <= 1e-4 s dividing the sample period) and a record
    stride at the samples (at most about 20000 records)."""
    from frictobs._validate import as_positive

    T = as_positive("--T", args.T)
    if args.rate is None:
        dt = _DEFAULT_DT if args.dt is None else as_positive("--dt", args.dt)
        return dt, max(1, round(T / dt) // 20000)
    rate = as_positive("--rate", args.rate)
    Ts = 1.0 / rate
    dt = Ts / math.ceil(Ts / _DEFAULT_DT * (1 - 1e-12)) if args.dt is None else as_positive("--dt", args.dt)
    sub = max(1, round(Ts / dt))
    samples = max(1, round(T / Ts))
    return dt, sub * max(1, samples // 20000)


def _fmt(x: Any) -> str:
    import numpy as np

    return "[" + ", ".join(f"{v:.6g}" for v in np.ravel(x)) + "]"


def per_output(values: Any, plant: Any) -> str:
    """``values`` (one per measured output) with the output's unit (:func:`frictobs.model.multi_units.
    output_units`): ``[0.1, 0.2] rad`` when the outputs share it, else each its own (or "units of y")."""
    import numpy as np

    from frictobs.model.multi_units import MIXED_POSITION, output_units

    units = [MIXED_POSITION if u is None else u.position for u in output_units(plant)]
    values = np.ravel(values)
    if len(set(units)) == 1:
        return f"{_fmt(values)} {units[0]}"
    return "[" + ", ".join(f"{v:.6g} {u}" for v, u in zip(values, units, strict=True)) + "]"


def _counts_text(plant: Any, quantize: float) -> str:
    """``--quantize``'s counts as the summary says them (rotary: "counts/rev", as before)."""
    from frictobs.model.multi_units import counts_unit

    per = "rev" if counts_unit(plant) == "counts per revolution" else "m"
    return f"{quantize:g} counts/{per} per output"


def _run_lines(r: Any, label: str, plant: Any) -> list[str]:
    import numpy as np

    y = np.abs(r.final_output)
    counts = r.final_counts
    err = f"|y(T)| = {per_output(y, plant)}" + (
        "" if counts is None else f" = {_fmt(np.round(counts, 3))} counts"
    )
    if r.tracking is not None:  # the error is from the reference, not from 0
        d = np.abs(r.tracking.final_error)
        err = f"|y(T) - y_r(T)| = {per_output(d, plant)}" + (
            "" if counts is None else f" = {_fmt(np.round(d / r.quantum, 3))} counts"
        )
    lines = [f"  {label}", f"    final error      {err}"]
    if r.diverged_at is not None:
        lines.append(f"    DIVERGED         at t = {r.diverged_at:.4g} s (a state left 1e6 times its start)")
    for i, el in enumerate(r.elements):
        end = "stuck" if el.final_stuck else "sliding"
        u = plant.element_units[i]
        force = (
            f"peak {u.force_noun} {el.peak_torque:.4g} {u.force}, saturated {el.time_saturated:.4g} s"
            if el.actuated
            else "no actuator (u = 0)"
        )
        lines += [
            f"    element {i + 1}        stuck {el.stuck_time:.4g} s ({el.stick_events} stick, "
            f"{el.slip_events} slip; {end} at the end), {force}",
            f"                     hunting {'YES' if el.hunting else 'no'}: {el.reversals} reversals of the "
            f"sliding direction in the last {el.window:.4g} s ({el.reversals_per_second:.4g} /s)"
            + (f", {u.force_noun} sign reversals {el.torque_reversals}" if el.actuated else ""),
        ]
    return lines


def _envelope_line(r: Any) -> str:
    steps = "samples" if r.rate is not None else "steps"
    h = "Ts" if r.rate is not None else "dt"
    head = f"  envelope     |e_j| <= alpha |e_0| (1 + 2 beta {h})^(-j/2) at the controller's {steps}: "
    if r.envelope_proven:
        held = "respected" if r.envelope_ratio <= 1 else "VIOLATED"
        return head + f"proven for this run; max ratio {r.envelope_ratio:.4g} ({held})"
    if not r.certified:
        why = "the design fails its re-check"
    elif r.quantum > 0:
        why = "quantised measurements: e cannot decay below the quantum's scale"
    else:
        why = "the plant steps dt < Ts between samples (an input-to-state statement, no bound computed)"
    return head + f"not proven ({why}); max ratio {r.envelope_ratio:.4g} (simulated)"


def run_simulate_multi(args: argparse.Namespace, plant: Any, data: Any) -> int:
    """The simulate command for a p-element plant or design (module docstring). Exit 0; 1 when a
    run diverged."""
    from frictobs.cli._common import print_json
    from frictobs.simulation.multi import simulate_multi

    if plant is not None:
        _refuse(args, plant.name, plant.p)  # before the synthesis
    design, N, where = _design(args, plant, data)
    plant = design.plant
    _refuse(args, plant.name, plant.p)
    n, p = plant.n, plant.p
    import numpy as np

    if args.N is not None:
        N = _vector("--N", args.N, p * n, plant_pn(design)).reshape(p, n)
    N = np.asarray(N, dtype=float)
    refs = _references(args, plant)
    start = None if refs is None else _reference_start(refs, plant, N)
    if args.x0 is None and start is None:
        from frictobs.errors import InputError

        raise InputError(f"--x0 is needed for a p-element plant: {n} numbers (the plant's start)")
    x0 = start if args.x0 is None else _vector("--x0", args.x0, n, "the plant's start")
    if args.xhat0 is None:
        xh0 = [0.0] * n if start is None else start
    else:
        xh0 = _vector("--xhat0", args.xhat0, n, "the observer's start")
    limits = _limits(args.max_torque, p)
    dt, stride = _dt_and_stride(args)
    comp = not args.no_compensation
    quantize = args.quantize

    def run(compensation: bool) -> Any:
        return simulate_multi(
            design, N, x0=x0, xh0=xh0, t_end=args.T, dt=dt, compensation=compensation, record_every=stride,
            rate=args.rate, quantize=quantize, max_torque=limits, reference=refs,
        )  # fmt: skip

    result = run(comp)
    other = run(not comp) if (args.compare or args.plot is not None) else None
    runs = [result] if other is None else [result, other]
    if args.plot is not None:
        from frictobs.io.atomic import commit_outputs
        from frictobs.plotting.multi import plot_multi

        plot_multi(runs, path=args.plot, units=plant)
        commit_outputs()
    diverged = any(r.diverged_at is not None for r in runs)
    if args.json:
        print_json({
            "status": "diverged" if diverged else "ok",
            "plant": plant.name,
            "design": where,
            "beta": design.beta,
            "alpha": design.alpha,
            "N": N.tolist(),
            "x0": list(map(float, x0)),
            "xhat0": list(map(float, xh0)),
            "runs": [r.to_dict() for r in runs],
            "units": _units_json(plant),
            "note": "simulated: the metrics are of these runs; envelope_proven: whether the bound is proven",
        })  # fmt: skip
        return 1 if diverged else 0
    from frictobs.model.multi_units import force_noun, position_unit

    r = result
    mode = (
        "continuous (the controller at dt)"
        if r.rate is None
        else f"sampled at {r.rate:g} Hz, implicit scheme ({round(1 / (r.rate * r.dt))} plant steps/sample)"
    )
    enc = (
        ""
        if r.quantum == 0
        else f", quantum {r.quantum:.4g} {position_unit(plant)} ({_counts_text(plant, args.quantize)})"
    )
    lim = "none" if r.max_torque is None else limit_text(r.max_torque, plant)
    noun = force_noun(plant)
    lines = [
        f"frictobs simulate: {plant.name} (n = {n} states, p = {p} friction elements, m = {plant.m} "
        f"outputs), {'with' if comp else 'without'} compensation",
        f"  set-up       T = {r.t_end:g} s, dt = {r.dt:g} s, {mode}{enc}",
        f"  design       {where}",
        f"               beta = {design.beta:.6g} 1/s, alpha = {design.alpha:.4g}; re-check of (P, Theta): "
        f"{'PASSED' if r.certified else 'FAILED'}",
        f"  feedback     N = [{', '.join(_fmt(row) for row in N)}] (p x n); "
        + (
            f"Theorem 2: {'PASSED' if r.theorem2 else 'FAILED'}"
            if plant.fully_actuated
            else f"A + B N Hurwitz: {'yes' if r.theorem2 else 'NO'} (element(s) "
            f"{[i + 1 for i in plant.unactuated_indices]} have no actuator: Theorem 2's conclusion needs "
            "every friction compensated)"
        ),
        f"  initial      x0 = {_fmt(x0)}   xhat0 = {_fmt(xh0)}"
        + (
            ""
            if args.xhat0 is not None
            else ("   (xhat0 default 0)" if start is None else "   (default: the reference's start x_r(0))")
        ),
        f"  {'force limit ' if noun == 'force' else 'torque limit'} {lim} (per element; the observer is fed "
        f"the applied {noun})",
        _envelope_line(r),
        f"  solver       Gauss-Seidel kappa plant {r.kappa_plant:.3g}, observer {r.kappa_observer:.3g} (< 1: "
        f"unique, converging); max sweeps {r.max_sweeps_plant} / {r.max_sweeps_observer}, "
        f"{r.solver_failures} not converged",
    ]
    if refs is not None:
        lines += _reference_lines(r, plant)
    lines.append("  simulated (not proven): the metrics below are of these runs")
    for run_ in runs:
        lines += _run_lines(run_, "with compensation" if run_.compensation else "without compensation", plant)
        if run_.tracking is not None:
            lines += tracking_lines(run_.tracking, plant)
    if args.plot is not None:
        lines.append(f"  figure       {args.plot}")
    print("\n".join(lines))
    return 1 if diverged else 0


def _references(args: argparse.Namespace, plant: Any) -> Any:
    """The m References of ``--reference SPEC [SPEC ...]`` (one for every output, or one per
    output), None without the option."""
    if getattr(args, "reference", None) is None:
        return None
    from frictobs.controller.multi_tracking import multi_references
    from frictobs.controller.reference import Reference
    from frictobs.errors import InputError

    specs = args.reference if isinstance(args.reference, list) else [args.reference]
    if len(specs) not in (1, plant.m):
        raise InputError(
            f"--reference takes one SPEC for all {plant.m} outputs or one per output ({plant.m}), "
            f"received {len(specs)}"
        )
    return multi_references(
        [Reference.parse(s, reversal_window=args.reversal_window) for s in specs], plant.m
    )


def _reference_start(refs: Any, plant: Any, N: Any) -> Any:
    """x_r(0): the default start of plant and observer with a reference (as p = 1)."""
    import numpy as np

    from frictobs.controller.multi_tracking import sample_multi_reference

    return sample_multi_reference(refs, plant, N, np.zeros(1)).xr[0]


def _reference_lines(r: Any, plant: Any) -> list[str]:
    """The reference block: what is followed, the feedforward's residual, what is proven."""
    t = r.tracking
    specs = ", ".join(o.reference for o in t.outputs)
    exact = (
        "the plant follows it exactly (residual at rounding level)"
        if t.residual <= 1e-9
        else "NOT exactly followable by the plant: the feedforward is a least-squares fit"
    )
    return [
        f"  reference    {specs} (one per output); u = N (xh - x_r) + u_ff + w, u_ff = B^+ (x_r' - A x_r)",
        f"               feedforward residual max |x_r' - A x_r - B u_ff| = {t.residual:.3g}: {exact}",
        "               the observer error does not depend on the reference (the envelope above holds "
        "along it); the tracking error has no proven bound: it is simulated",
    ]


def tracking_lines(t: Any, plant: Any) -> list[str]:
    """The tracking figures of one run (:class:`~frictobs.simulation.multi_tracking.MultiTrackingMetrics`),
    positions in the outputs' units."""
    from frictobs.model.multi_units import MIXED_POSITION, output_units

    units = [MIXED_POSITION if u is None else u.position for u in output_units(plant)]
    lines = []
    for i, (o, u) in enumerate(zip(t.outputs, units, strict=True)):
        rev = (
            "no reversals"
            if o.reversal_error is None
            else f"at reversals {o.reversal_error:.4g} {u} ({o.reversals} reversals)"
        )
        lines.append(
            f"    tracking y{i + 1}      max {o.max_error:.4g} {u}, RMS {o.rms_error:.4g} {u}, {rev}"
        )
    stuck = ", ".join(f"{s:.4g} of {mv:.4g} s" for s, mv in zip(t.stuck_time, t.moving_time, strict=True))
    lines.append(f"    stuck moving     per element, while the reference moves it: {stuck}")
    return lines


def limit_text(limits: Any, plant: Any) -> str:
    """The torque limits [lo_i, hi_i] with their units (one unit when the elements share it)."""
    units = [u.force for u in plant.element_units]
    lims = [f"[{lo:g}, {hi:g}]" for lo, hi in limits]
    if len(set(units)) == 1:
        return ", ".join(lims) + f" {units[0]}"
    return ", ".join(f"{v} {u}" for v, u in zip(lims, units, strict=True))


def _units_json(plant: Any) -> dict[str, Any]:
    """The JSON ``units`` of a p-element run: the plant's (:func:`frictobs.model.multi_units.units_dict`)
    and those of the run's keys (final_output, quantum per output; peak_torque per element)."""
    from frictobs.model.multi_units import MIXED_POSITION, output_units, units_dict

    out = units_dict(plant)
    y = [MIXED_POSITION if u is None else u.position for u in output_units(plant)]
    out["runs"] = {
        "final_output": y, "final_position_error": out["position"], "quantum": out["position"],
        "final_counts": "counts", "t_end": "s", "dt": "s", "rate": "Hz", "beta": "1/s",
        "max_torque": [u.force for u in plant.element_units],
        "elements": {"peak_torque": [u.force for u in plant.element_units], "stuck_time": "s",
                     "time_saturated": "s", "window": "s", "reversals_per_second": "1/s"},
        "tracking": {"max_error": y, "rms_error": y, "reversal_error": y, "stuck_time": "s",
                     "moving_time": "s", "residual": "units of x' (state units per s)"},
    }  # fmt: skip
    return out


# -- synthesize --plant FILE --rate R [--quantize Q]: the sampled verdict ---------------------------
def split_sampled(args: argparse.Namespace) -> tuple[argparse.Namespace, tuple[Any, Any]]:
    """(``args`` without ``--rate`` and ``--quantize``, (rate, quantize)): the two options of the
    sampled verdict taken out before the p = 1-only options are refused."""
    from frictobs.errors import InputError

    rate, quantize = getattr(args, "rate", None), getattr(args, "quantize", None)
    if quantize is not None and rate is None:
        raise InputError("--quantize describes the sampled measurement: give --rate too")
    return argparse.Namespace(**{**vars(args), "rate": None, "quantize": None}), (rate, quantize)


def sampled_verdict(design: Any, N: Any, sampled: tuple[Any, Any], *, max_torque: Any = None) -> Any:
    """The :class:`~frictobs.analysis.sampled_multi.MultiSampledCheck` at ``--rate`` (None
    without it), the runs limited to ``max_torque`` (per element, as ``--max-torque``)."""
    from frictobs.analysis.sampled_multi import sampled_check_multi

    rate, quantize = sampled
    if rate is None:
        return None
    return sampled_check_multi(design, N, rate=rate, quantize=quantize, max_torque=max_torque)
