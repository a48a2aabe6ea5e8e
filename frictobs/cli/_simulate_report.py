"""Output of `frictobs simulate`: the text and JSON reports, and the files (CSV, figures)."""

from __future__ import annotations

import argparse
from typing import Any

from frictobs.io.atomic import commit_outputs
from frictobs.model.units import units_of
from frictobs.simulation.text import num, nums

__all__ = ["REMEDY_SCOPE", "json_report", "text_report", "write_outputs"]

#: What a remedy does to the certificate (text and JSON).
REMEDY_SCOPE = (
    "outside Theorem 1: with a gain c < 1 or a dead-zone the compensation is not F(v_hat) of the "
    "plant's friction, so the certificate and the eq. (15) envelope do not apply to this run"
)


def write_outputs(args: argparse.Namespace, result: Any, other: Any, velocity_only: Any = None) -> None:
    """Write --csv, --plot and --envelope-plot (each atomically) after the runs (a run with a
    reference: the tracking figure of every run)."""
    if args.csv is not None:
        result.write_csv(args.csv)
    if args.plot is not None and result.x_ref is not None:
        from frictobs.plotting.simulation import plot_tracking

        plot_tracking([r for r in (result, other, velocity_only) if r is not None], path=args.plot)
    elif args.plot is not None:
        from frictobs.plotting.simulation import plot_response

        plot_response(result, other, path=args.plot)
    if args.envelope_plot is not None:
        from frictobs.plotting.simulation import plot_envelope

        plot_envelope(result, path=args.envelope_plot)
    commit_outputs()  # --csv, --plot and --envelope-plot in place together, or none


def _mode(s: Any) -> str:
    y = units_of(s.units).position
    if s.rate is None:
        mode = "continuous time"
    else:
        mode = f"sampled at {num(s.rate)} Hz, {s.scheme} scheme ({s.substeps} plant steps/sample)"
    if s.quantum > 0:
        mode += f", quantum {num(s.quantum)} {y}"
    if s.noise > 0:
        mode += f", noise {num(s.noise)} {y} (seed {s.seed})"
    return mode


def _duration(s: Any) -> str:
    text = f"T = {num(s.T, '.6g')} s"
    if abs(s.T - s.T_requested) > 1e-12 * s.T:
        unit = "samples" if s.rate else "steps"
        text += f" (requested {num(s.T_requested, '.6g')} s; a whole number of {unit})"
    return text


def _certificate(s: Any) -> str:
    if s.load_state:
        return (
            "none: the observer with a load state is outside Theorem 1 (no KYP certificate exists for it, "
            "frictobs synthesize --estimate-load says why); simulated only"
        )
    if s.certified is None:
        return "none (gains given, not a design; `frictobs verify` decides Theorem 1 for them)"
    if s.certified:
        return "design re-checked independently of the solver: passed"
    return s.uncertified


def _run_name(r: Any) -> str:
    if r.setup.feedback == "difference":
        return "velocity-feedback-only (backward difference, same N)"
    return f"{'with' if r.setup.compensation else 'without'} compensation"


def _tracking_line(r: Any) -> str:
    t, u = r.metrics.tracking, units_of(r.setup.units)
    rev = "" if t.reversal_error is None else f", at reversals {num(t.reversal_error, '.3e')} {u.position}"
    return (
        f"  compared     {_run_name(r)}: tracking error max / RMS {num(t.max_error, '.3e')} / "
        f"{num(t.rms_error, '.3e')} {u.position}{rev}, stuck {num(t.stuck_time)} s, "
        f"peak {u.force_noun} {num(r.metrics.peak_torque)} {u.force}"
    )


