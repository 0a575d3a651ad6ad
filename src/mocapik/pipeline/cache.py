"""Content-addressed stage cache, input hashing, and the run lock.

A stage's key hashes the code (every source file of the package), its parameters and its
inputs' keys (the dataset's content for ingest), so a rerun with nothing changed finds every
stage, and changing one parameter reruns only what depends on it. Entries are pickles written
atomically: a crash leaves either a complete entry or none.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
import pickle
import shutil
import time
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import Any

from mocapik import __version__
from mocapik.atomic import file_sha256, replacing, write_bytes_atomic
from mocapik.errors import MocapikError

_PACKAGE = Path(__file__).resolve().parents[1]
DATASET_FILES = ("dataset.toml", "subjects.csv", "landmarks.csv", "trials.csv")


class LockedError(MocapikError):
    """Another mocapik run holds the output folder."""


def code_hash() -> str:
    """sha256 over the package's version and source files (a code change invalidates caches)."""
    h = hashlib.sha256(__version__.encode())
    for path in sorted(_PACKAGE.rglob("*.py")):
        h.update(path.relative_to(_PACKAGE).as_posix().encode())
        h.update(path.read_bytes())
    for path in sorted(_PACKAGE.rglob("*.toml")):
        h.update(path.read_bytes())
    return h.hexdigest()


DatasetHash = tuple[str, dict[str, str]]  # the dataset's sha256, and each file's


def dataset_hash(root: Path, memo: Path | None = None) -> DatasetHash:
    """sha256 of the dataset's metadata, raw files and truth (the report reads it), per file too.

    ``memo``: a file of each file's digest with its size, modification and change times and
    inode; a file whose four are unchanged is not read again (a rerun of a large study reads
    none). The change time moves with every write to a file, even one that puts its
    modification time back. A file changed in the last :data:`SETTLE_S` is hashed again next
    time (its times may not yet tell a later write apart).
    """
    from mocapik.ingest.dataset_toml import included_files

    root = Path(root)
    files = [root / f for f in DATASET_FILES if (root / f).is_file()]
    files += included_files(root)  # a [markers] file shared by a lab's datasets, say
    for folder in (root / "raw", root / "truth"):
        if folder.is_dir():
            files += sorted(p for p in folder.rglob("*") if p.is_file())
    known = _read_memo(memo)
    kept: dict[str, list[object]] = {}
    per_file: dict[str, str] = {}
    total = hashlib.sha256()
    now = time.time()
    for path in files:
        rel = path.relative_to(root).as_posix() if path.is_relative_to(root) else path.as_posix()
        st = path.stat()
        sig: list[object] = [st.st_size, st.st_mtime_ns, st.st_ctime_ns, st.st_ino]
        old = known.get(rel)
        per_file[rel] = str(old[4]) if old is not None and old[:4] == sig else file_sha256(path)
        if now - max(st.st_mtime, st.st_ctime) > SETTLE_S:
            kept[rel] = [*sig, per_file[rel]]
        total.update(rel.encode() + b"\0" + per_file[rel].encode())
    if memo is not None and kept != known:
        try:
            write_bytes_atomic(memo, json.dumps(kept, sort_keys=True).encode())
        except OSError:  # a memo is a saving, never a reason to fail
            pass
    return total.hexdigest(), per_file


SETTLE_S = 2.0


def _read_memo(memo: Path | None) -> dict[str, list[object]]:
    if memo is None or not memo.is_file():
        return {}
    try:
        doc = json.loads(memo.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    return {str(k): v for k, v in doc.items()
            if isinstance(v, list) and len(v) == 5} if isinstance(doc, dict) else {}


def stage_key(stage: str, code: str, params: Any, inputs: list[str]) -> str:
    """The cache key of a stage."""
    doc = json.dumps({"stage": stage, "code": code, "params": params, "inputs": inputs},
                     sort_keys=True, default=str)  # fmt: skip
    return hashlib.sha256(doc.encode()).hexdigest()


class StageCache:
    """Pickled stage results under ``folder``, one file per stage and key."""

    def __init__(self, folder: Path) -> None:
        self.folder = Path(folder)

    def path(self, stage: str, key: str) -> Path:
        """Where a stage's entry lives."""
        return self.folder / f"{stage}-{key[:24]}.pkl"

    def files_folder(self, stage: str, key: str, *, fresh: bool = False) -> Path:
        """A folder for a stage's files beside its entry (complete once the entry exists).

        ``fresh``: empty it first, for a stage about to write it (what a killed run left there
        is incomplete).
        """
        folder = self.folder / f"{stage}-{key[:24]}.d"
        if fresh:
            shutil.rmtree(folder, ignore_errors=True)
        return folder

    def has(self, stage: str, key: str) -> bool:
        """Whether a complete entry exists."""
        return self.path(stage, key).is_file()

    def load(self, stage: str, key: str) -> Any:
        """A stored result.

        A result that keeps files of its own (it has ``with_folder``) is pointed at its files
        folder as it is now: the output folder, cache and all, may have moved since it was
        stored.
        """
        with self.path(stage, key).open("rb") as fh:
            value = pickle.load(fh)
        relocate = getattr(value, "with_folder", None)
        return relocate(self.files_folder(stage, key)) if callable(relocate) else value

    def store(self, stage: str, key: str, value: Any) -> None:
        """Store a result atomically (streamed: no second copy of it in memory)."""
        with replacing(self.path(stage, key)) as tmp, open(tmp, "wb") as fh:
            pickle.dump(value, fh, protocol=5)
            fh.flush()
            os.fsync(fh.fileno())


_HELD_LOCKS: set[int] = set()  # descriptors of the run locks this process holds


def _drop_inherited_locks() -> None:
    """In a forked child: close the parent's lock descriptors.

    An flock is shared by every process holding its descriptor: a worker that outlived a
    killed run kept the lock.
    """
    for fd in list(_HELD_LOCKS):
        with suppress(OSError):
            os.close(fd)
    _HELD_LOCKS.clear()


os.register_at_fork(after_in_child=_drop_inherited_locks)


@contextmanager
def run_lock(out: Path) -> Iterator[None]:
    """Hold ``out/.lock`` for the run; a second run on the same folder fails at once.

    Forked workers do not inherit the lock, so it ends with the process that took it.
    """
    out.mkdir(parents=True, exist_ok=True)
    fd = os.open(out / ".lock", os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise LockedError(
                f"{out}: another mocapik run is using this output folder (it holds "
                f"{out / '.lock'}); wait for it or choose another --out"
            ) from None
        _HELD_LOCKS.add(fd)
        os.ftruncate(fd, 0)
        os.write(fd, str(os.getpid()).encode())
        yield
    finally:
        _HELD_LOCKS.discard(fd)
        os.close(fd)
