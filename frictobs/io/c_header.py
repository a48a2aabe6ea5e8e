"""The discrete controller as one self-contained C99 header (``static inline``, ``<math.h>`` only).

:func:`c_header` prints the numbers of a :class:`~frictobs.controller.discrete.DiscreteController`
with round-trip precision (``%.17g``) and the step of :meth:`DiscreteController.step` in C, with
the same operations in the same order (sums accumulated left to right from 0.0, the Stribeck
shape by the simulator's formula: ``exp(-u)``, its Taylor polynomial below 1e-4, or
``1 / (1 + u)``), so that a C99 compiler that neither contracts ``a * b + c`` into a fused
multiply-add nor reassociates sums (``-std=c99`` without ``-ffast-math``; ``-ffp-contract=off``
where the default differs) returns the torque of ``step`` to the last bit, up to the last-bit
differences of the C library's ``exp`` and ``pow`` between machines.

The header defines ``frictobs_state`` (the observer state, no allocation),
``frictobs_reset(frictobs_state *)`` and ``double frictobs_step(frictobs_state *, double y)``
(for m > 1 outputs ``const double y[FROBS_M]``). With ``prefix="axis1"`` every name the header
defines is ``axis1_...`` (functions, types) or ``AXIS1_...`` (macros, constants, the include
guard) instead, so that several controllers can live in one translation unit.

A tracking controller (``DiscreteController.tracking``, :mod:`frictobs.controller.tracking`)
has ``double frictobs_step(frictobs_state *, double y, const double xr[FROBS_N], double uff)``:
the sample's reference state x_r and feedforward torque u_ff; the step forms
``rho = uff - N xr`` (summed as the Python step) and adds it to ``N xh``, and the ZOH observer
is fed ``GAMB (rho + sat(u) - u)``.
"""

from __future__ import annotations

import math
import re

from frictobs.controller.discrete import DiscreteController
from frictobs.errors import InputError
from frictobs.model.units import ROTARY, Units, units_of

__all__ = ["DEFAULT_PREFIX", "c_header"]

#: The prefix of the names the header defines (``frictobs_step``, ``FROBS_PHI``, ...).
DEFAULT_PREFIX = "frictobs"
_IDENT = re.compile(r"[A-Za-z][A-Za-z0-9_]{0,30}")


#: What a string keeps when it goes into the header's comments (the plant's name, the certificate
#: summary): printable ASCII without the backslash (``\`` + newline splices lines before comments
#: end), ``?`` (the trigraph ``??/`` is a backslash in C99) and ``*`` (``*/`` ends the comment,
#: ``/*`` in it is a warning); control characters (newlines) and non-ASCII are not kept either.
#: Every other character becomes ``_``.
_COMMENT_UNSAFE = re.compile(r"[^ !\"#$%&'()+,\-./0-9:;<=>@A-Z\[\]^_`a-z{|}~]")

#: Names reserved for the implementation or a standard header (C99 7.1.3 and 7.26, POSIX.1
#: 2.2.2), which the header must not define: (pattern, where it is reserved). M_E of --prefix M,
#: for instance, is <math.h>'s constant e under _GNU_SOURCE, _XOPEN_SOURCE or _DEFAULT_SOURCE.
RESERVED_NAMES: tuple[tuple[str, str], ...] = (
    (r"_[A-Z_].*", "the implementation (C99 7.1.3: an underscore and a capital or an underscore)"),
    (r"M_.*", "<math.h> (POSIX: the M_ constants, M_E, M_PI, M_LN2, ...)"),
    (r"FP_[A-Z].*", "<math.h> (C99 7.12: FP_NAN, FP_INFINITE, ...)"),
    (r"MATH_ERR.*|math_errhandling", "<math.h> (C99 7.12)"),
    (r"(DBL|FLT|LDBL)_.*", "<float.h> (POSIX: DBL_, FLT_, LDBL_)"),
    (r"E[0-9A-Z].*", "<errno.h> (C99 7.26.3: E and a digit or a capital)"),
    (r"(is|to)[a-z].*", "<ctype.h> (C99 7.26.2)"),
    (r"LC_[A-Z].*", "<locale.h> (C99 7.26.5)"),
    (r"SIG_?[A-Z].*", "<signal.h> (C99 7.26.9)"),
    (r"(str|mem|wcs)[a-z].*", "<string.h> and <stdlib.h> (C99 7.26.10, 7.26.11)"),
    (r"U?INT[A-Z0-9_]*_(MAX|MIN|C)", "<stdint.h> (C99 7.26.8)"),
    (r"(PRI|SCN)[a-zX].*", "<inttypes.h> (C99 7.26.4)"),
    (r"FE_[A-Z].*", "<fenv.h> (C99 7.6)"),
    (r".*_t", "POSIX (the _t suffix, every header)"),
)
_RESERVED = tuple((re.compile(p), where) for p, where in RESERVED_NAMES)


