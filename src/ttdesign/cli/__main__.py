"""``python -m ttdesign.cli``: the same as the ``ttdesign`` command.

One difference after a Ctrl-C: CPython's ``-m`` start-up ends a process whose run met a
KeyboardInterrupt inside any string evaluation (pybind11 modules evaluate some while they
import), even one handled since, by re-raising SIGINT; a shell sees status 130 either way, a
parent process a kill by SIGINT instead of exit 130. The ``ttdesign`` script has no such path.
"""

import sys

from ttdesign.cli import main

sys.exit(main())
