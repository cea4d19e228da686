"""HDF5 checkpoints in two generations, each with a checksum of its contents.

``checkpoint.h5`` is the newest, ``checkpoint.prev.h5`` the one before.  A checkpoint is built in
memory, written to a temporary name and fsynced; then the newest becomes the previous and the new
one the newest (two renames: a stop between them leaves the previous generation, which
:func:`read_newest` falls back to).  Each file holds the particle arrays, the loop's counters,
the format version, the version of shizuku that wrote it and a SHA-256 of all of that;
:func:`read` checks it.
"""

from __future__ import annotations

import hashlib
import io
import json
from pathlib import Path

import h5py
import numpy as np

from ..errors import CheckpointError
from ..state import ParticleState
from .atomic import rename, tmp_path, write_staged

FORMAT_VERSION = 5   # 2: enthalpy, k, cp arrays; 3: p_capillary; 4: checksum, code version, two generations;
                     # 5: held (inlets)
CHECKPOINT = "checkpoint.h5"
PREVIOUS = "checkpoint.prev.h5"


def _norm(v):
    return v.item() if isinstance(v, np.generic) else v


def checksum(arrays: dict[str, np.ndarray], meta: dict) -> str:
    """SHA-256 of the arrays (name, dtype, shape, bytes, in name order) and of the other
    attributes (as JSON with sorted keys)."""
    h = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(f"{name}:{a.dtype.str}:{a.shape}".encode())
        h.update(a.tobytes())
    h.update(json.dumps({k: _norm(v) for k, v in meta.items() if k != "checksum"}, sort_keys=True).encode())
    return h.hexdigest()


def _all_arrays(particles: dict, loop: dict) -> dict:
    return {**{f"particles/{k}": a for k, a in particles.items()}, **{f"loop/{k}": a for k, a in loop.items()}}


def encode(s: ParticleState, meta: dict) -> bytes:
    """The checkpoint file's bytes: an HDF5 image built in memory (h5py on a BytesIO), so that
    the file system sees one plain write whose failure :mod:`io.atomic` reports.  ``meta``'s
    numbers and strings become attributes, its arrays datasets of the group ``loop``."""
    from .. import __version__

    loop = {k: v for k, v in meta.items() if isinstance(v, np.ndarray)}
    attrs = {k: v for k, v in meta.items() if k not in loop}
    attrs.update(format_version=FORMAT_VERSION, shizuku_version=__version__)
    attrs["checksum"] = checksum(_all_arrays(s.arrays(), loop), attrs)
    buf = io.BytesIO()
    with h5py.File(buf, "w") as f:
        for k, v in attrs.items():
            f.attrs[k] = v
        for group, arrays in (("particles", s.arrays()), ("loop", loop)):
            g = f.create_group(group)
            for name, a in arrays.items():
                g.create_dataset(name, data=a)
    return buf.getvalue()


def write(out: Path, s: ParticleState, meta: dict) -> int:
    """A new newest checkpoint in ``out``; the newest so far becomes the previous one.  Returns
    its size [bytes]."""
    out = Path(out)
    cur, prev = out / CHECKPOINT, out / PREVIOUS
    data = encode(s, meta)
    staged = write_staged(cur, data)
    if cur.exists():
        rename(cur, prev)
    rename(staged, cur)
    return len(data)


def read(path: Path) -> tuple[ParticleState, dict]:
    """The state and attributes of one checkpoint file, checked: a file that is missing, not
    HDF5, truncated, incomplete or whose checksum differs raises :class:`CheckpointError`
    naming it and the damage; another format version too (it is not damage: no fallback)."""
    path = Path(path)
    if not path.exists():
        raise CheckpointError(f"checkpoint {str(path)!r} does not exist")
    try:
        with h5py.File(path, "r") as f:
            meta = {k: _norm(v) for k, v in f.attrs.items()}
            version = meta.get("format_version")
            if version != FORMAT_VERSION:
                err = CheckpointError(f"checkpoint {str(path)!r} has format version {version}, this shizuku reads "
                                      f"version {FORMAT_VERSION}: resume it with the shizuku that wrote it, or rerun")
                err.other_format = True
                raise err
            arrays = {k: np.ascontiguousarray(f["particles"][k][...]) for k in f["particles"]}
            loop = {k: np.ascontiguousarray(f["loop"][k][...]) for k in f["loop"]} if "loop" in f else {}
    except CheckpointError:
        raise
    except Exception as exc:   # h5py reports truncation and damaged metadata as OSError, KeyError, ...
        raise CheckpointError(f"checkpoint {str(path)!r} is damaged: it cannot be read as HDF5 "
                              f"({type(exc).__name__}: {exc}); the file is {path.stat().st_size} bytes") from None
    if "checksum" not in meta or checksum(_all_arrays(arrays, loop), meta) != meta["checksum"]:
        raise CheckpointError(f"checkpoint {str(path)!r} is damaged: its contents do not match the checksum written "
                              "with them (altered on disk)")
    try:
        state = ParticleState(arrays)
    except ValueError as exc:
        raise CheckpointError(f"checkpoint {str(path)!r} is incomplete: {exc}") from None
    return state, {**meta, **loop}


def read_newest(out: Path, log=None) -> tuple[ParticleState, dict, Path]:
    """The newest checkpoint of ``out`` that is intact: ``checkpoint.h5``, or with a warning
    (``log``) ``checkpoint.prev.h5`` where the newest is damaged or missing.  Raises
    :class:`CheckpointError` naming both files and their damage where neither can be used."""
    out = Path(out)
    log = log or (lambda m: None)
    for stale in out.glob(f".{CHECKPOINT}.tmp*"):   # a write that a stop cut short
        try:
            stale.unlink(missing_ok=True)
        except OSError:
            pass   # (a read-only directory: the run's first write says so)
    errors = []
    for path in (out / CHECKPOINT, out / PREVIOUS):
        try:
            s, meta = read(path)
        except CheckpointError as exc:
            if getattr(exc, "other_format", False):
                raise
            errors.append(str(exc))
            continue
        if errors:
            log(f"warning: {errors[0]}; resuming from the previous checkpoint {str(path)!r} "
                f"(t = {float(meta['time']):.6g} s) instead")
        return s, meta, path
    raise CheckpointError("; ".join(errors) + ". No intact checkpoint is left to resume from: rerun the case "
                          "(shizuku run CASE --out DIR --force).")


def has_checkpoint(out: Path) -> bool:
    out = Path(out)
    return (out / CHECKPOINT).exists() or (out / PREVIOUS).exists()


__all__ = ["CHECKPOINT", "PREVIOUS", "FORMAT_VERSION", "checksum", "encode", "write", "read", "read_newest",
           "has_checkpoint", "tmp_path"]
