"""Methods behind the registry: one module per method family (see ``bench.harness.methods``)."""
