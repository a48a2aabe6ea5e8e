"""The plant and its friction: what the machine is (eq. 1-9, 27).

* :mod:`~frictobs.model.friction`: friction models F(v) = g(v) Sign(v), Stribeck branches (eq. 1-3).
* :mod:`~frictobs.model.sector`: the sector constant lambda of a friction model (eq. 5-8).
* :mod:`~frictobs.model.plant`: a plant of the paper's class (A, B, C, E, friction; eq. 9) and its file.
* :mod:`~frictobs.model.load`: a constant load as an observer state (the augmented plant) and why
  Theorem 1 excludes it.
* :mod:`~frictobs.model.problem`: a synthesis problem (plant, lambda, limits) and gains (L, k, N).
* :mod:`~frictobs.model.multi`: a plant with p friction elements and a two-mass drive (first step of p > 1).
* :mod:`~frictobs.model.encoder`: one encoder count of the measured coordinate.
* :mod:`~frictobs.model.units`: the units a plant's numbers are printed in (rotary or linear).
* :mod:`~frictobs.model.paper`: the paper's numbers (Tables I and II, Fig. 4).
"""
