"""``python -m mocapik``."""

from mocapik.cli.main import app

app()
