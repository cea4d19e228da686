"""The files of one run (SPEC §3): frames and particles.pvd, diagnostics.csv, checkpoint.h5.

A :class:`RunOutput` knows where they go and how many frames are written; what goes into them
(the state, its point arrays and diagnostics rows) comes from the run loop.  Every file is
written to a temporary name and renamed (io.atomic, io.vtk, io.checkpoint)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..state import WALL
from . import checkpoint as ckpt
from . import vtk
from .diagnostics import Diagnostics

CHECKPOINT = "checkpoint.h5"


class RunOutput:
    """The output folder ``out`` of a run (None: nothing written, diagnostics kept in memory)."""

    def __init__(self, out: Path | None, frames: bool = True, include_walls: bool = True):
        self.out = Path(out) if out is not None else None
        self.frames = frames
        self.include_walls = include_walls
        self.frame = 0                              # frames (output rows) written so far
        self.pvd: list[tuple[float, str]] = []     # (time, frame file) of particles.pvd
        self.diag = Diagnostics(self.out / "diagnostics.csv" if self.out else Path("/dev/null"))

    def write_frame(self, s, t: float, point_data) -> None:
        """Frame ``self.frame`` of the state ``s`` at time ``t`` (particles in id order; walls only
        in the first, as frames/walls.vtu, unless include_walls), and particles.pvd;
        ``point_data(rows)`` gives the point arrays of those rows."""
        if self.out is not None and self.frames:
            sel = np.ones(s.n, bool) if self.include_walls else s.phase != WALL
            sel = np.flatnonzero(sel)
            sel = sel[np.argsort(s.id[sel], kind="stable")]
            name = f"frames/frame_{self.frame:05d}.vtu"
            vtk.write_vtu(self.out / name, s.x[sel], point_data(sel))
            if self.frame == 0 and not self.include_walls:
                wall = np.flatnonzero(s.phase == WALL)   # once, for pictures (walls do not move)
                vtk.write_vtu(self.out / "frames" / "walls.vtu", s.x[wall], point_data(wall))
            self.pvd.append((t, name))
            vtk.write_pvd(self.out / "particles.pvd", self.pvd)
        self.frame += 1

    def write_checkpoint(self, s, meta: dict) -> None:
        """checkpoint.h5: the state and ``meta``, with this output's frame count and pvd entries."""
        ckpt.write(self.out / CHECKPOINT, s, {**meta, "frame": self.frame, "pvd": json.dumps(self.pvd)})

    def read_checkpoint(self):
        """(state, meta) of checkpoint.h5; this output continues from its frame count and pvd."""
        s, meta = ckpt.read(self.out / CHECKPOINT)
        self.frame = int(meta["frame"])
        self.pvd = [tuple(e) for e in json.loads(meta["pvd"])]
        return s, meta
