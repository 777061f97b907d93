"""Experiments on the embedded emulator: a scenario run end to end (``runner``, the only importer of
``emulator``), suites and sweeps of runs, their metrics and statistics, and README.md's results section."""
