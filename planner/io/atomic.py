"""Atomic file writes: a file is either its old self or completely new, never half written.

Exports (maps, clouds, meshes) are read by other tools, possibly while a mission is still writing;
a crash or an exception mid-write must not leave a truncated file behind. Each write goes to a
temporary file in the same folder (so the final rename stays on one file system), is flushed and
synced, then renamed over the target with :func:`os.replace`, which POSIX and Windows make atomic.
On any error the temporary file is removed and the target is untouched.
"""

from __future__ import annotations

import contextlib
import os
import secrets
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import BinaryIO


@contextlib.contextmanager
def atomic_writer(path: str | Path) -> Iterator[BinaryIO]:
    """Open a binary file that replaces ``path`` only if the ``with`` block finishes without error.

    The file gets the usual permissions (0666 minus the umask), like a plain ``open(path, "wb")``.
    """
    target = Path(path)
    tmp = target.with_name(f".{target.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    try:
        with os.fdopen(fd, "wb") as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def atomic_write_bytes(
    path: str | Path, data: bytes | memoryview | Iterable[bytes | memoryview]
) -> Path:
    """Write ``data`` (one bytes-like object, or an iterable of them written in order) to ``path``
    atomically; returns the path."""
    target = Path(path)
    with atomic_writer(target) as f:
        if isinstance(data, (bytes, bytearray, memoryview)):
            f.write(data)
        else:
            for part in data:
                f.write(part)
    return target
