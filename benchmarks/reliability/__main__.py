"""`python -m benchmarks.reliability` (see :mod:`benchmarks.reliability.run`)."""

import sys

from .run import main

sys.exit(main())
