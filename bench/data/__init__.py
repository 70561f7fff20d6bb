"""The data layer: tasks, experts, noise models, seeded rollouts and evaluation, datasets and
their converters.  It imports only :mod:`bench.core`."""
