"""``python -m frictobs.cli``: the ``frictobs`` command."""

import sys

from frictobs.cli import main

sys.exit(main())
