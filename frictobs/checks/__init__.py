"""Decisions about given matrices and gains, independent of any solver.

* :mod:`~frictobs.checks.linsys`: controllability, observability, Hurwitz, fixed zeros.
* :mod:`~frictobs.checks.spr`: exact frequency-domain SPR and the largest certified decay rate.
* :mod:`~frictobs.checks.certificate`: the numpy re-check of a KYP certificate (eq. 18).
* :mod:`~frictobs.checks.verification`: Theorem 1 and 2 for given gains.
* :mod:`~frictobs.checks.rules`: the rules of a design file (what a certificate must satisfy).
"""
