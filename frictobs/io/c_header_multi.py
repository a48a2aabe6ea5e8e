"""The p-element controller as one self-contained C99 header (``static inline``, ``<math.h>`` only).

:func:`multi_c_header` prints the numbers of a
:class:`~frictobs.controller.multi.MultiDiscreteController` with round-trip precision
(``%.17g``) and its step (:func:`frictobs.controller.multi.multi_step`) in C with the same
operations in the same order: the observer's sums accumulated from 0.0 left to right, the
nonlinear Gauss-Seidel sweep over the elements with the same stopping rules
(converged when ``kappa / (1 - kappa)`` times the largest change is at most ``8 eps`` times the
largest ``|fh_i|`` of the start and the sweeps; unconverged when the changes stop contracting
beyond rounding, a stall) and the same cap (``FROBS_MAXSWEEPS``, the design's
:func:`~frictobs.controller.multi.sweep_cap`, never reached), each element's
scalar inclusion by the p = 1 solver's Newton/bisection (:func:`frictobs.controller.implicit.inclusion`,
its iteration cap and tolerances), the per-element compensation and torque limit, and the
constant mask ``FROBS_ACTUATED`` (u_i = 0 exactly and no compensation for an element without an
actuator; written only when an element has none). Compiled as
C99 without ``-ffast-math`` and without FMA contraction (``-ffp-contract=off``) it returns the
torques of :meth:`MultiDiscreteController.step` to the last bit, up to the last-bit differences
of the C library's ``exp`` and ``pow`` between machines.

The header defines (no allocation) ``frictobs_state`` (the controller's state: ``xh[N]``,
``fh[P]``, ``z[P]``, ``w[P]`` and the held torques ``u[P]``, as
:class:`~frictobs.controller.multi.MultiControllerState`), ``frictobs_reset(frictobs_state *)``
and ``int frictobs_step(frictobs_state *, const double y[FROBS_M], double u[FROBS_P])``, which
writes the p torques to hold over the next period and returns the Gauss-Seidel sweeps used,
negated when the sweeps stopped without convergence (a rounding stall). Each element's friction
is a pair of branch tables (the p = 1 header's ``_POS_``/``_NEG_`` constants, named
``FROBS_F1_POS_FS``, ...) gathered into ``FROBS_FR[FROBS_P][2][6]``. ``prefix`` renames every
name as for p = 1 (:func:`frictobs.io.c_header.c_header`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from frictobs.errors import InputError
from frictobs.io.c_header import (
    _IDENT,
    DEFAULT_PREFIX,
    _branch,
    _comment_text,
    _finish,
    _g,
    _mat,
    _shape_function,
    _vec,
    inclusion_body,
)
from frictobs.model.units import ROTARY, Units

__all__ = ["multi_c_header"]

#: The columns of a branch table, in the order of ``compensation.friction_rows``.
_COLUMNS = ("FS", "FC", "IVS", "DELTA", "FV", "RATIONAL")


def _friction_tables(ctl: Any, units: Sequence[Units]) -> list[str]:
    """Each element's two branches as constants (in its ``units``) and the (P, 2, 6) table."""
    lines = ["/* element i: positive branch (z_i > 0) and negative branch (z_i < 0), eq. (28)-(30) */"]
    rows = []
    for i, (fr, u) in enumerate(zip(ctl.frictions, units, strict=True), start=1):
        lines += [f"/* element {i} */", *_branch(f"FROBS_F{i}_POS", fr.positive, u),
                  *_branch(f"FROBS_F{i}_NEG", fr.negative, u)]  # fmt: skip
        rows.append(
            "{"
            + ", ".join(
                "{" + ", ".join(f"FROBS_F{i}_{side}_{c}" for c in _COLUMNS) + "}" for side in ("POS", "NEG")
            )
            + "}"
        )
    lines.append("/* [element][positive, negative][Fs, Fc, 1/vs, delta, Fv, rational] */")
    lines.append("static const double FROBS_FR[FROBS_P][2][6] = {" + ",\n    ".join(rows) + "};")
    return lines


