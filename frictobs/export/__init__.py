"""From design to hardware: the sampled-data controller, its JSON and its C header.

* :func:`discrete_controller` (:mod:`~frictobs.export.discrete`): the design at a sample rate,
  with ``reset()`` and ``step(y) -> u``, exactly the controller of the simulator's ``--rate``
  mode.
* :func:`export_dict`, :func:`load_controller` (:mod:`~frictobs.export.files`): the JSON of
  ``frictobs export --format json`` (numbers and the certificate's summary) and its loader.
* :func:`c_header` (:mod:`~frictobs.export.c_header`): one C99 header with the same step.
"""

from __future__ import annotations

from .c_header import c_header
from .discrete import DiscreteController, discrete_controller
from .files import FORMAT, certificate_summary, controller_json, export_dict, load_controller, summary_lines

__all__ = [
    "FORMAT",
    "DiscreteController",
    "c_header",
    "certificate_summary",
    "controller_json",
    "discrete_controller",
    "export_dict",
    "load_controller",
    "summary_lines",
]
