"""What a folder of raw recordings holds (``mocapik init``)."""
