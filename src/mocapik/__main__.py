"""``python -m mocapik``."""

from mocapik.cli.main import entry

entry()