def _comment_text(text: str) -> str:
    """``text`` reduced to the characters a C comment keeps as they are (:data:`_COMMENT_UNSAFE`)."""
    return _COMMENT_UNSAFE.sub("_", str(text))


def _check_names(header: str, prefix: str) -> None:
    """Refuse a prefix under which a name the header defines is reserved (:data:`RESERVED_NAMES`)."""
    upper = "FROBS" if prefix == DEFAULT_PREFIX else prefix.upper()
    pattern = rf"\b(?:{re.escape(prefix)}|{re.escape(upper)})_\w*"
    for name in sorted(set(re.findall(pattern, header))):
        for rx, where in _RESERVED:
            if rx.fullmatch(name):
                raise InputError(
                    f"prefix {prefix!r} gives the C name {name}, reserved by {where}: a standard "
                    "header may define it and break the build; choose another prefix"
                )


def _renamed(text: str, prefix: str) -> str:
    """``text`` with the names ``frictobs_*`` and ``FROBS_*`` under ``prefix``."""
    if prefix == DEFAULT_PREFIX:
        return text
    text = re.sub(r"\bfrictobs_(?=[A-Za-z])", prefix + "_", text)
    return re.sub(r"\bFROBS_", prefix.upper() + "_", text)


def _g(x: float) -> str:
    """``x`` in C with round-trip precision (%.17g), always with a decimal point or exponent."""
    x = float(x)
    if math.isinf(x):  # 1 / vs of a subnormal vs: the kernel's value, as C99 <math.h> writes it
        return "HUGE_VAL" if x > 0 else "(-HUGE_VAL)"
    if math.isnan(x):
        raise InputError("a number of the controller is NaN: it has no C constant (check the design)")
    text = f"{x:.17g}"
    if "e" not in text and "." not in text and "n" not in text:
        text += ".0"
    return text


def _vec(values) -> str:
    return "{" + ", ".join(_g(v) for v in values) + "}"


def _mat(rows) -> str:
    return "{" + ", ".join(_vec(r) for r in rows) + "}"


def _branch(prefix: str, br, u: Units = ROTARY) -> list[str]:
    return [
        f"#define {prefix}_FS {_g(br.Fs)}  /* static level [{u.force}] */",
        f"#define {prefix}_FC {_g(br.Fc)}  /* Coulomb level [{u.force}] */",
        f"#define {prefix}_IVS {_g(1.0 / br.vs)}  /* 1 / vs, vs = {_g(br.vs)} {u.velocity} */",
        f"#define {prefix}_DELTA {_g(br.delta)}  /* shape exponent [-] */",
        f"#define {prefix}_FV {_g(br.Fv)}  /* viscous part [{u.viscous}] */",
        f"#define {prefix}_RATIONAL {0 if br.form == 'exp' else 1}  /* 0: eq. (3), 1: eq. (4) */",
    ]


def _magnitude(prefix: str, name: str) -> list[str]:
    return [
        f"static inline double {name}(double s)",
        "{",
        f"    double g = {prefix}_FC + {prefix}_FV * s;",
        f"    if ({prefix}_FS != {prefix}_FC) {{",
        f"        double uu = s * {prefix}_IVS;",
        f"        double ud = ({prefix}_DELTA == 1.0) ? uu : pow(uu, {prefix}_DELTA);",
        f"        g += ({prefix}_FS - {prefix}_FC) * frictobs_shape_(ud, {prefix}_RATIONAL);",
        "    }",
        "    return g;",
        "}",
    ]


def _friction_rows(ctl: DiscreteController) -> list[str]:
    """The compensator's two Stribeck branches as constants (both schemes' headers)."""
    return [
        "/* positive branch g+ (v > 0) and negative branch g- (v < 0), eq. (28)-(30) */",
        *_branch("FROBS_POS", ctl.friction.positive, units_of(ctl.units)),
        *_branch("FROBS_NEG", ctl.friction.negative, units_of(ctl.units)),
    ]


