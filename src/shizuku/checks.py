"""What every step must leave true, tested after it (run.Simulation.check): finite fields, no
liquid inside a wall, no liquid outside the domain.  Plain numpy and compiled kernels without
fastmath (state.all_finite, state.any_outside), so that a NaN test is not optimised away."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .state import LIQUID, WALL, all_finite, any_outside


@dataclass
class Domain:
    """The box the liquid must stay in; periodic axes wrap instead."""

    lo: np.ndarray         # (3,) [m]
    hi: np.ndarray         # (3,) [m]
    periodic: np.ndarray   # (3,) bool

    def outside(self, x: np.ndarray) -> np.ndarray:
        """Which of the points ``x`` (M, 3) lie outside [lo, hi] along a non-periodic axis."""
        out = (x < self.lo) | (x > self.hi)
        out[:, self.periodic] = False
        return out.any(axis=1)


class StepChecks:
    """The tests of a step's result: ``walls`` (geometry's wall objects), the ``domain``, and
    whether the thermal fields are checked too (``heat``)."""

    FIELDS = ("x", "v", "p", "rho")
    THERMAL = ("T", "enthalpy")

    def __init__(self, walls: list, domain: Domain, heat: bool):
        self.walls = walls
        self.domain = domain
        self.fields = self.FIELDS + (self.THERMAL if heat else ())

    def broken(self, s, t: float):
        """(what, rows) of the first failed test of the state ``s`` at time ``t``, or None.
        Wall particles do not move and take their values from the liquid: only the liquid and
        solid rows are tested for finite values."""
        for name in self.fields:
            if not all_finite(getattr(s, name), s.phase):   # (compiled, no fastmath; the rows only on failure)
                mat = np.flatnonzero(s.phase != WALL)
                a = getattr(s, name)[mat]
                bad = ~np.isfinite(a if a.ndim == 1 else a.sum(axis=1))
                return f"non-finite {name} (NaN or Inf)", mat[np.flatnonzero(bad)]
        liq = s.phase == LIQUID
        for i, w in enumerate(self.walls):
            inside = w.inside(s.x, t, rows=liq)   # (the liquid rows only, read in place)
            if inside.any():
                return f"liquid particle crossed into wall[{i}]", np.flatnonzero(inside)
        return None

    def outside(self, s) -> np.ndarray:
        """Rows of the liquid particles of ``s`` outside the domain (empty: none)."""
        d = self.domain
        if not any_outside(s.x, s.phase, d.lo, d.hi, d.periodic):
            return np.zeros(0, np.int64)
        idx = np.flatnonzero(s.phase == LIQUID)
        return idx[d.outside(s.x[idx])]
