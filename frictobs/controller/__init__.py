"""The controller as it runs on the machine: the design at a sample rate.

* :mod:`~frictobs.controller.discrete`: :class:`DiscreteController` with ``reset()`` and
  ``step(y) -> u``, exactly the controller of the simulator's sampled mode.
"""
