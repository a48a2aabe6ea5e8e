"""Decisions about given matrices and gains, independent of any solver.

* :mod:`~frictobs.checks.linsys`: controllability, observability, invariant and fixed zeros.
* :mod:`~frictobs.checks.stability`: Hurwitz and pole-disk verdicts (exact where float64 cannot decide).
* :mod:`~frictobs.checks.exact`: rational arithmetic (python-flint): Routh, Sturm, LDL', exact SPR.
* :mod:`~frictobs.checks.recheck`: a design's full re-check, and Theorem 2's Hurwitz check.
* :mod:`~frictobs.checks.spr`: exact frequency-domain SPR and the largest certified decay rate.
* :mod:`~frictobs.checks.certificate`: the numpy re-check of a KYP certificate (eq. 18).
* :mod:`~frictobs.checks.multi`: the numpy re-check of a certificate for p friction elements.
* :mod:`~frictobs.checks.verification`: Theorem 1 and 2 for given gains.
* :mod:`~frictobs.checks.rules`: the rules of a design file (what a certificate must satisfy).
"""
