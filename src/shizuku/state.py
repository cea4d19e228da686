"""Particle arrays.  One flat set holds liquid, solid and wall particles; ``phase`` says which.

Per-particle material properties (viscosity, temperature, ...) are arrays so that mixtures,
phase change and temperature-dependent properties need no change of layout.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np
from numba import njit, prange

LIQUID = np.int8(0)
SOLID = np.int8(1)
WALL = np.int8(2)
PHASE_NAMES = {"liquid": int(LIQUID), "solid": int(SOLID), "wall": int(WALL)}


@njit(parallel=True, cache=True)
def _gather_rows_1d(a, order):
    """a[:m] = a[:m][order] in place (m = order.size), through a scratch copy, in parallel."""
    m = order.shape[0]
    buf = np.empty(m, a.dtype)
    for i in prange(m):
        buf[i] = a[order[i]]
    for i in prange(m):
        a[i] = buf[i]


@njit(parallel=True, cache=True)
def _gather_rows_2d(a, order):
    """The rows of a 2-D array: a[:m] = a[:m][order] in place."""
    m = order.shape[0]
    buf = np.empty((m, a.shape[1]), a.dtype)
    for i in prange(m):
        for k in range(a.shape[1]):
            buf[i, k] = a[order[i], k]
    for i in prange(m):
        for k in range(a.shape[1]):
            a[i, k] = buf[i, k]


@njit(cache=True)
def all_finite(a, phase):
    """Whether every value of the non-wall rows of ``a`` ((N,) or (N, k)) is finite.  Compiled
    without fastmath, which would let LLVM assume there is no NaN and drop the test; the step's
    blow-up check (Simulation.check) runs it before it forms any index list (numpy took 0.39 ms
    for x, v, P and rho on the dam break's 22,000 active rows)."""
    b = a.reshape((a.shape[0], -1))
    for i in range(b.shape[0]):
        if phase[i] == WALL:
            continue
        for k in range(b.shape[1]):
            if not np.isfinite(b[i, k]):
                return False
    return True


@njit(cache=True)
def any_outside(x, phase, lo, hi, periodic):
    """Whether a liquid particle lies outside [lo, hi] along a non-periodic axis (no fastmath:
    a NaN position counts as outside)."""
    for i in range(x.shape[0]):
        if phase[i] != LIQUID:
            continue
        for k in range(3):
            if not periodic[k] and not (x[i, k] >= lo[k] and x[i, k] <= hi[k]):
                return True
    return False


@dataclass
class ParticleState:
    x: np.ndarray          # (N, 3) position [m]
    v: np.ndarray          # (N, 3) velocity [m/s]
    m: np.ndarray          # (N,) mass [kg]
    rho: np.ndarray        # (N,) summation density [kg/m^3]
    p: np.ndarray          # (N,) pressure P, sum of the correction's increments [Pa]
    mu: np.ndarray         # (N,) dynamic viscosity [Pa s]
    T: np.ndarray          # (N,) temperature [degC]
    enthalpy: np.ndarray   # (N,) specific enthalpy [J/kg], 0 = solid at the melting point (phase_change.py)
    k: np.ndarray          # (N,) thermal conductivity [W/(m K)] (by phase and material)
    cp: np.ndarray         # (N,) specific heat [J/(kg K)] (by phase and material)
    phase: np.ndarray      # (N,) int8: LIQUID, SOLID or WALL
    id: np.ndarray         # (N,) int64 permanent particle number
    tag: np.ndarray        # (N,) int32 body of origin / colouring
    release: np.ndarray    # (N,) time at which a wall particle is removed (gates) [s]; inf = never

    @property
    def n(self) -> int:
        return self.x.shape[0]

    def arrays(self) -> dict[str, np.ndarray]:
        return {f.name: getattr(self, f.name) for f in fields(self)}

    def head(self, n: int) -> "ParticleState":
        """Views of the first ``n`` rows of every array (writes go through)."""
        return ParticleState(**{name: a[:n] for name, a in self.arrays().items()})

    def permute(self, order: np.ndarray) -> None:
        """Reorder every per-particle array (cell-order storage after a counting sort)."""
        for name, a in self.arrays().items():
            setattr(self, name, np.ascontiguousarray(a[order]))

    def permute_head(self, order: np.ndarray) -> None:
        """Reorder the first ``order.size`` rows of every per-particle array (in place; a numba
        gather, 4x faster than numpy's a[:m] = a[:m][order] on the film's 264,000-row head)."""
        for a in self.arrays().values():
            (_gather_rows_2d if a.ndim == 2 else _gather_rows_1d)(a, order)

    def keep(self, mask: np.ndarray) -> None:
        for name, a in self.arrays().items():
            setattr(self, name, np.ascontiguousarray(a[mask]))

    @property
    def liquid(self) -> np.ndarray:
        return self.phase == LIQUID

    @classmethod
    def concatenate(cls, parts: list["ParticleState"]) -> "ParticleState":
        return cls(**{f.name: np.concatenate([getattr(p, f.name) for p in parts]) for f in fields(cls)})

    @classmethod
    def block(cls, x: np.ndarray, *, phase, m, rho, mu, T, tag=0, v=None, release=np.inf, enthalpy=0.0,
              k=0.0, cp=0.0) -> "ParticleState":
        n = x.shape[0]
        full = lambda val, dt=np.float64: np.full(n, val, dtype=dt)  # noqa: E731
        return cls(
            x=np.ascontiguousarray(x, dtype=np.float64),
            v=np.zeros((n, 3)) if v is None else np.tile(np.asarray(v, float), (n, 1)),
            m=full(m), rho=full(rho), p=full(0.0), mu=full(mu), T=full(T), enthalpy=full(enthalpy),
            k=full(k), cp=full(cp),
            phase=full(phase, np.int8), id=np.zeros(n, np.int64), tag=full(tag, np.int32),
            release=full(release),
        )