def _functions() -> list[str]:
    """The branch magnitude, its slope, the scalar inclusion and the Gauss-Seidel sweep."""
    return [
        *_shape_function(),
        "",
        "/* g_b(s) and dg_b/ds of a branch table r (compensation.magnitude, magnitude_slope). */",
        "static inline double frictobs_mag_(const double r[6], double s)",
        "{",
        "    double g = r[1] + r[4] * s;",
        "    if (r[0] != r[1]) {",
        "        double uu = s * r[2];",
        "        double ud = (r[3] == 1.0) ? uu : pow(uu, r[3]);",
        "        g += (r[0] - r[1]) * frictobs_shape_(ud, r[5] != 0.0);",
        "    }",
        "    return g;",
        "}",
        "",
        "static inline double frictobs_magslope_(const double r[6], double s, double *dg)",
        "{",
        "    double g = r[1] + r[4] * s;",
        "    *dg = r[4];",
        "    if (r[0] != r[1]) {",
        "        double uu = s * r[2], ud = uu, dud = 1.0, sh, dsh;",
        "        int rational = r[5] != 0.0;",
        "        if (r[3] != 1.0) {",
        "            ud = pow(uu, r[3]);",
        "            dud = r[3] * pow(uu, r[3] - 1.0);",
        "        }",
        "        sh = frictobs_shape_(ud, rational);",
        "        dsh = rational ? -dud * sh * sh : -dud * sh;",
        "        g += (r[0] - r[1]) * sh;",
        "        *dg += (r[0] - r[1]) * dsh * r[2];",
        "    }",
        "    return g;",
        "}",
        "",
        "/* v = a - b f, f in F(v) for one element (fc its two branch tables): stick (v = 0, f = a / b)",
        " * or the root of s + b g(s) = |a| by Newton safeguarded by bisection (implicit.inclusion). */",
        "static inline double frictobs_inclusion_(const double fc[2][6], double a, double b, double ib,",
        "                                         double icr0, double icr1, double *fout)",
        "{",
        *inclusion_body(
            stick="a <= b * fc[0][0] && a >= -b * fc[1][0]",
            ib="ib",
            hi=["    hi = (aa - b * fc[br][0]) * (br == 0 ? icr0 : icr1); /* phi(hi) >= 0 */"],
            b="b",
            slope="frictobs_magslope_(fc[br], s, &dg)",
            mag="frictobs_mag_(fc[br], s)",
        ),
        "",
        "/* z = a - Wo f, f_i in F_i(z_i): nonlinear Gauss-Seidel from f (multi.solve_coupled), its",
        " * changes weighted by FROBS_WTO; returns the sweeps, negated when unconverged (the changes",
        " * stopped contracting: rounding). */",
        "static inline int frictobs_solve_(const double a[FROBS_P], double f[FROBS_P], double v[FROBS_P])",
        "{",
        "    double scale = 1e-300, prev = 0.0;",
        "    int it, i, j, noisy = 0;",
        "    for (i = 0; i < FROBS_P; ++i)",
        "        if (FROBS_WTO[i] * fabs(f[i]) > scale) scale = FROBS_WTO[i] * fabs(f[i]);",
        "    for (it = 1; it <= FROBS_MAXSWEEPS; ++it) {",
        "        double delta = 0.0;",
        "        for (i = 0; i < FROBS_P; ++i) {",
        "            double ai = a[i], fi, vi, d;",
        "            for (j = 0; j < FROBS_P; ++j)",
        "                if (j != i) ai -= FROBS_WO[i][j] * f[j];",
        "            vi = frictobs_inclusion_(FROBS_FR[i], ai, FROBS_WO[i][i], FROBS_IWO[i],",
        "                                     FROBS_ICRO[i][0], FROBS_ICRO[i][1], &fi);",
        "            d = FROBS_WTO[i] * fabs(fi - f[i]);",
        "            if (d > delta) delta = d;",
        "            if (FROBS_WTO[i] * fabs(fi) > scale) scale = FROBS_WTO[i] * fabs(fi);",
        "            f[i] = fi;",
        "            v[i] = vi;",
        "        }",
        "        if (FROBS_KFAC * delta <= 8.0 * 2.220446049250313e-16 * scale) return it;",
        "        if (it > 1 && delta > FROBS_KAPPA * prev) { /* not contracting: rounding, at most twice */",
        "            if (noisy == FROBS_NOISE_SWEEPS || delta > prev + 16.0 * 2.220446049250313e-16 * scale)",
        "                return -it;",
        "            ++noisy;",
        "        }",
        "        prev = delta;",
        "    }",
        "    return -FROBS_MAXSWEEPS;",
        "}",
    ]