def _shape_function() -> list[str]:
    """The Stribeck shape of ``compensation.stribeck_shape`` (every header's; needs FROBS_SIXTH)."""
    return [
        "static inline double frictobs_shape_(double ud, int rational)",
        "{",
        "    if (rational) return 1.0 / (1.0 + ud);",
        "    if (ud < 1e-4) return 1.0 - ud * (1.0 - ud * (0.5 - ud * FROBS_SIXTH));",
        "    return exp(-ud);",
        "}",
    ]


def _friction_functions() -> list[str]:
    """The Stribeck shape and the two branch magnitudes g+(s), g-(s) (both schemes' headers)."""
    return [
        *_shape_function(),
        "",
        *_magnitude("FROBS_POS", "frictobs_gpos_"),
        "",
        *_magnitude("FROBS_NEG", "frictobs_gneg_"),
    ]


def _magnitude_slope(prefix: str, name: str) -> list[str]:
    """g and dg/ds of a branch, the operations of ``compensation.magnitude_slope`` in its order."""
    return [
        f"static inline double {name}(double s, double *dg)",
        "{",
        f"    double g = {prefix}_FC + {prefix}_FV * s;",
        f"    *dg = {prefix}_FV;",
        f"    if ({prefix}_FS != {prefix}_FC) {{",
        f"        double uu = s * {prefix}_IVS, ud = uu, dud = 1.0, sh, dsh;",
        f"        if ({prefix}_DELTA != 1.0) {{",
        f"            ud = pow(uu, {prefix}_DELTA);",
        f"            dud = {prefix}_DELTA * pow(uu, {prefix}_DELTA - 1.0);",
        "        }",
        f"        sh = frictobs_shape_(ud, {prefix}_RATIONAL);",
        f"        dsh = {prefix}_RATIONAL ? -dud * sh * sh : -dud * sh;",
        f"        g += ({prefix}_FS - {prefix}_FC) * sh;",
        f"        *dg += ({prefix}_FS - {prefix}_FC) * dsh * {prefix}_IVS;",
        "    }",
        "    return g;",
        "}",
    ]


#: The reference arguments of a tracking controller's step.
_TRACK_ARGS = ", const double xr[FROBS_N], double uff"


def _rho_lines() -> list[str]:
    """rho = uff - N xr, the reference torque (frictobs.controller.tracking.reference_torque)."""
    return ["    for (j = 0; j < FROBS_N; ++j) racc += FROBS_NF[j] * xr[j];", "    rho = uff - racc;"]


