"""The controller as it runs on the machine: one home for the sampled controller.

Everything the simulator, the export (:mod:`frictobs.io`), the python-control bridge
(:mod:`frictobs.interop.control`) and the sampled-data check (:mod:`frictobs.analysis.sampled`)
need of the controller of eq. (10)-(12) is written once here:

* :mod:`~frictobs.controller.zoh`: the zero-order hold (exact, and the explicit Euler variant).
* :mod:`~frictobs.controller.observer`: ``A + B N - L C``, its hold over a sample, and the
  continuous-time loop blocks of plant and observer.
* :mod:`~frictobs.controller.compensation`: the friction rows, the branch formula and the
  compensation of eq. (11) as plain scalar functions (the ones the simulation kernel compiles).
* :mod:`~frictobs.controller.zoh`: the one zero-order hold (exact, or explicit Euler).
* :mod:`~frictobs.controller.observer`: the one builder of A + B N - L C and the loop blocks.
* :mod:`~frictobs.controller.compensation`: the eq. (11) compensation (compiled by the kernel).
* :mod:`~frictobs.controller.implicit`: the implicit (backward-Euler, set-valued) step of
  ``scheme="implicit"`` (compiled by the kernel as well) and its discrete certificate.
* :mod:`~frictobs.controller.discrete`: :class:`DiscreteController` with ``reset()`` and
  ``step(y) -> u``, exactly the controller of the simulator's sampled mode (either scheme).
* :mod:`~frictobs.controller.multi`: the p-element controller (several friction elements) at a
  loop rate, :class:`~frictobs.controller.multi.MultiDiscreteController`, whose step the
  p-element simulation kernel compiles (:mod:`frictobs.simulation.multi`).
* :mod:`~frictobs.controller.reference`: :class:`~frictobs.controller.reference.Reference`, a
  trajectory to follow (step, ramp, S-curve, triangle, CSV table).
* :mod:`~frictobs.controller.tracking`: the tracking law ``u = N (xh - x_r) + u_ff + c F(v_hat)``
  (the feedforward, the reference torque ``rho = u_ff - N x_r`` every controller adds to
  ``N xh``, the reference sampled at the controller's samples).

It imports :mod:`frictobs.model` only (and numpy; scipy inside the hold).
"""
