"""Figures (matplotlib, imported inside the functions; Agg canvases, files written atomically).

* :mod:`~frictobs.plotting.figures`: the shared canvas and atomic PNG writing.
* :mod:`~frictobs.plotting.identification`: friction curves and fits (Fig. 3).
* :mod:`~frictobs.plotting.simulation`: closed-loop responses (Fig. 4) and the eq. (15) envelope.
* :mod:`~frictobs.plotting.certificate`, :mod:`~frictobs.plotting.tradeoff`,
  :mod:`~frictobs.plotting.sweep`: a design's certificate, the trade-off curve, sweep results.
* :mod:`~frictobs.plotting.band`: the proven mismatch bounds against simulated runs over a band.
"""
