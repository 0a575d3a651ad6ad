"""The project's exceptions: one base class, so callers can catch everything mocapik raises."""


class MocapikError(Exception):
    """Base class of every error mocapik raises on purpose."""
