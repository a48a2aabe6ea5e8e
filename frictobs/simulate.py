"""The simulator's public names, for ``from frictobs.simulate import simulate, simulate_design, fig4``.

The implementation is the :mod:`frictobs.simulation` package; this module only re-exports it.
"""

from __future__ import annotations

from .simulation import (
    DEFAULT_DT,
    DEFAULT_MAX_SAMPLES,
    DEFAULT_MAX_STEPS,
    BatchResult,
    Compensation,
    Envelope,
    Hunting,
    Integrator,
    Recording,
    Sampling,
    SimulationMetrics,
    SimulationResult,
    SimulationSetup,
    Window,
    envelope_caveat,
    fig4,
    initial_state,
    perturbed_frictions,
    simulate,
    simulate_batch,
    simulate_design,
)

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
    "Sampling",
    "SimulationMetrics",
    "SimulationResult",
    "SimulationSetup",
    "Window",
    "envelope_caveat",
    "fig4",
    "initial_state",
    "perturbed_frictions",
    "simulate",
    "simulate_batch",
    "simulate_design",
]
