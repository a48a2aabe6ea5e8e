"""Closed-loop simulation with set-valued friction (eq. 9-12): Fig. 4, sampled data, metrics.

The loop is the plant (9) ``x' = A x - B F(E x) + B u``, ``y = C x``, the controller (10)
``u = N xh + F(v_hat, N xh)`` with ``v_hat = E xh + k (y - C xh)`` and the compensation term
of eq. (11) (``u = N xh`` without compensation), and the observer (12)
``xh' = (A + B N) xh + L (y - C xh)``. The controller's model (the A, B of the observer and the
compensator's friction) may differ from the simulated plant (over- and under-compensation,
another inertia); by default it is the plant.

Friction is set-valued (Remark 2): at v = 0 the force is any value in ``[-Fs-, Fs+]``, so the
plant really sticks, and solutions are Filippov solutions.

Integrator (time-stepping, implicit in the new velocity)
--------------------------------------------------------
Over one step of length h the inputs that are not part of the linear dynamics are held: the
compensation w (continuous mode) or the whole control u (sampled mode), and the friction
force f. The linear part is then advanced *exactly* by the matrix exponential (zero-order
hold discretisation),

    z+ = Phi z + Gam (w - f),   Phi = exp(A_z h),   Gam = int_0^h exp(A_z s) ds B_z,

with ``z = [x; xh]`` in continuous mode (plant and observer together, so ``N xh`` and
``L (y - C xh)`` act continuously) and ``z = x`` in sampled mode. The force f is taken at the
*end* of the step (implicit Euler for the friction, a Moreau-type time-stepping): with
``v~`` the velocity the step would reach without friction and ``gam = E_z Gam`` (= h E B to
first order), the new velocity solves

    v+ = v~ - gam f,   f in F(v+).

* Stick if ``-gam Fs- <= v~ <= gam Fs+``: ``v+ = 0`` and ``f = v~ / gam`` (the stiction force
  that keeps the plant at rest, inside the interval).
  While the plant stays stuck, the step uses the exact stuck dynamics instead,
  ``x' = (I - B E / (E B)) A x`` (the friction absorbs u), so that the velocity is zero
  through the whole step and the position does not creep.
* Otherwise slide on the branch of the sign of ``v~``: ``s + gam g(s) = |v~|`` for the speed
  ``s = |v+| > 0``, solved by Newton's method (started from the previous step's solution)
  safeguarded by bisection on the bracket ``[0, (|v~| - gam Fs) / (1 + gam lambda_b)]``; an
  iterate is accepted when the residual, or the quadratic error bound of the last Newton step
  (from the largest curvature of g), is at the rounding level of ``|v~|``. Iteration counts and
  any failure to converge are reported in the metrics.

The compensation w is a function of the *estimated* state; in continuous mode it is held
over the step at its value for the state predicted at the end of the step (free response plus
the previous step's held forces), the instant at which the friction force is taken, so that
plant friction and compensation change sign in the same step when the estimate is good.
(Taking w at the start of the step instead leaves, at every velocity reversal, an O(h) kick
in the observer error e = x - xh that the eq. (15) envelope of a fast design cannot absorb.)

The map ``v -> v + gam F(v)`` is strictly increasing, hence the new velocity unique, exactly
when ``1 + gam lambda_b > 0`` on both branches (lambda_b the branch's sector constant, eq. 5-7);
this is checked and an error names the largest admissible step. The scheme is exact for the
linear part, exact during sliding with Coulomb friction, and first order in h otherwise
(friction and compensation are held over a step); stick/slip switching needs no event
location, and sticking is exact: at rest the velocity is zero to the last bit, instead of
the spurious chattering of an explicit step.

Step control is by the fixed step ``dt`` (continuous mode) or the substeps ``ceil(Ts / dt)``
of the plant between two samples (sampled mode). The step convergence of a result can be
checked by halving ``dt``; the tests do so for the paper's Fig. 4 set-up.

Sampled-data mode
-----------------
With ``rate`` given, the controller and observer run at the sample times ``t_k = k / rate``:
the measurement ``y_k`` (true output plus optional Gaussian noise, then optionally quantised
to whole encoder counts, rounding to the nearest count) gives ``v_hat_k`` and ``u_k``, which is
held (zero-order hold) while the plant is integrated with the substeps above; the observer
(12) is advanced by its exact discretisation with ``y_k`` held, ``xh+ = exp(Ao Ts) xh +
int_0^Ts exp(Ao s) ds L y_k``, ``Ao = A + B N - L C``. No computation delay is modelled.
Quantisation: ``quantize`` counts per revolution of the measured coordinate times
``gear_ratio`` (motor revolutions per revolution of y; the paper's encoder has 2e4 counts per
*motor* revolution and does not give the transmission ratio, so the default ``gear_ratio=1``
treats the counts as per revolution of y, which is the coarsest reading). The quantum is
``2 pi / (quantize * gear_ratio)`` in units of y.

Chunks, budgets, divergence
---------------------------
The compiled loop runs in chunks of about 5e5 integration steps (about 0.04 s), with everything
it carries from step to step kept between chunks, so that Ctrl-C acts within a fraction of a
second and the result does not depend on the chunking, bit for bit. A run is refused before it
starts when it would take more than ``Integrator.max_steps`` integration steps (default 1e8,
about 10 s), or when T is shorter than one step or sample; the time series keep at most
``Recording.max_samples`` samples (default 1e6; the stride grows, the metrics use every step).
A run stops as diverged when ``|[x; xh]|_inf`` exceeds ``Integrator.divergence`` (1e6) times
the initial scale ``max(|[x0; xh0]|_inf, |(A + B N)^-1 B| max(Fs+, Fs-))``, or is not finite.

Metrics and remedies
--------------------
Besides the steady-state error, rest, torque and stick/slip figures, the final window gives a
limit cycle (persistent reversals of the sliding direction with an amplitude above
``max(oscillation_rtol * max|y|, quantum / 2)``: relative to the signal and the encoder, never
absolute) and a hunting verdict (the torque keeps reversing sign while the encoder count, or
the position, follows; with its frequency and amplitudes in rad, counts, N m and rad/s), see
:class:`~frictobs.simulation.metrics.Hunting`. ``Compensation(gain=c, deadzone=V)`` are two
lab remedies against hunting; both leave Theorem 1 (the compensation is then not F(v_hat) of
the plant's friction), so no envelope is claimed for them.

Modules
-------
:mod:`~frictobs.simulation.options` (the option objects), :mod:`~frictobs.simulation.api`
(:func:`simulate`, :func:`simulate_design`, :func:`fig4`), :mod:`~frictobs.simulation.batch`
(:func:`simulate_batch` and its layout), :mod:`~frictobs.simulation.results` (set-up, series,
batches), :mod:`~frictobs.simulation.metrics` (metrics, hunting), :mod:`~frictobs.plotting.simulation`
(figures); privately ``_prepare`` (checks, discretisation), ``_kernel`` (the compiled loop and the
friction formula), ``_layout`` (the kernel's arguments), ``_driver`` (chunks), ``_evaluate``
(metrics from the kernel's statistics), ``_friction`` (friction rows) and ``text``.

References
----------
Remark 2 and eq. (9)-(12), (15) of the paper; J.J. Moreau, "Unilateral contact and dry
friction in finite freedom dynamics" (1988) for the time-stepping idea.
"""

