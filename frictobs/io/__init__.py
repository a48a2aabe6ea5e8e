"""Files: atomic writes, JSON reading, and the controller export (JSON and C99 header).

* :mod:`~frictobs.io.atomic`: files written atomically (a temporary next to the target, renamed).
* :mod:`~frictobs.io.jsonio`: JSON files read with clear errors.
* :mod:`~frictobs.io.export`: the controller JSON of ``frictobs export --format json`` and its loader.
* :mod:`~frictobs.io.c_header`: one C99 header with the controller's step.
* :mod:`~frictobs.io.export_multi`: the p-element controller's JSON (``frictobs export --plant``),
  its consistency-checked loader and atomic writer.
* :mod:`~frictobs.io.c_header_multi`: the p-element controller's C99 header.
"""
