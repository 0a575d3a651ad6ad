"""Raw files read ahead of the ingest workers, on the core that waits while a run starts.

A run with a core to spare (``--workers`` > 1) spends its first second importing scipy, which
the ingest workers need and inherit when they are forked; meanwhile the other core is idle. A
helper process forked before that import (:class:`ReadAhead`) reads and parses the raw files
then, in the order the workers take the trials, into a scratch folder: one pickle of
:func:`~mocapik.ingest.records.read_records`' result per file. A worker takes a file's records
from there when they are ready and reads the file itself when not, so the results do not
depend on how far the helper got. The helper needs pandas, not scipy.
"""

from __future__ import annotations

import hashlib
import logging
import os
import pickle
import shutil
import tempfile
import time
from pathlib import Path
from typing import Any

from mocapik.ingest.metadata import Dataset, read_dataset
from mocapik.ingest.records import TrialError, read_records
from mocapik.parallel import Forked, can_fork

STOP = "STOP"  # made in the folder when the workers are done: the helper stops
DATASET = "dataset.pkl"  # the metadata the helper read (and checked) first
MAX_WAITING = 4096  # files read and not yet taken (about 260 MB at 100 Hz) before it waits
log = logging.getLogger("mocapik")


def records_name(file: str) -> str:
    """The name of a raw file's records in the scratch folder (``file`` as trials.csv has it)."""
    return hashlib.sha1(file.encode(), usedforsecurity=False).hexdigest() + ".pkl"


def read_ahead(root: Path, folder: Path, max_waiting: int = MAX_WAITING,
               check_every: int = 64) -> int:  # fmt: skip
    """Read every listed trial's raw file into ``folder``, in the ingest workers' order.

    That order is :meth:`mocapik.ingest.metadata.Dataset.subject_rows`. A file that cannot be
    read is left to its worker, which reads it again and reports why. Every ``check_every``
    files it waits while more than ``max_waiting`` are in the folder (the workers take them
    out). Returns the number of files read.
    """
    ds = read_dataset(Path(root))
    _put(Path(folder), DATASET, ds)  # the main process would read it again: 0.1 s at paper size
    column = ds.trials["file"].to_numpy()
    files = [str(column[i]) for idx in ds.subject_rows().values() for i in idx]
    stop = Path(folder) / STOP
    done = 0
    for k, file in enumerate(files):
        while (k % check_every == 0 and len(os.listdir(folder)) > max_waiting
               and not stop.exists()):  # fmt: skip
            time.sleep(0.01)
        if stop.exists():
            break
        try:
            records = read_records(ds.spec.root / file, ds.spec)
        except (TrialError, OSError, ValueError):
            continue
        _put(Path(folder), records_name(file), records)
        done += 1
    return done


def _put(folder: Path, name: str, value: Any) -> None:
    # A scratch file of this run: renamed into place (a reader sees all of it or none), not
    # synced to disk.
    tmp = folder / f".{name}.tmp"
    tmp.write_bytes(pickle.dumps(value, protocol=5))
    os.replace(tmp, folder / name)


def take_dataset(folder: str | Path) -> Dataset | None:
    """The dataset's metadata as the helper read it (removed), or None if it has not yet.

    The same :func:`mocapik.ingest.metadata.read_dataset` of the same files as the caller's.
    """
    value = _take(Path(folder) / DATASET)
    return value if isinstance(value, Dataset) else None


def take_records(folder: str | Path, file: str) -> Any | None:
    """A file's records read ahead into ``folder`` (removed from it), or None if not there."""
    return _take(Path(folder) / records_name(file))


def _take(path: Path) -> Any | None:
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        return None
    path.unlink(missing_ok=True)
    return pickle.loads(data)


class ReadAhead:
    """The helper process and its scratch folder; :meth:`stop` ends both.

    Forks: start it while this process runs no other thread.
    """

    def __init__(self, root: Path) -> None:
        self.folder = Path(tempfile.mkdtemp(prefix="mocapik-records-"))
        self._t0 = time.perf_counter()
        self._job = Forked(read_ahead, Path(root), self.folder)

    @staticmethod
    def available() -> bool:
        """Whether this platform can fork the helper."""
        return can_fork()

    def stop(self) -> None:
        """Stop the helper, wait for it, and remove the folder with whatever is left in it."""
        try:
            (self.folder / STOP).touch()
            try:
                n = self._job.result()
                log.info("read ahead: %d raw files, in %.2f s", n, time.perf_counter() - self._t0)
            except Exception as exc:  # the workers read every file themselves
                log.info("read ahead stopped: %s", exc)
        finally:
            shutil.rmtree(self.folder, ignore_errors=True)
