"""Benchmarks: every ``rthshil bench`` command, each printing JSON (speed, latency, memory)."""
