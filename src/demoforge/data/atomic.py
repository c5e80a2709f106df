"""Atomic file output: write beside the target, then rename into place.

A reader never sees a half-written file at the target path: the data goes to a hidden
temporary file in the *same directory* (so the final :func:`os.replace` is a rename on one
file system, atomic on POSIX and Windows) and only a complete file is moved into place.
If writing fails, the temporary file is removed and an existing file at the target path
is left untouched. The file is fsync'd before the rename and its directory after, so a
committed file survives a power loss whole.
"""

from __future__ import annotations

import os
import uuid
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO


class AtomicOutput:
    """A temporary path beside ``target`` that is either committed or discarded.

    The temporary file is not created here: the caller creates it at :attr:`temp_path`
    (for HDF5, ``h5py.File(temp_path, "x")``), writes it, closes it, then calls
    :meth:`commit`; on any failure it calls :meth:`discard`. The name is unique, so two
    writers of the same target never share a temporary file.
    """

    def __init__(self, target: str | os.PathLike[str]) -> None:
        self.target = Path(target)
        unique = uuid.uuid4().hex[:12]
        self.temp_path = self.target.with_name(f".{self.target.name}.{unique}.tmp")
        self._done = False

    def commit(self) -> None:
        """Move the finished temporary file onto the target (replacing any old file)."""
        if self._done:
            raise RuntimeError(f"output to {self.target} was already committed or discarded")
        self._done = True
        with open(self.temp_path, "rb") as written:
            os.fsync(written.fileno())
        os.replace(self.temp_path, self.target)
        fsync_directory(self.target.parent)

    def discard(self) -> None:
        """Remove the temporary file if it exists; the target is not touched."""
        self._done = True
        try:
            self.temp_path.unlink()
        except FileNotFoundError:
            pass


def fsync_directory(path: str | os.PathLike[str]) -> None:
    """Make the entries of directory ``path`` durable (where directories can be opened)."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:  # Windows cannot open a directory; its renames are durable already
        return
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def write_file_atomic(path: str | os.PathLike[str], write: Callable[[BinaryIO], object]) -> None:
    """Create ``path`` atomically: ``write`` fills a binary temporary file, then it is committed."""
    output = AtomicOutput(path)
    try:
        with open(output.temp_path, "xb") as handle:
            write(handle)
        output.commit()
    except BaseException:
        output.discard()
        raise


def write_text_atomic(path: str | os.PathLike[str], text: str, *, encoding: str = "utf-8") -> None:
    """Write ``text`` to ``path`` atomically (complete new content or the old file)."""
    write_file_atomic(path, lambda handle: handle.write(text.encode(encoding)))
