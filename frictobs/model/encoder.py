"""The encoder: one count of the measured coordinate.

An incremental encoder with ``counts`` per revolution, turning ``gear_ratio`` revolutions per
revolution of the measured coordinate y, reads y in steps of one count (the quantum of the
simulator's ``Sampling(quantize=...)`` and of the lab figures of :mod:`frictobs.analysis.lab`).

On a linear axis (``units="linear"``, :mod:`frictobs.model.units`) ``counts`` are counts per
metre of y: a linear scale of 1 um resolution has 1e6; a rotary encoder of C counts per
revolution on a ballscrew of lead l [m] has C / l (or ``counts = C`` and ``gear_ratio = 1 / l``,
screw revolutions per metre).
"""

from __future__ import annotations

import math

from frictobs._validate import as_positive
from frictobs.errors import InputError
from frictobs.model.units import as_units_name

__all__ = ["encoder_quantum"]


def encoder_quantum(counts: float, gear_ratio: float = 1.0, *, units: str = "rotary") -> float:
    """One encoder count in units of y: 2 pi / (counts * gear_ratio) [rad] on a rotary axis,
    1 / (counts * gear_ratio) [m] on a linear one (counts per metre, see the module).

    Raises
    ------
    InputError
        ``counts`` or ``gear_ratio`` not positive, or fewer than one count per revolution of y
        (``counts * gear_ratio < 1``: such an encoder cannot tell two positions of y apart
        within a revolution, and ``quantize = 1e-300`` makes a count of 6e300 rad).
    """
    counts = as_positive("quantize", counts)
    gear_ratio = as_positive("gear_ratio", gear_ratio)
    if as_units_name(units) == "linear":
        if not counts * gear_ratio >= 1.0:
            raise InputError(
                f"quantize * gear_ratio = {counts:g} * {gear_ratio:g} counts per metre of y is below one "
                "count per metre; give the linear encoder's counts per metre (e.g. 1e6 for 1 um)"
            )
        return 1.0 / (counts * gear_ratio)
    if not counts * gear_ratio >= 1.0:
        raise InputError(
            f"quantize * gear_ratio = {counts:g} * {gear_ratio:g} counts per revolution of y is below "
            "one count per revolution; give the encoder's counts per revolution (e.g. 20000)"
        )
    return 2.0 * math.pi / (counts * gear_ratio)