def _implicit_parts(ctl: DiscreteController, ydecl: str, yval: str) -> tuple[list[str], list[str], list[str]]:
    """(constants, state fields and reset, functions) of the implicit scheme's header."""
    from frictobs.controller.implicit import INCLUSION_MAXIT

    tr = ctl.tracking

    imp = ctl.implicit
    n, m = ctl.n, ctl.m
    ib, icr0, icr1 = ctl.implicit_constants
    consts = [
        "/* G = (I - h (A - L C))^-1 and GL = h G L row-major, GB = h G B, H = E - k C */",
        f"static const double FROBS_G[{n * n}] = {_vec(imp.G.ravel())};",
        f"static const double FROBS_GB[{n}] = {_vec(imp.GB)};",
        f"static const double FROBS_GL[{n * m}] = {_vec(imp.GL.ravel())};",
        f"static const double FROBS_H[{n}] = {_vec(imp.H)};",
        f"static const double FROBS_K[{m}] = {_vec(ctl.k)};",
        f"static const double FROBS_NF[{n}] = {_vec(ctl.N.ravel())};",
        f"static const double FROBS_XH0[{n}] = {_vec(ctl.xh0)};",
        f"#define FROBS_B {_g(imp.b)}  /* b = H GB > 0 */",
        f"#define FROBS_IB {_g(ib)}  /* 1 / b */",
        f"#define FROBS_ICR0 {_g(icr0)}  /* 1 / (1 + b lambda+) */",
        f"#define FROBS_ICR1 {_g(icr1)}  /* 1 / (1 + b lambda-) */",
        f"#define FROBS_THETA {_g(imp.theta)}  /* stuck compensation's step, min(1, h omega) */",
        f"#define FROBS_MAXIT {INCLUSION_MAXIT}",
        *_limit_defines(ctl),
    ]
    state = [
        "typedef struct {",
        "    double xh[FROBS_N]; /* observer state */",
        "    double u; /* torque held over the last period */",
        *(["    double rho; /* reference torque of the last sample, uff - N xr */"] if tr else []),
        "} frictobs_state;",
    ]
    funcs = [
        *_magnitude_slope("FROBS_POS", "frictobs_gspos_"),
        "",
        *_magnitude_slope("FROBS_NEG", "frictobs_gsneg_"),
        "",
        "/* v = a - b f, f in F(v): stick (v = 0, f = a / b) or the root of s + b g(s) = |a|. */",
        "static inline double frictobs_inclusion_(double a, double *fout)",
        "{",
        *inclusion_body(
            stick="a <= FROBS_B * FROBS_POS_FS && a >= -FROBS_B * FROBS_NEG_FS",
            ib="FROBS_IB",
            hi=[
                "    hi = (aa - FROBS_B * (br == 0 ? FROBS_POS_FS : FROBS_NEG_FS))",
                "         * (br == 0 ? FROBS_ICR0 : FROBS_ICR1); /* phi(hi) >= 0 */",
            ],
            b="FROBS_B",
            slope="br == 0 ? frictobs_gspos_(s, &dg) : frictobs_gsneg_(s, &dg)",
            mag="br == 0 ? frictobs_gpos_(s) : frictobs_gneg_(s)",
        ),
        "",
        "static inline void frictobs_reset(frictobs_state *s)",
        "{",
        "    int j;",
        "    for (j = 0; j < FROBS_N; ++j) s->xh[j] = FROBS_XH0[j];",
        "    s->u = 0.0;",
        *(["    s->rho = 0.0;"] if tr else []),
        "}",
        "",
        "/* One sample: y measured now; the observer steps to now (backward Euler with y and the held",
        f" * {units_of(ctl.units).force_noun}), returns the {units_of(ctl.units).force_noun} u "
        f"[{units_of(ctl.units).force}] to hold over the next period. */",
        *(
            [
                f"static inline double frictobs_step(frictobs_state *s, {ydecl}{_TRACK_ARGS})",
                "{",
                "    double a = 0.0, f, v, w, wp = s->u - s->rho, ulin = 0.0, u, racc = 0.0, rho;",
                "    double xn[FROBS_N];",
                "    int j, jj, io;",
                *_rho_lines(),
            ]
            if tr
            else [
                f"static inline double frictobs_step(frictobs_state *s, {ydecl})",
                "{",
                "    double a = 0.0, f, v, w, wp = s->u, ulin = 0.0, u, xn[FROBS_N];",
                "    int j, jj, io;",
            ]
        ),
        f"    for (io = 0; io < FROBS_M; ++io) a += FROBS_K[io] * {yval};",
        "    for (j = 0; j < FROBS_N; ++j) {",
        "        wp -= FROBS_NF[j] * s->xh[j];",
        "        double acc = FROBS_GB[j] * s->u;",
        "        for (jj = 0; jj < FROBS_N; ++jj) acc += FROBS_G[j * FROBS_N + jj] * s->xh[jj];",
        f"        for (io = 0; io < FROBS_M; ++io) acc += FROBS_GL[j * FROBS_M + io] * {yval};",
        "        xn[j] = acc;",
        "        a += FROBS_H[j] * acc;",
        "    }",
        "    v = frictobs_inclusion_(a, &f);",
        "    for (j = 0; j < FROBS_N; ++j) {",
        "        xn[j] = xn[j] - FROBS_GB[j] * f;",
        "        ulin += FROBS_NF[j] * xn[j];",
        "    }",
        *(["    ulin = ulin + rho;"] if tr else []),
        "    if (v == 0.0) { /* stuck: towards c f at the rate theta, within the band */",
        "        double hi = FROBS_COMP_GAIN * FROBS_POS_FS, lo = -FROBS_COMP_GAIN * FROBS_NEG_FS;",
        "        w = wp + FROBS_THETA * (FROBS_COMP_GAIN * f - wp);",
        "        if (w > hi) w = hi;",
        "        else if (w < lo) w = lo;",
        "    } else {",
        "        w = FROBS_COMP_GAIN * f;",
        "    }",
        "    u = ulin + w;",
        *_saturation_lines(ctl),
        "    for (j = 0; j < FROBS_N; ++j) s->xh[j] = xn[j];",
        "    s->u = u;",
        *(["    s->rho = rho;"] if tr else []),
        "    return u;",
        "}",
    ]
    return consts, state, funcs


