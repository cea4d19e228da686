"""The run loop's parts that are not physics: its counters and the active region of the arrays.

* :class:`RunStats` — the run's totals (checkpointed, summarised in summary.json);
* :class:`IntervalStats` — the counters of one output interval (a diagnostics row);
* :class:`ActiveRegion` — which wall particles can neighbour the liquid before the next selection:
  they and the liquid and solid form the head of the state, the far walls stay behind it;
* :func:`return_freed_memory` — large arrays go back to the system when they are freed.
"""

from __future__ import annotations

import ctypes
import sys
from dataclasses import asdict, dataclass, field, fields
from fractions import Fraction

import numpy as np

from .state import WALL


@dataclass
class RunStats:
    """Totals over the run (checkpointed: :meth:`to_dict` / :meth:`from_dict`, JSON keys as here)."""

    sweeps_total: int = 0                # correction sweeps over all steps
    steps_total: int = 0
    density_error_max: float = 0.0       # largest density error of a converged step
    nonconverged_total: int = 0          # steps that ended at the sweep cap
    consecutive_nonconverged: int = 0    # such steps in a row, up to the last
    wall_time: float = 0.0               # wall seconds of stepping [s]
    removed: int = 0                     # particles removed on leaving the domain
    wall_guard_corrections: int = 0      # liquid particles the wall guard pushed out of walls (accepted steps)
    viscous_dissipation: float = 0.0     # kinetic energy the viscous term has taken from the liquid [J]
    retries: int = 0                     # failed steps taken again with a smaller dt (time.retries)
    inlet_layers: list = field(default_factory=list)   # layers each inlet has made (openings.py)
    outlet_particles: int = 0
    inlet_mass_exact: str = "0"          # liquid the inlets have released into the run [kg], an exact fraction
    outlet_mass_exact: str = "0"         # liquid the outlets have taken out [kg], the same (openings.exact_mass)
    next_id: int = 0                     # the id of the next particle an inlet makes
    wall_heat: list = field(default_factory=list)   # heat each wall has given the liquid and solid [J] (heat on)
    enthalpy_out: float = 0.0            # enthalpy m h of the liquid removed (domain exits, outlets) [J]

    def add_step(self, info) -> None:
        """Count one step's step.StepInfo."""
        self.sweeps_total += info.sweeps
        self.steps_total += 1
        self.viscous_dissipation -= info.viscous_work
        if info.wall_heat is not None:
            self.wall_heat = [a + float(b) for a, b in zip(self.heat_by_wall(len(info.wall_heat)), info.wall_heat)]
        if info.converged:
            self.density_error_max = max(self.density_error_max, info.density_error)
            self.consecutive_nonconverged = 0
        else:
            self.nonconverged_total += 1
            self.consecutive_nonconverged += 1

    def heat_by_wall(self, n: int) -> list:
        """:attr:`wall_heat` for ``n`` walls [J] (0 for a wall before the first step with heat)."""
        return list(self.wall_heat) + [0.0] * (n - len(self.wall_heat))

    @property
    def inlet_mass(self) -> float:
        """The liquid the inlets have released into the run [kg]."""
        return float(Fraction(self.inlet_mass_exact))

    @property
    def outlet_mass(self) -> float:
        """The liquid the outlets have taken out [kg]."""
        return float(Fraction(self.outlet_mass_exact))

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "RunStats":
        known = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in d.items() if k in known})


@dataclass
class IntervalStats:
    """The counters of the current output interval (reset after each diagnostics row)."""

    sweeps: int = 0
    steps: int = 0
    sweeps_max: int = 0
    err_max: float = 0.0
    nonconv: int = 0
    retries: int = 0
    start: float = 0.0          # simulated time the interval began [s]
    inlet_mass: float = 0.0     # liquid released by the inlets in it [kg]
    guard_moves: int = 0        # liquid particles the wall guard moved in its steps

    def add_step(self, info) -> None:
        self.sweeps += info.sweeps
        self.steps += 1
        self.sweeps_max = max(self.sweeps_max, info.sweeps)
        self.err_max = max(self.err_max, info.density_error)
        if not info.converged:
            self.nonconv += 1

    @property
    def sweeps_mean(self) -> float:
        return self.sweeps / self.steps if self.steps else 0.0


