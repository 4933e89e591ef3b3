"""`python -m benchmarks.fuzz` (see :mod:`benchmarks.fuzz.run`)."""

import sys

from .run import main

sys.exit(main())
