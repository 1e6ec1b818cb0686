"""``python -m simulator``: see :mod:`simulator.process`."""

import sys

from simulator.process import main

sys.exit(main())