class ActiveRegion:
    """The wall particles that can neighbour the liquid (and solid) before the next selection,
    kept at the head of the state with every liquid and solid particle.  The region is the
    bounding box of the non-wall particles grown by MARGIN + 1 list radii; it is chosen again (one
    full permutation) only when that bounding box comes within one list radius of its edge, or
    when the particle count changed.  The film's slope is mostly wall particles far from the
    liquid, which are then neither sorted nor permuted at a rebuild."""

    MARGIN = 4.0   # list radii between the liquid's bounding box and the active region's edge

    def __init__(self):
        self.n_active = 0
        self._box = None   # (lo, hi, particle count) of the last selection

    def reset(self) -> None:
        """Choose the region again at the next :meth:`select`."""
        self._box = None

    def to_dict(self) -> dict:
        """The region as JSON-able values (checkpoints)."""
        box = None if self._box is None else [list(map(float, self._box[0])), list(map(float, self._box[1])),
                                              int(self._box[2])]
        return {"n_active": int(self.n_active), "box": box}

    @classmethod
    def from_dict(cls, d: dict) -> "ActiveRegion":
        r = cls()
        r.n_active = int(d["n_active"])
        b = d["box"]
        r._box = None if b is None else (np.asarray(b[0], float), np.asarray(b[1], float), int(b[2]))
        return r

    def select(self, s, radius: float, periodic) -> bool:
        """Bring the active particles of the state ``s`` to its head (n_active of them); returns
        whether the whole state was permuted."""
        box = self._box
        if box is not None and box[2] == s.n:
            # every liquid and solid particle is in the head since the last selection
            na = self.n_active
            x = s.x[:na][s.phase[:na] != WALL]
            if x.shape[0] and np.all(x.min(axis=0) - radius >= box[0]) and np.all(x.max(axis=0) + radius <= box[1]):
                return False
        mat = s.phase != WALL
        per = np.asarray(periodic)
        if not mat.any() or not (s.phase == WALL).any() or per.any():
            self.n_active, self._box = s.n, None    # (a periodic image may be anywhere)
            return False
        lo, hi = s.x[mat].min(axis=0), s.x[mat].max(axis=0)
        grow = (self.MARGIN + 1.0) * radius
        blo, bhi = lo - grow, hi + grow
        active = mat | np.all((s.x >= blo) & (s.x <= bhi), axis=1)
        s.permute(np.concatenate([np.flatnonzero(active), np.flatnonzero(~active)]))
        self.n_active = int(active.sum())
        self._box = (blo, bhi, s.n)
        return True


M_TRIM_THRESHOLD = -1          # glibc mallopt parameters (malloc.h)
M_MMAP_THRESHOLD = -3
MMAP_THRESHOLD = 16 << 20      # allocations of this many bytes or more are mapped on their own [B]


def return_freed_memory() -> bool:
    """Have glibc map every allocation of MMAP_THRESHOLD bytes or more on its own, so that it
    goes back to the system when freed (mallopt(M_MMAP_THRESHOLD), glibc's malloc(3)).  Without
    it glibc raises the threshold to the size of each large block freed, up to 32 MB, and serves
    later arrays below that from its heap, which it does not give back: the step's large
    temporary arrays (numpy's and the compiled kernels', which allocate through malloc too) then
    stay resident after use and add to the next peak (at 300k liquid particles of the dam
    break, 9 % of the peak memory).  Smaller arrays stay on the heap, which reuses them without
    a page fault (a threshold of 1 MB costs the 8,000-particle dam break 10-15 % of its step).
    Returns whether it was set (False off glibc)."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL("libc.so.6")
        # (a fixed threshold also fixes the heap's trim threshold, at 128 kB: kept at twice the
        # map threshold, as glibc's own adjustment would, the heap is not shrunk and regrown)
        return bool(libc.mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD)) and bool(
            libc.mallopt(M_TRIM_THRESHOLD, 2 * MMAP_THRESHOLD))
    except (OSError, AttributeError):
        return False