from __future__ import annotations

from frictobs.controller.reference import Reference
from frictobs.simulation.api import (
    envelope_caveat,
    fig4,
    initial_state,
    perturbed_frictions,
    simulate,
    simulate_design,
)
from frictobs.simulation.batch import simulate_batch
from frictobs.simulation.metrics import Hunting, SimulationMetrics, TrackingMetrics
from frictobs.simulation.options import (
    DEFAULT_DT,
    DEFAULT_MAX_SAMPLES,
    DEFAULT_MAX_STEPS,
    Compensation,
    Envelope,
    Integrator,
    Recording,
    Sampling,
    Window,
)
from frictobs.simulation.results import BatchResult, SimulationResult, SimulationSetup

__all__ = [
    "DEFAULT_DT",
    "DEFAULT_MAX_SAMPLES",
    "DEFAULT_MAX_STEPS",
    "BatchResult",
    "Compensation",
    "Envelope",
    "Hunting",
    "Integrator",
    "Recording",
    "Reference",
    "Sampling",
    "SimulationMetrics",
    "SimulationResult",
    "SimulationSetup",
    "TrackingMetrics",
    "Window",
    "envelope_caveat",
    "fig4",
    "initial_state",
    "perturbed_frictions",
    "simulate",
    "simulate_batch",
    "simulate_design",
]
