"""Throughput benchmarks (``bench perf``): side by side with peers or the raw step rate."""
