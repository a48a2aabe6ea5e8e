"""What a design does in the lab: noise gain, sampling, the trade-off.

* :mod:`~frictobs.analysis.noise`: the noise gain gamma (position noise to the friction argument).
* :mod:`~frictobs.analysis.noise_limit`: synthesis under a noise-gain limit.
* :mod:`~frictobs.analysis.sampled`: the sampled-data check at a loop rate.
* :mod:`~frictobs.analysis.lab`: the lab report (noise, sampling, quantisation).
* :mod:`~frictobs.analysis.tradeoff`: decay rate against noise gain, and its knee.
"""
