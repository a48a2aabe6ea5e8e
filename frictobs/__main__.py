"""``python -m frictobs``: the ``frictobs`` command (as ``python -m frictobs.cli``)."""

import sys

from frictobs.cli import main

sys.exit(main())
