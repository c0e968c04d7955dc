"""``python -m ttdesign.cli``: the same as the ``ttdesign`` command."""

import sys

from ttdesign.cli import main

sys.exit(main())
