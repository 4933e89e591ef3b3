"""`python -m benchmarks.mutation` (see :mod:`benchmarks.mutation.run`)."""

import sys

from .run import main

sys.exit(main())