def _step(ctl: Any, force: str = "N m", tracking: bool = False) -> list[str]:
    limited = ctl.max_torque is not None
    ref_args = "const double xr[FROBS_N], const double uff[FROBS_P], " if tracking else ""
    rho = (
        [
            "    for (i = 0; i < FROBS_P; ++i) { /* reference torques rho = uff - N xr (summed from 0) */",
            "        double acc = 0.0;",
            "        for (j = 0; j < FROBS_N; ++j) acc += FROBS_NF[i][j] * xr[j];",
            "        rho[i] = uff[i] - acc;",
            "    }",
        ]
        if tracking
        else []
    )
    sat = (
        [
            "        if (ud > FROBS_U_HI[i]) ud = FROBS_U_HI[i]; /* the drive's limit: the applied torque */",
            "        else if (ud < FROBS_U_LO[i]) ud = FROBS_U_LO[i];",
        ]
        if limited
        else []
    )
    unactuated = (
        [
            "        if (!FROBS_ACTUATED[i]) { /* no actuator: u_i = 0 exactly, no compensation */",
            "            s->w[i] = 0.0;",
            "            s->u[i] = 0.0;",
            "            u[i] = 0.0;",
            "            continue;",
            "        }",
        ]
        if not all(ctl.actuated)
        else []
    )
    return [
        "static inline void frictobs_reset(frictobs_state *s)",
        "{",
        "    int j;",
        "    for (j = 0; j < FROBS_N; ++j) s->xh[j] = FROBS_XH0[j];",
        "    for (j = 0; j < FROBS_P; ++j) s->fh[j] = s->z[j] = s->w[j] = s->u[j] = 0.0;",
        "}",
        "",
        "/* One sample: y measured now; the observer steps to now (backward Euler with y and the held",
        f" * torques); writes the p torques u [{force}] to hold over the next period, returns the sweeps. */",
        "static inline int frictobs_step(frictobs_state *s, const double y[FROBS_M], "
        + f"{ref_args}double u[FROBS_P])",
        "{",
        "    double ro[FROBS_N], ao[FROBS_P]" + (", rho[FROBS_P];" if tracking else ";"),
        "    int i, j, io, it;",
        *rho,
        "    for (j = 0; j < FROBS_N; ++j) {",
        "        double acc = 0.0;",
        "        for (i = 0; i < FROBS_N; ++i) acc += FROBS_GO[j][i] * s->xh[i];",
        "        for (i = 0; i < FROBS_P; ++i) acc += FROBS_GBO[j][i] * s->u[i];",
        "        for (io = 0; io < FROBS_M; ++io) acc += FROBS_GLO[j][io] * y[io];",
        "        ro[j] = acc;",
        "    }",
        "    for (i = 0; i < FROBS_P; ++i) {",
        "        double acc = 0.0;",
        "        for (j = 0; j < FROBS_N; ++j) acc += FROBS_H[i][j] * ro[j];",
        "        for (io = 0; io < FROBS_M; ++io) acc += FROBS_K[i][io] * y[io];",
        "        ao[i] = acc;",
        "    }",
        "    it = frictobs_solve_(ao, s->fh, s->z);",
        "    for (j = 0; j < FROBS_N; ++j) {",
        "        double acc = ro[j];",
        "        for (i = 0; i < FROBS_P; ++i) acc -= FROBS_GBO[j][i] * s->fh[i];",
        "        s->xh[j] = acc;",
        "    }",
        "    for (i = 0; i < FROBS_P; ++i) {",
        "        double acc = 0.0, ud;",
        *unactuated,
        "        if (FROBS_COMPENSATION) {",
        "            if (s->z[i] != 0.0) {",
        "                s->w[i] = s->fh[i];",
        "            } else { /* stuck: towards fh_i at the rate theta, within [-Fs-_i, Fs+_i] */",
        "                double wi = s->w[i] + FROBS_THETA * (s->fh[i] - s->w[i]);",
        "                wi = -FROBS_FR[i][1][0] > wi ? -FROBS_FR[i][1][0] : wi; /* max(wi, -Fs-) */",
        "                s->w[i] = FROBS_FR[i][0][0] < wi ? FROBS_FR[i][0][0] : wi; /* min(wi, Fs+) */",
        "            }",
        "        }",
        "        for (j = 0; j < FROBS_N; ++j) acc += FROBS_NF[i][j] * s->xh[j];",
        *(["        acc += rho[i]; /* u = (N xh + rho) + w: N (xh - xr) + uff + w */"] if tracking else []),
        "        ud = acc + (FROBS_COMPENSATION ? s->w[i] : 0.0);",
        *sat,
        "        s->u[i] = ud;",
        "        u[i] = ud;",
        "    }",
        "    return it;",
        "}",
    ]


