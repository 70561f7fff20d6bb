"""The harness: the method registry and what a method is given, suites and profiles, what a
cell stands for (its method and dataset), jobs, executors, the runner, result records and
their definitions.  It imports :mod:`bench.core` and :mod:`bench.data`; methods
(``baselines``) are found by name, and reports never."""