def text_report(args: argparse.Namespace, result: Any, other: Any, velocity_only: Any = None) -> str:
    s, m = result.setup, result.metrics
    u = units_of(s.units)
    lines = [
        f"frictobs simulate: {s.plant}, {_run_name(result)}",
        f"  set-up       {_duration(s)}, dt = {num(s.dt)} s, {_mode(s)}",
        f"  gains        k = {nums(s.k)}   L = {nums(s.L)}   N = {nums(s.N)}",
        f"  initial      x0 = {nums(s.x0)}   xhat0 = {nums(s.xhat0)}",
        f"  certificate  {_certificate(s)}",
    ]
    if s.load_torque != 0.0 or s.load_state:
        how = (
            f"estimated by the observer's load state (u = N xh - d_hat + eq. 11), d_hat(T) = "
            f"{num(result.xhat[-1, -1], '.6g')} {u.force}"
            if s.load_state
            else "the controller does not estimate it"
        )
        lines.append(
            f"  load         d = {num(s.load_torque)} {u.force}, constant, through B "
            f"(x' = A x + B (u + d) - B F(E x)); {how}"
        )
    if s.compensation and (s.compensation_gain != 1.0 or s.deadzone > 0):
        parts = [f"compensation gain c = {num(s.compensation_gain)}"] if s.compensation_gain != 1.0 else []
        if s.deadzone > 0:
            parts.append(f"velocity dead-zone V = {num(s.deadzone)} {u.velocity}")
        lines.append(f"  remedies     {', '.join(parts)} ({REMEDY_SCOPE})")
    if s.record_every > 1:
        lines.append(
            f"  recording    one sample in {s.record_every} (recording budget, --max-samples); "
            "the metrics use every step"
        )
    lines += ["  " + line for line in m.summary(units=u).splitlines()]
    if m.diverged:
        lines.append(
            f"  divergence   |[x; xh]|_inf left the bound {num(s.divergence_bound)} (1e6 times the initial "
            "scale: the larger of |[x0; xh0]| and the static friction's displacement through the loop)"
        )
    if result.metrics.tracking is not None:
        lines += [_tracking_line(r) for r in (other, velocity_only) if r is not None]
        lines.append(
            "  tracking     the observer error e = x - xh does not depend on the reference (eq. 13 has "
            "no u); the tracking errors are simulated, not bounds"
        )
    elif other is not None:
        om = other.metrics
        lines.append(
            f"  compared     {'with' if other.setup.compensation else 'without'} compensation: "
            f"steady-state error {num(om.steady_state_error, '.3e')} {u.position}, peak / RMS {u.force_noun} "
            f"{num(om.peak_torque)} / {num(om.rms_torque)} {u.force}, "
            f"hunting {'YES' if om.hunting.hunting else 'no'}"
        )
    if m.envelope_not_checked:
        lines.append(
            "  observer envelope (eq. 15) not checked: Theorem 1 assumes continuous time, exact position "
            f"and the plant's friction in the compensator ({m.envelope_not_checked})"
        )
    for label, path in (
        ("figure", args.plot),
        ("envelope figure", args.envelope_plot),
        ("time series", args.csv),
    ):
        if path is not None:
            lines.append(f"  wrote {label} to {path}")
    return "\n".join(lines)


def json_report(args: argparse.Namespace, result: Any, other: Any, velocity_only: Any = None) -> dict:
    from frictobs.simulation.metrics import metric_units

    s, m = result.setup, result.metrics
    out: dict[str, Any] = {"compensation": s.compensation, **m.to_dict(), "setup": s.to_dict()}
    out["units"] = metric_units(s.units)
    out["certified"] = s.certified
    if s.uncertified:
        out["uncertified"] = s.uncertified
    if s.compensation and (s.compensation_gain != 1.0 or s.deadzone > 0):
        out["remedies"] = {
            "compensation_gain": s.compensation_gain,
            "deadzone": s.deadzone,
            "scope": REMEDY_SCOPE,
        }
    if other is not None:
        out["compared"] = {"compensation": other.setup.compensation, "feedback": other.setup.feedback,
                           **other.metrics.to_dict()}  # fmt: skip
    if velocity_only is not None:
        out["velocity_feedback_only"] = velocity_only.metrics.to_dict()
    if m.envelope_not_checked:
        out["envelope_not_checked"] = m.envelope_not_checked
    for key, path in (("plot", args.plot), ("envelope_plot", args.envelope_plot), ("csv", args.csv)):
        if path is not None:
            out[key] = path
    return out
