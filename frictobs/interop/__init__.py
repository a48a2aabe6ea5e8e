"""Other tools' types: python-control systems in and out.

* :mod:`~frictobs.interop.control`: a plant from a python-control system, the controller as one.
"""
