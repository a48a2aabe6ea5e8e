"""Sub-commands of the ``frictobs`` CLI, one module each (``add_arguments`` and ``run``)."""
