"""Gain synthesis: the KYP LMI (eq. 18), its solution, the search for the maximal decay rate, N.

* :mod:`~frictobs.synthesis.observer`: :func:`synthesize` and :func:`max_decay_rate` (the entry points).
* :mod:`~frictobs.synthesis.lmi`, :mod:`~frictobs.synthesis.kyp`: the LMIs, built as pure functions.
* :mod:`~frictobs.synthesis.solve`: solving them (Clarabel via cvxpy, compiled once).
* :mod:`~frictobs.synthesis.search`, :mod:`~frictobs.synthesis.oracle`,
  :mod:`~frictobs.synthesis.bounds`: the bisection over the decay rate and its proven bounds.
* :mod:`~frictobs.synthesis.recovery`: gains and certificate at the chosen decay rate.
* :mod:`~frictobs.synthesis.diagnosis`: why a request is infeasible, what to change.
* :mod:`~frictobs.synthesis.feedback`: the state-feedback gain N (Theorem 2).
* :mod:`~frictobs.synthesis.multi`: synthesis and verification for p friction elements (diagonal multiplier).
* :mod:`~frictobs.synthesis.saturation`, :mod:`~frictobs.synthesis.saturation_multi`: N for a torque
  limit (invariant-ellipsoid LMIs), for one and for p friction elements.
* :mod:`~frictobs.synthesis.design`: the :class:`Design` result, its re-check and its JSON file.
"""
