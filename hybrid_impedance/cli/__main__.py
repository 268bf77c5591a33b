"""``python -m hybrid_impedance.cli``: ``hic-run``."""

import sys

from .run import main

sys.exit(main())
