"""The ``mocapik`` command line (typer)."""
