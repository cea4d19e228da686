"""The files of one run (SPEC §3): frames and particles.pvd, diagnostics.csv, checkpoint.h5.

A :class:`RunOutput` knows where they go and how many frames are written; what goes into them
(the state, its point arrays and diagnostics rows) comes from the run loop.  Every file is
written to a temporary name and renamed (io.atomic, io.vtk, io.checkpoint)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..state import WALL
from ..errors import OutputError
from . import checkpoint as ckpt
from . import vtk
from .atomic import free_bytes
from .diagnostics import Diagnostics

CHECKPOINT, PREVIOUS = ckpt.CHECKPOINT, ckpt.PREVIOUS


class RunOutput:
    """The output folder ``out`` of a run (None: nothing written, diagnostics kept in memory)."""

    def __init__(self, out: Path | None, frames: bool = True, include_walls: bool = True):
        self.out = Path(out) if out is not None else None
        self.frames = frames
        self.include_walls = include_walls
        self.frame = 0                              # frames (output rows) written so far
        self.pvd: list[tuple[float, str]] = []     # (time, frame file) of particles.pvd
        self.diag = Diagnostics(self.out / "diagnostics.csv" if self.out else Path("/dev/null"))
        self.written = 0        # bytes written for the output row under way
        self.last_output = 0    # bytes the last whole output row wrote (frame, pvd, table, checkpoint)
        self.warned_space = False

    LOW_SPACE_ROWS = 10   # warn when the disk holds fewer output rows than this

    def check_space(self, log) -> None:
        """Before an output row: stop (OutputError) where the disk has less free space than the
        last row wrote, and warn once (``log``) where it holds fewer than LOW_SPACE_ROWS more."""
        if self.out is None or self.last_output == 0:
            return
        free = free_bytes(self.out)
        if free is None:
            return
        if free < self.last_output:
            err = OutputError(f"the disk holding {str(self.out)!r} has {free / 1e6:.3g} MB free, less than the last "
                              f"output row wrote ({self.last_output / 1e6:.3g} MB of frame, table and checkpoint), "
                              "so nothing more was written.")
            err.advice = "free some space (or set output.frames = false for fewer files)"
            raise err
        if free < self.LOW_SPACE_ROWS * self.last_output and not self.warned_space:
            self.warned_space = True
            log(f"warning: the disk holding {str(self.out)!r} has {free / 1e6:.3g} MB free, room for about "
                f"{free // self.last_output} more output rows of {self.last_output / 1e6:.3g} MB")

    def end_row(self) -> None:
        """An output row is complete: its size is the next check's measure."""
        self.last_output, self.written = self.written, 0

    def write_frame(self, s, t: float, point_data) -> None:
        """Frame ``self.frame`` of the state ``s`` at time ``t`` (particles in id order; walls only
        in the first, as frames/walls.vtu, unless include_walls), and particles.pvd;
        ``point_data(rows)`` gives the point arrays of those rows."""
        if self.out is not None and self.frames:
            sel = np.ones(s.n, bool) if self.include_walls else s.phase != WALL
            sel = np.flatnonzero(sel)
            sel = sel[np.argsort(s.id[sel], kind="stable")]
            name = f"frames/frame_{self.frame:05d}.vtu"
            self.written += vtk.write_vtu(self.out / name, s.x[sel], point_data(sel))
            if self.frame == 0 and not self.include_walls:
                wall = np.flatnonzero(s.phase == WALL)   # once, for pictures (walls do not move)
                vtk.write_vtu(self.out / "frames" / "walls.vtu", s.x[wall], point_data(wall))
            self.pvd.append((t, name))
            self.written += vtk.write_pvd(self.out / "particles.pvd", self.pvd)
        self.frame += 1

    def write_checkpoint(self, s, meta: dict) -> None:
        """A new checkpoint.h5 (the last one kept as checkpoint.prev.h5): the state and ``meta``
        (the loop's counters, this output's ``frame`` count and ``pvd`` entries among them)."""
        self.written += ckpt.write(self.out, s, meta)

    def read_checkpoint(self, log=None):
        """(state, meta) of the newest intact checkpoint (io.checkpoint.read_newest, which warns
        through ``log`` where it falls back)."""
        s, meta, _ = ckpt.read_newest(self.out, log)
        return s, meta
