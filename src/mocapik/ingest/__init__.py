"""Stage 1, ingest: dataset directory -> validated, cleaned trials with landmark paths in L.

- :mod:`~mocapik.ingest.metadata`: dataset.toml and the tables, validated.
- :mod:`~mocapik.ingest.reader`: one raw tracker file to numbers.
- :mod:`~mocapik.ingest.cleaning`: repair and resampling of one trial's records.
- :mod:`~mocapik.ingest.landmarks`: landmark paths, segment lengths, movement window.
- :mod:`~mocapik.ingest.load`: the stage's I/O shell, one task per subject
  (:func:`~mocapik.ingest.load.ingest` reads a whole dataset into memory).
- :mod:`~mocapik.ingest.problems`: what is set aside, and why.

The package imports nothing itself, so reading dataset.toml does not load scipy.
"""