def _limit_defines(ctl: DiscreteController) -> list[str]:
    """The torque limit's constants (none without a limit: the header is unchanged)."""
    if ctl.max_torque is None:
        return []
    lo, hi = ctl.max_torque
    u = units_of(ctl.units)
    return [
        f"#define FROBS_U_LO ({_g(lo)})  /* {u.force_noun} limit [{u.force}] */",
        f"#define FROBS_U_HI {_g(hi)}",
    ]


def _saturation_lines(ctl: DiscreteController) -> list[str]:
    """u = min(max(u, lo), hi) as frictobs.controller.saturation.saturate (none without a limit)."""
    if ctl.max_torque is None:
        return []
    return ["    if (u > FROBS_U_HI) u = FROBS_U_HI; /* the drive's limit: the applied torque */",
            "    else if (u < FROBS_U_LO) u = FROBS_U_LO;"]  # fmt: skip


def c_header(ctl: DiscreteController, *, summary: str = "", prefix: str = DEFAULT_PREFIX) -> str:
    """The C99 header of ``ctl`` (module docstring).

    Parameters
    ----------
    ctl : DiscreteController
        The controller.
    summary : str
        A comment block of what the certificate covers. It and the plant's name are reduced to
        the characters a C comment keeps as they are (printable ASCII without ``\\``, ``?``
        and ``*``; others become ``_``), so that no name can end the comment or splice a line.
    prefix : str
        Names what the header defines (``prefix_step``, ``PREFIX_PHI``, ...); refused when one
        of them is reserved by the C standard or POSIX (:data:`RESERVED_NAMES`, e.g. ``M``,
        whose ``M_E`` is <math.h>'s).
    """
    if not isinstance(ctl, DiscreteController):
        raise InputError(f"c_header needs a DiscreteController, received {type(ctl).__name__}")
    if not isinstance(prefix, str) or not _IDENT.fullmatch(prefix):
        raise InputError(
            f"the C prefix must be a letter followed by up to 30 letters, digits or '_', received "
            f"{prefix!r} (e.g. axis1)"
        )
    n, m = ctl.n, ctl.m
    ydecl = "double y" if m == 1 else "const double y[FROBS_M]"
    yval = "y" if m == 1 else "y[io]"
    notes = [_comment_text(line) for line in str(summary).splitlines()]
    if ctl.implicit is not None:
        return _finish(_implicit_header(ctl, notes, ydecl, yval), prefix)
    limited = ctl.max_torque is not None
    tr = ctl.tracking
    fed = limited or tr  # GAMB in the header
    if tr:
        decl = "    double ulin = 0.0, vh = 0.0, w, u, ud, racc = 0.0, rho, xn[FROBS_N];"
        sig = f"static inline double frictobs_step(frictobs_state *s, {ydecl}{_TRACK_ARGS})"
        feed = [
            "        xn[j] = acc + FROBS_GAMB[j] * (((u == ud || u != u) ? 0.0 : u - ud) + rho); /* fed */"
        ]
    else:
        decl = (
            "    double ulin = 0.0, vh = 0.0, w, u, ud, xn[FROBS_N];"
            if limited
            else "    double ulin = 0.0, vh = 0.0, w, u, xn[FROBS_N];"
        )
        sig = f"static inline double frictobs_step(frictobs_state *s, {ydecl})"
        feed = (
            ["        if (u != ud) xn[j] = acc + FROBS_GAMB[j] * (u - ud); /* fed the applied torque */"]
            if limited
            else []
        )
    out = [
        "/* frictobs discrete-time observer-based friction compensator (eq. 10-12), generated.",
        f" * plant: {_comment_text(ctl.name)}",
        f" * rate {_g(ctl.rate)} Hz (Ts = {_g(ctl.Ts)} s), n = {n} states, m = {m} output(s).",
        " * Per sample: u_lin = N xh, z = E xh + k (y - C xh), u = u_lin + c F(z) with F of eq. (11)",
        " * (at z = 0 (or |z| < DEADZONE): min(max(u_lin, -Fs-), Fs+)), then xh = PHI xh + GAM y.",
        " * The operations are those of frictobs' step, in the same order: compile as C99 without",
        " * -ffast-math and without FMA contraction (-ffp-contract=off) to keep them so.",
        *[f" * {line}".rstrip() for line in notes],
        " */",
        "#ifndef FROBS_CONTROLLER_H",
        "#define FROBS_CONTROLLER_H",
        "",
        "#include <math.h>",
        "",
        f"#define FROBS_N {n}",
        f"#define FROBS_M {m}",
        f"#define FROBS_RATE {_g(ctl.rate)}  /* [Hz] */",
        f"#define FROBS_COMP_GAIN {_g(ctl.compensation_gain)}  /* c, 1: eq. (11) as certified */",
        f"#define FROBS_DEADZONE {_g(ctl.deadzone)}  /* [{units_of(ctl.units).velocity}], 0: none */",
        "#define FROBS_SIXTH " + _g(1.0 / 6.0),
        "",
        *_friction_rows(ctl),
        "",
        f"static const double FROBS_PHI[{n}][{n}] = {_mat(ctl.Phi.tolist())};",
        f"static const double FROBS_GAM[{n}][{m}] = {_mat(ctl.Gam.tolist())};",
        f"static const double FROBS_C[{m}][{n}] = {_mat(ctl.C.tolist())};",
        f"static const double FROBS_E[{n}] = {_vec(ctl.E.ravel())};",
        f"static const double FROBS_K[{m}] = {_vec(ctl.k)};",
        f"static const double FROBS_NF[{n}] = {_vec(ctl.N.ravel())};",
        f"static const double FROBS_XH0[{n}] = {_vec(ctl.xh0)};",
        *(
            [f"static const double FROBS_GAMB[{n}] = {_vec(ctl.GamB)};  /* observer input through B */"]
            if fed
            else []
        ),
        *_limit_defines(ctl),
        "",
        "typedef struct {",
        "    double xh[FROBS_N]; /* observer state xh_k */",
        "} frictobs_state;",
        "",
        *_friction_functions(),
        "",
        "static inline void frictobs_reset(frictobs_state *s)",
        "{",
        "    int j;",
        "    for (j = 0; j < FROBS_N; ++j) s->xh[j] = FROBS_XH0[j];",
        "}",
        "",
        f"/* One sample: y measured now, returns the {units_of(ctl.units).force_noun} u "
        f"[{units_of(ctl.units).force}] to hold over the next period. */",
        sig,
        "{",
        decl,
        "    int j, jj, io;",
        *(_rho_lines() if tr else []),
        "    for (j = 0; j < FROBS_N; ++j) ulin += FROBS_NF[j] * s->xh[j];",
        *(["    ulin = ulin + rho;"] if tr else []),
        "    for (j = 0; j < FROBS_N; ++j) vh += FROBS_E[j] * s->xh[j];",
        "    for (io = 0; io < FROBS_M; ++io) {",
        "        double cx = 0.0;",
        "        for (j = 0; j < FROBS_N; ++j) cx += FROBS_C[io][j] * s->xh[j];",
        f"        vh += FROBS_K[io] * ({yval} - cx);",
        "    }",
        "    if (vh == 0.0 || fabs(vh) < FROBS_DEADZONE) {",
        "        w = ulin < -FROBS_NEG_FS ? -FROBS_NEG_FS : ulin; /* max(ulin, -Fs-) */",
        "        w = FROBS_POS_FS < w ? FROBS_POS_FS : w; /* min(w, Fs+) */",
        "    } else if (vh > 0.0) {",
        "        w = frictobs_gpos_(vh);",
        "    } else {",
        "        w = -frictobs_gneg_(-vh);",
        "    }",
        "    w *= FROBS_COMP_GAIN;",
        "    u = ulin + w;",
        *(["    ud = u;"] if fed else []),
        *_saturation_lines(ctl),
        "    for (j = 0; j < FROBS_N; ++j) {",
        "        double acc = 0.0;",
        "        for (jj = 0; jj < FROBS_N; ++jj) acc += FROBS_PHI[j][jj] * s->xh[jj];",
        f"        for (io = 0; io < FROBS_M; ++io) acc += FROBS_GAM[j][io] * {yval};",
        "        xn[j] = acc;",
        *feed,
        "    }",
        "    for (j = 0; j < FROBS_N; ++j) s->xh[j] = xn[j];",
        "    return u;",
        "}",
        "",
        "#endif /* FROBS_CONTROLLER_H */",
        "",
    ]
    return _finish(out, prefix)