def multi_c_header(
    ctl: Any,
    *,
    summary: str = "",
    prefix: str = DEFAULT_PREFIX,
    units: Sequence[Units] | None = None,
    tracking: bool = False,
) -> str:
    """The C99 header of the p-element controller ``ctl`` (module docstring).

    Parameters
    ----------
    ctl : MultiDiscreteController
        The controller (:func:`frictobs.controller.multi.multi_discrete_controller`).
    summary : str
        A comment block of what the certificate covers (:func:`frictobs.io.export_multi.multi_summary_lines`),
        reduced, as the plant's name, to the characters a C comment keeps as they are.
    prefix : str
        Names what the header defines (``prefix_step``, ``PREFIX_GO``, ...); refused when one of
        them is reserved by the C standard or POSIX (as for p = 1).
    units : sequence of Units, optional
        Each element's units (:attr:`MultiPlant.element_units`), which the comments give the
        friction constants, torques (forces) and friction arguments; default rotary (N m, rad/s).
    tracking : bool
        The step takes a reference sample: ``frictobs_step(s, y, xr, uff, u)`` with the reference
        state ``xr[N]`` and the feedforward ``uff[P]`` (:mod:`frictobs.controller.multi_tracking`),
        ``u = (N xh + rho) + w``, ``rho = uff - N xr``: the operations of
        :meth:`MultiDiscreteController.step` with ``reference=(xr, uff)``.
    """
    from frictobs.controller.implicit import INCLUSION_MAXIT
    from frictobs.controller.multi import NOISE_SWEEPS, MultiDiscreteController

    if not isinstance(ctl, MultiDiscreteController):
        raise InputError(f"multi_c_header needs a MultiDiscreteController, received {type(ctl).__name__}")
    if not isinstance(tracking, bool):
        raise InputError(f"`tracking` must be True or False, received {tracking!r}")
    if not isinstance(prefix, str) or not _IDENT.fullmatch(prefix):
        raise InputError(
            f"the C prefix must be a letter followed by up to 30 letters, digits or '_', received "
            f"{prefix!r} (e.g. axis1)"
        )
    iwo, icro, wto, kfac = ctl.kernel_arguments()[6:10]
    units = tuple(units) if units is not None else (ROTARY,) * ctl.p
    if len(units) != ctl.p:
        raise InputError(f"units must hold one Units per element ({ctl.p}), received {len(units)}")
    forces, velocities = {u.force for u in units}, {u.velocity for u in units}
    force = forces.pop() if len(forces) == 1 else "N m or N"
    velocity = velocities.pop() if len(velocities) == 1 else "rad/s or m/s"
    n, p, m = ctl.n, ctl.p, ctl.m
    notes = [_comment_text(line) for line in str(summary).splitlines()]
    limits = []
    if ctl.max_torque is not None:
        limits = [
            f"static const double FROBS_U_LO[{p}] = {_vec([lo for lo, _ in ctl.max_torque])};  "
            f"/* torque limits [{force}] */",
            f"static const double FROBS_U_HI[{p}] = {_vec([hi for _, hi in ctl.max_torque])};",
        ]
    mask = []
    if not all(ctl.actuated):  # a fully actuated controller's header is that of every element driven
        flags = ", ".join("1" if a else "0" for a in ctl.actuated)
        mask = [f"static const int FROBS_ACTUATED[{p}] = {{{flags}}};  /* 0: no actuator (u_i = 0) */"]
    out = [
        "/* frictobs discrete-time observer-based friction compensator, p friction elements, implicit",
        " * scheme, generated.",
        f" * plant: {_comment_text(ctl.name)}",
        f" * rate {_g(ctl.rate)} Hz (Ts = {_g(ctl.Ts)} s), n = {n} states, p = {p} friction elements, "
        f"m = {m} output(s).",
        " * Per sample: r = Go xh + GBo u_prev + GLo y, a = H r + K y; z = a - Wo fh with fh_i in F_i(z_i)",
        " * by Gauss-Seidel over the elements (each: stick, z_i = 0, or the root of s + b g(s) = |a_i'|);",
        " * xh = r - GBo fh; w_i = fh_i while sliding, while stuck w_i = clip(w_i + theta (fh_i - w_i));",
        " * u_i = N_i xh + w_i (within the limits)"
        + ("; tracking: u_i = (N_i xh + rho_i) + w_i, rho = uff - N xr." if tracking else ".")
        + " The operations are those of frictobs' step, in the",
        " * same order: compile as C99 without -ffast-math and without FMA contraction",
        " * (-ffp-contract=off) to keep them so.",
        *[f" * {line}".rstrip() for line in notes],
        " */",
        "#ifndef FROBS_CONTROLLER_H",
        "#define FROBS_CONTROLLER_H",
        "",
        "#include <math.h>",
        "",
        f"#define FROBS_N {n}",
        f"#define FROBS_P {p}",
        f"#define FROBS_M {m}",
        f"#define FROBS_RATE {_g(ctl.rate)}  /* [Hz] */",
        f"#define FROBS_COMPENSATION {1 if ctl.compensation else 0}  /* 1: w as certified, 0: none */",
        f"#define FROBS_THETA {_g(ctl.theta)}  /* stuck compensation's step, min(1, Ts omega) */",
        f"#define FROBS_KAPPA {_g(ctl.kappa)}  /* the sweep's contraction factor, < 1 */",
        f"#define FROBS_KFAC {_g(kfac)}  /* kappa / (1 - kappa) */",
        f"#define FROBS_MAXIT {INCLUSION_MAXIT}  /* Newton/bisection steps per scalar inclusion */",
        f"#define FROBS_MAXSWEEPS {ctl.sweep_cap}  /* sweeps at most (multi.sweep_cap: never reached) */",
        f"#define FROBS_NOISE_SWEEPS {NOISE_SWEEPS}  /* non-contracting sweeps allowed (rounding) */",
        "#define FROBS_SIXTH " + _g(1.0 / 6.0),
        "",
        *_friction_tables(ctl, units),
        "",
        "/* Go = (I - Ts (A - L C))^-1, GBo = Ts Go B, GLo = Ts Go L, H = E - K C, Wo = H GBo */",
        f"static const double FROBS_GO[{n}][{n}] = {_mat(ctl.Go.tolist())};",
        f"static const double FROBS_GBO[{n}][{p}] = {_mat(ctl.GBo.tolist())};",
        f"static const double FROBS_GLO[{n}][{m}] = {_mat(ctl.GLo.tolist())};",
        f"static const double FROBS_H[{p}][{n}] = {_mat(ctl.H.tolist())};",
        f"static const double FROBS_K[{p}][{m}] = {_mat(ctl.K.tolist())};",
        f"static const double FROBS_WO[{p}][{p}] = {_mat(ctl.Wo.tolist())};",
        f"static const double FROBS_NF[{p}][{n}] = {_mat(ctl.N.tolist())};",
        f"static const double FROBS_XH0[{n}] = {_vec(ctl.xh0)};",
        *mask,
        f"static const double FROBS_IWO[{p}] = {_vec(iwo)};  /* 1 / Wo_ii */",
        f"static const double FROBS_ICRO[{p}][2] = {_mat(icro.tolist())};  /* 1 / (1 + Wo_ii lambda_b) */",
        f"static const double FROBS_WTO[{p}] = {_vec(wto)};  /* the sweep's norm weights (powers of 2) */",
        *limits,
        "",
        "typedef struct {",
        "    double xh[FROBS_N]; /* observer state */",
        f"    double fh[FROBS_P]; /* friction estimate (the next sweep's start) [{force}] */",
        f"    double z[FROBS_P]; /* its argument [{velocity}] */",
        f"    double w[FROBS_P]; /* compensation [{force}] */",
        f"    double u[FROBS_P]; /* torques held over the current period [{force}] */",
        "} frictobs_state;",
        "",
        *_functions(),
        "",
        *_step(ctl, force, tracking),
        "",
        "#endif /* FROBS_CONTROLLER_H */",
        "",
    ]
    return _finish(out, prefix)
