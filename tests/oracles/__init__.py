"""Independent oracles shared by tests and benchmarks (test dependencies only)."""
