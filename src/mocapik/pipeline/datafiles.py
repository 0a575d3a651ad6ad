"""``data/joint_angles.parquet`` and ``data/simulated.parquet``, written in row groups.

The tables are built 100,000 rows at a time from the stage results' arrays, as
Arrow columns (ids as Arrow strings, not Python objects), so writing a 100-subject run needs no
whole-table copy in memory.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from mocapik.atomic import write_file_atomic
from mocapik.joints import JOINT_NAMES, LANDMARKS
from mocapik.measured_store import Measured
from mocapik.sim_store import Simulation

ROWS_PER_GROUP = 100_000


def _ids(values: np.ndarray, index: np.ndarray) -> pa.Array:
    """``values[index]`` as an Arrow string column (via a dictionary: no Python objects)."""
    dictionary = pa.array([str(v) for v in values], type=pa.string())
    return pa.DictionaryArray.from_arrays(pa.array(index, type=pa.int32()), dictionary).cast(
        pa.string()
    )


def _trial_chunks(lengths: np.ndarray) -> Iterator[tuple[int, int]]:
    """Consecutive trial ranges of about :data:`ROWS_PER_GROUP` rows."""
    start, rows = 0, 0
    for i, n in enumerate(lengths):
        rows += int(n)
        if rows >= ROWS_PER_GROUP:
            yield start, i + 1
            start, rows = i + 1, 0
    if start < len(lengths) or len(lengths) == 0:
        yield start, len(lengths)


def joint_angle_batches(measured: Measured) -> Iterator[pa.RecordBatch]:
    """Rows of ``joint_angles.parquet`` (the data contract): one per trial sample, angles [rad].

    Residuals [mm]: RMS and largest over the landmarks, and each landmark's. A stored
    measurement is read a batch's trials at a time.
    """
    lengths = np.diff(measured.trial_start)
    table = measured.table
    subjects, trials = table["subject_id"].to_numpy(), table["trial_id"].to_numpy()
    for a, b in _trial_chunks(lengths):
        m = measured.part(a, b)
        trial = np.repeat(np.arange(a, b), lengths[a:b])
        columns = [_ids(subjects[a:b], trial - a), _ids(trials[a:b], trial - a),
                   pa.array(m.time_s)]  # fmt: skip
        columns += [pa.array(np.ascontiguousarray(m.q_rad[:, j])) for j in range(14)]
        columns += [pa.array(m.residual_rms_mm), pa.array(m.residual_max_mm)]
        names = ["subject_id", "trial_id", "time_s", *JOINT_NAMES, "residual_rms_mm",
                 "residual_max_mm"]  # fmt: skip
        if m.residual_landmark_mm is not None:  # each landmark's, every one but HPT
            each = m.residual_landmark_mm
            columns += [pa.array(np.ascontiguousarray(each[:, k])) for k in range(each.shape[1])]
            names += [f"residual_{name}_mm" for name in LANDMARKS if name != "HPT"]
        yield pa.RecordBatch.from_arrays(columns, names=names)


def simulated_batches(m: Measured, sim: Simulation) -> Iterator[pa.RecordBatch]:
    """Rows of ``simulated.parquet``: model by model, each trial's movement samples [rad].

    ``sim`` in memory or stored: each batch's trials are read as it is made.
    """
    subjects, trials = m.table["subject_id"].to_numpy(), m.table["trial_id"].to_numpy()
    onset = m.table["onset_index"].to_numpy(np.int64)
    models = np.array(sim.models)
    for k in range(len(sim.models)):
        for a, b in _trial_chunks(sim.n_samples):
            n = sim.n_samples[a:b]
            trial = np.repeat(np.arange(a, b), n)
            step = np.arange(int(n.sum())) - np.repeat(np.cumsum(n) - n, n)
            time = m.times(a, b)[m.trial_start[trial] - m.trial_start[a] + onset[trial] + step]
            q = sim.movement_rows(k, a, b)
            columns = [_ids(subjects[a:b], trial - a), _ids(trials[a:b], trial - a),
                       _ids(models, np.full(len(trial), k)), pa.array(time)]  # fmt: skip
            columns += [pa.array(np.ascontiguousarray(q[:, j])) for j in range(14)]
            names = ["subject_id", "trial_id", "model", "time_s", *JOINT_NAMES]
            yield pa.RecordBatch.from_arrays(columns, names=names)


def write_parquet(path: Path, batches: Iterator[pa.RecordBatch]) -> str:
    """Write the batches as one Parquet file, atomically; its sha256.

    zstd, a row group per batch, dictionary pages for the id (string) columns only.
    """

    def write(tmp: Path) -> None:
        writer: pq.ParquetWriter | None = None
        try:
            for batch in batches:
                if writer is None:
                    # Dictionary pages for the id columns only: on the angle columns they
                    # made the file 20 % larger and the write 4x slower (every value distinct).
                    ids = [f.name for f in batch.schema if pa.types.is_string(f.type)]
                    writer = pq.ParquetWriter(tmp, batch.schema, compression="zstd",
                                              use_dictionary=ids)  # fmt: skip
                writer.write_batch(batch, row_group_size=max(1, batch.num_rows))
        finally:
            if writer is not None:
                writer.close()

    return write_file_atomic(path, write)
