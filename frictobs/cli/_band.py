"""``synthesize --from-fit``: the friction band of a fit, the design at its worst slope, the
proven mismatch bounds, the compensation that minimises them, and the band sweep."""

from __future__ import annotations

import argparse
from typing import Any

from frictobs.cli._common import finite_float, positive_int
from frictobs.model.units import units_of

__all__ = ["add_band_arguments", "band_of", "band_report_of"]


def add_band_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--from-fit", metavar="FIT.json", default=None,
        help="design for the band of friction models of a fit (`frictobs fit --json`): lambda at the band's "
        "worst slope (Theorem 1 for every model of it), the proven ultimate bounds under compensation "
        "mismatch, and the compensation that minimises them; the plant: the arm of eq. (27) with the fit's J",
    )  # fmt: skip
    band = parser.add_mutually_exclusive_group()
    band.add_argument(
        "--coverage", type=finite_float, metavar="C", default=None,
        help="the band: each parameter's interval at level C of the fit's normal law (default 0.95)",
    )  # fmt: skip
    band.add_argument(
        "--band-spread", type=finite_float, metavar="PCT", default=None,
        help="the band: each parameter of the fit within +-PCT %% of its estimate (instead of --coverage)",
    )  # fmt: skip
    parser.add_argument(
        "--band-sweep", type=positive_int, metavar="N", default=None,
        help="with --from-fit: simulate the 3 extreme corners of the band and N uniform members "
        "(continuous time) and compare their errors with the proven bounds",
    )  # fmt: skip
    parser.add_argument(
        "--band-plot", metavar="FILE.png", default=None,
        help="with --from-fit: save the proven bounds against simulated runs over the band "
        "(the bounds are also given in counts of --quantize, default 20000, which needs no --rate here)",
    )  # fmt: skip


def band_of(args: argparse.Namespace):
    """The band of ``--from-fit`` (None without it); refuses options that do not combine."""
    from frictobs.errors import InputError

    if args.from_fit is None:
        for flag, value in (("--coverage", args.coverage), ("--band-spread", args.band_spread),
                            ("--band-sweep", args.band_sweep), ("--band-plot", args.band_plot)):  # fmt: skip
            if value is not None:
                raise InputError(f"{flag} needs --from-fit FIT.json (the band of a fit)")
        return None
    if args.plant is not None:
        raise InputError("--from-fit builds the arm plant (eq. 27) from the fit; do not give --plant")
    if args.lam is not None:
        raise InputError("--from-fit sets lambda to the band's worst slope; do not give --lambda")
    from frictobs.identification.band import band_from_fit
    from frictobs.io.jsonio import read_json

    fit = read_json(args.from_fit, what="fit file")
    if args.band_spread is not None and not 0 < args.band_spread < 100:
        raise InputError(f"--band-spread must be a percentage in (0, 100), received {args.band_spread:g}")
    if args.coverage is not None and not 0 < args.coverage < 1:
        raise InputError(f"--coverage must be a level in (0, 1), e.g. 0.95; received {args.coverage:g}")
    spread = None if args.band_spread is None else args.band_spread / 100.0
    return band_from_fit(fit, coverage=args.coverage, spread=spread)


def lambda_note(band) -> str:
    nominal = band.element(band.nominal).sector_constant()
    return (
        "the band's worst slope: the minimum over the band of each model's minimal slope, closed form "
        "at its corner Fs hi, Fc lo, vs lo, Fv lo (exact, monotone in the parameters); "
        f"the estimate's: {nominal:.6g}"
    )


class BandReport:
    """What ``--from-fit`` adds to the summary and the JSON."""

    def __init__(self, band, bound, candidates, sweep, simulated=None) -> None:
        self.band, self.bound, self.candidates, self.sweep = band, bound, candidates, sweep
        self.simulated = simulated or []  # (label, BandSweep) per candidate compensation

    def lines(self) -> list[str]:
        u = units_of(self.band.units)
        out = self.band.lines() + self.bound.lines()
        cells = [
            f"{label}: {b.position_error:.3g}" if b.proven else f"{label}: none"
            for label, b in self.candidates
        ]
        out.append(
            f"  compensate   proven bound of |y| [{u.position}] per compensation c F_hat ("
            + ", ".join(cells)
            + f"): smallest with {self.best_label} (the bounds above; proven, not simulated)"
        )
        if self.sweep is not None:
            out += self.sweep.lines()
        if self.simulated:
            best = min(self.simulated, key=lambda x: x[1].worst_position)[0]
            cells = [
                f"{label}: {sw.worst_position:.3g}" + (f" ({sw.hunting} in a cycle)" if sw.hunting else "")
                for label, sw in self.simulated
            ]
            out.append(
                f"  compensate   worst simulated |y| [{u.position}] over the same band members per "
                "compensation (" + ", ".join(cells) + f"): smallest with {best} (simulated, not proven)"
            )
        return out

    @property
    def best_label(self) -> str:
        return next(label for label, b in self.candidates if b is self.bound)

    def to_dict(self) -> dict[str, Any]:
        lam, corner = self.band.worst_slope()
        out: dict[str, Any] = {
            "band": {**self.band.to_dict(), "lambda": lam, "lambda_corner": corner.to_dict(),
                     "lambda_method": "closed form at the corner (Fs hi, Fc lo, vs lo, Fv lo), exact by "
                                      "monotonicity in the parameters"},
            "mismatch_bound": self.bound.to_dict(),
            "compensation_choice": {
                "best": self.best_label,
                "candidates": [{"compensation": label, "position_error": b.position_error,
                                "observer_error": b.observer_error, "d": b.level.d, "eps": b.level.eps}
                               for label, b in self.candidates],
                "proven": True,
            },
        }  # fmt: skip
        if self.sweep is not None:
            out["band_sweep"] = self.sweep.to_dict()
        if self.simulated:
            out["compensation_choice"]["simulated"] = [
                {"compensation": label, "worst_position": sw.worst_position,
                 "worst_observer": sw.worst_observer, "limit_cycles": sw.hunting}
                for label, sw in self.simulated
            ]  # fmt: skip
            out["compensation_choice"]["best_simulated"] = min(
                self.simulated, key=lambda x: x[1].worst_position
            )[0]
        return out


def band_report_of(design, band, args: argparse.Namespace) -> BandReport:
    """The bounds for ``design`` over ``band``, the best compensation and (``--band-sweep``) the sweep."""
    from frictobs.analysis.mismatch import best_compensation

    bound, candidates = best_compensation(design, band, quantize=args.quantize, gear_ratio=args.gear_ratio)
    sweep = None
    if args.band_sweep is not None:
        from frictobs.analysis.band_sweep import band_sweep

        start = {"x0": getattr(args, "x0", None), "xhat0": getattr(args, "xhat0", None)}
        sweep = band_sweep(design, band, bound, count=args.band_sweep, **start)
        simulated = [
            (label, sweep if b is bound else band_sweep(design, band, b, count=args.band_sweep, **start))
            for label, b in candidates
        ]
        return BandReport(band, bound, candidates, sweep, simulated)
    return BandReport(band, bound, candidates, sweep)
