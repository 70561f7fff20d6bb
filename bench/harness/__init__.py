"""The harness: the method registry and what a method is given, suites and profiles, jobs,
executors, the runner, result records and their definitions.  It imports :mod:`bench.core`
and :mod:`bench.data`; methods (``baselines``) are found by name, and reports never."""
