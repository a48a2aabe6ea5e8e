"""What a design does in the lab: noise gain, sampling, the trade-off.

* :mod:`~frictobs.analysis.noise`: the noise gain gamma (position noise to the friction argument).
* :mod:`~frictobs.analysis.noise_limit`: synthesis under a noise-gain limit.
* :mod:`~frictobs.analysis.sampled`: the sampled-data check at a loop rate;
  :mod:`~frictobs.analysis.sampled_multi` its runs for p friction elements, and
  :mod:`~frictobs.analysis.growth` when a simulated run of either counts as diverging.
* :mod:`~frictobs.analysis.lab`: the lab report (noise, sampling, quantisation).
* :mod:`~frictobs.analysis.tradeoff`: decay rate against noise gain, and its knee.
* :mod:`~frictobs.analysis.noise_multi`, :mod:`~frictobs.analysis.noise_limit_multi`,
  :mod:`~frictobs.analysis.tradeoff_multi`: the same for p friction elements.
* :mod:`~frictobs.analysis.torque`, :mod:`~frictobs.analysis.torque_multi`: N for a torque limit
  (per element for p friction elements) and the certified no-saturation region.
* :mod:`~frictobs.analysis.mismatch`: proven ultimate bounds under compensation mismatch over a band.
* :mod:`~frictobs.analysis.band_sweep`: simulated runs over a band against those bounds.
"""