def _finish(lines: list[str], prefix: str) -> str:
    header = _renamed("\n".join(lines), prefix)
    _check_names(header, prefix)
    return header


def _implicit_header(ctl: DiscreteController, notes: list[str], ydecl: str, yval: str) -> list[str]:
    """The header of the implicit scheme (:mod:`frictobs.controller.implicit`), line by line."""
    consts, state, funcs = _implicit_parts(ctl, ydecl, yval)
    return [
        "/* frictobs discrete-time observer-based friction compensator, implicit scheme, generated.",
        f" * plant: {_comment_text(ctl.name)}",
        f" * rate {_g(ctl.rate)} Hz (h = {_g(ctl.Ts)} s), n = {ctl.n} states, m = {ctl.m} output(s).",
        " * Per sample: r = G xh + GB u_prev + GL y, a = H r + k y; v = a - b f with f in F(v) (stick:",
        " * v = 0, f = a / b when -b Fs- <= a <= b Fs+; else the root of s + b g(s) = |a| by Newton",
        " * safeguarded by bisection); xh = r - GB f, u = N xh + w: w = c f while sliding, while stuck",
        " * w = clip(w_prev + theta (c f - w_prev)) in the band, w_prev = u_prev - N xh_prev.",
        " * The operations are those of frictobs' step, in the same order: compile as C99 without",
        " * -ffast-math and without FMA contraction (-ffp-contract=off) to keep them so.",
        *[f" * {line}".rstrip() for line in notes],
        " */",
        "#ifndef FROBS_CONTROLLER_H",
        "#define FROBS_CONTROLLER_H",
        "",
        "#include <math.h>",
        "",
        f"#define FROBS_N {ctl.n}",
        f"#define FROBS_M {ctl.m}",
        f"#define FROBS_RATE {_g(ctl.rate)}  /* [Hz] */",
        f"#define FROBS_COMP_GAIN {_g(ctl.compensation_gain)}  /* c, 1: as certified */",
        "#define FROBS_SIXTH " + _g(1.0 / 6.0),
        "",
        *_friction_rows(ctl),
        "",
        *consts,
        "",
        *state,
        "",
        *_friction_functions(),
        "",
        *funcs,
        "",
        "#endif /* FROBS_CONTROLLER_H */",
        "",
    ]


