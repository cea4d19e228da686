"""Write-then-rename: a file is either its old self or complete, never half-written.

A write that fails (no space, no permission, the directory gone) removes its temporary file and
raises :class:`~shizuku.errors.OutputError` saying what, where, why and how much space it
needed; the file it was to replace is untouched."""

from __future__ import annotations

import errno
import os
import shutil
from pathlib import Path

from ..errors import OutputError


def tmp_path(path: Path) -> Path:
    return path.with_name(f".{path.name}.tmp{os.getpid()}")


def free_bytes(path: Path) -> int | None:
    """Free space [bytes] of the file system holding ``path`` (or its nearest existing parent)."""
    p = Path(path)
    while not p.exists() and p != p.parent:
        p = p.parent
    try:
        return shutil.disk_usage(p).free
    except OSError:
        return None


def output_error(path: Path, exc: OSError, needed: int | None = None) -> OutputError:
    """The error of a failed write of ``path`` (``needed``: its size [bytes]): what, where, why,
    the space it needed and had, and ``advice`` (what to fix) as an attribute."""
    path = Path(path)
    reason = exc.strerror or str(exc)
    space = ""
    if exc.errno in (errno.ENOSPC, errno.EDQUOT):
        free = free_bytes(path.parent)
        space = (f"; it needed {needed / 1e6:.3g} MB" if needed is not None else "") + (
            f" and {free / 1e6:.3g} MB are free there" if free is not None else "")
        advice = "free some space (or set output.frames = false for fewer files)"
    elif exc.errno in (errno.EACCES, errno.EPERM, errno.EROFS):
        advice = "make the directory writable"
    elif exc.errno == errno.ENOENT or not path.parent.exists():
        advice = f"restore the directory {str(path.parent)!r}"
    else:
        advice = "fix the cause"
    err = OutputError(f"cannot write {str(path)!r}: {reason}{space}.")
    err.advice = advice
    return err


def write_staged(path: Path, data: bytes) -> Path:
    """``data`` written and fsynced under ``path``'s temporary name, which is returned (the caller
    renames it); on failure the temporary file is removed and :class:`OutputError` raised."""
    path = Path(path)
    tmp = tmp_path(path)
    try:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
    except OSError as exc:
        try:
            tmp.unlink(missing_ok=True)
        except OSError:
            pass
        raise output_error(path, exc, len(data)) from None
    return tmp


def write_bytes(path: Path, data: bytes) -> int:
    """``data`` as the file ``path``, atomically; returns its size [bytes]."""
    path = Path(path)
    tmp = write_staged(path, data)
    try:
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise output_error(path, exc, len(data)) from None
    return len(data)


def write_text(path: Path, text: str) -> int:
    return write_bytes(path, text.encode())


def rename(src: Path, dst: Path) -> None:
    """os.replace with the same error as a failed write."""
    try:
        os.replace(src, dst)
    except OSError as exc:
        raise output_error(Path(dst), exc) from None
