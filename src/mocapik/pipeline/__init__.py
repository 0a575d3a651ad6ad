"""The staged, cached pipeline behind ``mocapik run`` (and :func:`mocapik.run`)."""
