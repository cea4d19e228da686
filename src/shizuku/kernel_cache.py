"""numba's on-disk cache of the package's kernels, kept consistent with the package's sources.

The kernels are compiled with ``cache=True``: numba keeps the machine code of each function in
``__pycache__`` beside its module and reuses it while that module's file is unchanged.  It does
not look at the other files a function calls into (numba's documentation, "Notes on Caching",
cache limitations: "cache invalidation fails to recognize changes in symbols defined in a
different file"), so after an edit of, say, ``neighbors.py`` the correction loop of
``pressure_correction.py`` would go on running the old neighbour code it inlined.  An
installation from PyPI rewrites every file, which renews every module's stamp; an editable
checkout does not.  :func:`drop_stale` therefore keeps a digest of all the package's sources
(and numba's version) beside the cache and, where it no longer matches, deletes the package's
cached kernels before any is loaded: the next call of each kernel compiles it afresh.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent
STAMP = "kernel-sources.sha1"   # in the package's top __pycache__


def source_digest(package: Path = PACKAGE) -> str:
    """SHA-1 over the relative path and bytes of every ``.py`` file under ``package`` and numba's version."""
    import numba

    h = hashlib.sha1(numba.__version__.encode())
    for f in sorted(package.rglob("*.py")):
        h.update(str(f.relative_to(package)).encode())
        h.update(f.read_bytes())
    return h.hexdigest()


def drop_stale(package: Path = PACKAGE) -> bool:
    """Delete the cached kernels (``*.nbi``, ``*.nbc`` in the package's ``__pycache__`` folders)
    unless they were compiled from the sources as they are now; returns whether it deleted.
    A package folder that cannot be written (numba then caches elsewhere) is left as it is."""
    package = Path(package)
    stamp = package / "__pycache__" / STAMP
    digest = source_digest(package)
    try:
        if stamp.read_text() == digest:
            return False
    except OSError:
        pass
    try:
        for f in package.rglob("__pycache__/*.nb[ic]"):
            f.unlink(missing_ok=True)
        stamp.parent.mkdir(exist_ok=True)
        tmp = stamp.with_name(f"{STAMP}.{os.getpid()}")
        tmp.write_text(digest)
        os.replace(tmp, stamp)
    except OSError:
        return False
    return True
