"""Atomic file writes: a temporary file in the same folder, then a rename.

Every file mocapik writes goes through this module, so a crash leaves the old file or the whole
new one, never a part.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path


def write_text_atomic(path: Path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` so that readers see the old file or the whole new one."""
    write_bytes_atomic(path, text.encode("utf-8"))


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextmanager
def replacing(path: Path) -> Iterator[Path]:
    """A temporary file beside ``path`` that replaces it when the block ends without error.

    The caller writes (and fsyncs) it; it gets the permissions a plain ``open`` would give
    (0666 less the umask). On any error it is removed and ``path`` is untouched.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_bytes_atomic(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (same-folder temporary file, fsync, rename)."""
    with replacing(path) as tmp, open(tmp, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())


def file_sha256(path: Path) -> str:
    """The sha256 of a file's bytes, read 1 MB at a time (a large file costs no memory)."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def write_file_atomic(path: Path, write: Callable[[Path], None]) -> str:
    """Atomically create ``path`` by ``write(temporary_path)``; returns the file's sha256.

    For large outputs written in pieces (no copy of the whole file in memory).
    """
    digest = hashlib.sha256()
    with replacing(path) as tmp:
        write(tmp)
        with open(tmp, "rb+") as fh:
            for block in iter(lambda: fh.read(1 << 20), b""):
                digest.update(block)
            os.fsync(fh.fileno())
    return digest.hexdigest()


def path_inside(folder: Path, *parts: str) -> Path:
    """``folder / parts...``, refused if it would lie outside ``folder`` (ids name files).

    Raises:
        MocapikError: a part is absolute or climbs out (``..``, a link out of ``folder``).
    """
    from mocapik.errors import MocapikError

    base = Path(folder).resolve()
    path = Path(folder).joinpath(*parts)
    if not path.resolve().is_relative_to(base):
        raise MocapikError(f"{path}: would be written outside the output folder {folder} "
                           f"(from the name {'/'.join(parts)!r}); refused")  # fmt: skip
    return path
