"""Coverage-guided fuzzing of every input path with atheris (see :mod:`benchmarks.fuzz.targets`)."""
