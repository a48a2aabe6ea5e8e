"""The one table from the library's parameter names to the command line's flags.

Library messages name Python parameters in backticks (``"a larger `max_k` is faster"``,
``"`max_noise_gain` = 40 admits no design"``), never a flag, so that a Python user is told
what to change in the call. The command line shows its flags instead: :func:`as_flags`
rewrites every library text it prints (error messages in :func:`frictobs.cli.main`, the
binding advice, the sampled-data verdict, the options that reproduce a trade-off point).
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from typing import Any

__all__ = ["FLAGS", "as_flags", "option_flags"]

#: Python parameter -> command-line flag, for every parameter a library message names.
FLAGS: Mapping[str, str] = {
    "axes": "--vary",
    "columns": "--columns",
    "deadzone": "--deadzone",
    "decay_fraction": "--decay-fraction",
    "delta": "--delta",
    "design": "--design",
    "fit": "--from-fit",
    "format": "--format",
    "inertia": "--inertia",
    "json": "--json",
    "lam": "--lambda",
    "list": "--list",
    "load_torque": "--load-torque",
    "loss": "--loss",
    "max_k": "--max-k",
    "max_noise_gain": "--max-noise-gain",
    "max_runs": "--max-runs",
    "max_pole_radius": "--max-pole-radius",
    "max_samples": "--max-samples",
    "max_steps": "--max-steps",
    "max_torque": "--max-torque",
    "monte_carlo": "--monte-carlo",
    "N": "--N",
    "out": "--out",
    "plant": "--plant",
    "poles": "--poles",
    "quantize": "--quantize",
    "rate": "--rate",
    "reference": "--reference",
    "reversal_window": "--reversal-window",
    "run_column": "--run-column",
    "scheduler": "--scheduler",
    "scheme": "--scheme",
    "seed": "--seed",
    "tracking": "--tracking",
    "spread": "--spread",
    "spreads": "--spread",
    "t_end": "--T",
    "uncertified": "--uncertified",
    "x0": "--x0",
    "xhat0": "--xhat0",
}

#: A parameter in backticks, with the `` = `` of "`name` = value" (the flag takes its value
#: after a space: "--max-k 5").
_PARAMETER = re.compile(r"`([A-Za-z_][A-Za-z0-9_]*)`( = )?")


def as_flags(text: str) -> str:
    """``text`` with every backticked parameter of :data:`FLAGS` replaced by its flag
    (``"`max_k` = 5"`` -> ``"--max-k 5"``); other backticked words are kept as they are."""

    def flag(match: re.Match[str]) -> str:
        name, equals = match.group(1), match.group(2)
        if name not in FLAGS:
            return match.group(0)
        return FLAGS[name] + (" " if equals else "")

    return _PARAMETER.sub(flag, text)


def option_flags(options: Mapping[str, Any]) -> str:
    """Keyword arguments as command-line options: ``{"max_k": 1000.0, "poles": ["-20", "-24"]}``
    -> ``"--max-k 1000 --poles -20 -24"`` (numbers to 6 significant digits; a list's items one
    after the other; strings as they are)."""

    def text(value: Any) -> str:
        if isinstance(value, str):
            return value
        return f"{value:.6g}"

    parts = []
    for name, value in options.items():
        values = value if isinstance(value, (list, tuple)) else [value]
        parts.append(" ".join([FLAGS[name], *(text(v) for v in values)]))
    return " ".join(parts)