def inclusion_body(*, stick: str, ib: str, hi: list[str], b: str, slope: str, mag: str) -> list[str]:
    """The C body of the scalar inclusion ``v = a - b f, f in F(v)`` (after its opening brace, to
    its closing one), :func:`frictobs.controller.implicit.inclusion` written out: stick when
    ``stick`` holds (``f = a * ib``), else the root of ``s + b g(s) = |a|`` by Newton safeguarded
    by bisection on ``[0, hi]``; ``slope`` evaluates g and writes g' to ``dg``, ``mag`` is g at
    the root. The same lines for the p = 1 header (constants) and the p-element one (tables)."""
    return [
        "    double aa, lo, hi, s, g, dg, phi, sn, f;",
        "    int br, it;",
        "    if (a != a) {",
        "        *fout = a;",
        "        return a;",
        "    }",
        f"    if ({stick}) {{",
        f"        *fout = a * {ib};",
        "        return 0.0;",
        "    }",
        "    br = a > 0.0 ? 0 : 1;",
        "    aa = fabs(a);",
        "    lo = 0.0;",
        *hi,
        "    s = hi;",
        "    for (it = 0; it < FROBS_MAXIT; ++it) {",
        f"        g = {slope};",
        f"        phi = s + {b} * g - aa;",
        "        if (fabs(phi) <= 4.5e-16 * aa) break;",
        "        if (phi > 0.0) hi = s;",
        "        else lo = s;",
        f"        sn = s - phi / (1.0 + {b} * dg);",
        "        if (sn > lo && sn < hi && fabs(sn - s) <= 4.5e-16 * hi) {",
        "            s = sn;",
        "            break;",
        "        }",
        "        if (!(sn > lo && sn < hi)) {",
        "            sn = 0.5 * (lo + hi);",
        "            if (!(sn > lo && sn < hi)) break;",
        "        }",
        "        s = sn;",
        "    }",
        f"    f = {mag};",
        "    if (br == 0) {",
        "        *fout = f;",
        "        return s;",
        "    }",
        "    *fout = -f;",
        "    return -s;",
        "}",
    ]
