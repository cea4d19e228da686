"""Particle arrays.  One flat set holds liquid, solid and wall particles; ``phase`` says which.

Per-particle material properties (viscosity, temperature, ...) are arrays so that mixtures,
phase change and temperature-dependent properties need no change of layout.
"""

from __future__ import annotations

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
    blow-up check (Simulation.check) runs it before it forms any index list (one pass, no
    temporary arrays)."""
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


# the per-particle arrays of a state: name -> (unit and meaning, dtype, column count or 0)
FIELDS = {
    "x": ("(N, 3) position [m]", np.float64, 3),
    "v": ("(N, 3) velocity [m/s]", np.float64, 3),
    "m": ("(N,) mass [kg]", np.float64, 0),
    "rho": ("(N,) summation density [kg/m^3]", np.float64, 0),
    "p": ("(N,) pressure P, sum of the correction's increments [Pa]", np.float64, 0),
    "p_capillary": ("(N,) the Laplace-pressure part Pi of P (physics/laplace_pressure.py; 0 otherwise) [Pa]",
                    np.float64, 0),
    "mu": ("(N,) dynamic viscosity [Pa s]", np.float64, 0),
    "T": ("(N,) temperature [degC]", np.float64, 0),
    "enthalpy": ("(N,) specific enthalpy [J/kg], 0 = solid at the melting point (phase_change.py)", np.float64, 0),
    "k": ("(N,) thermal conductivity [W/(m K)] (by phase and material)", np.float64, 0),
    "cp": ("(N,) specific heat [J/(kg K)] (by phase and material)", np.float64, 0),
    "phase": ("(N,) int8: LIQUID, SOLID or WALL", np.int8, 0),
    "id": ("(N,) int64 permanent particle number", np.int64, 0),
    "tag": ("(N,) int32 body of origin / colouring", np.int32, 0),
    "release": ("(N,) time at which a wall particle is removed (gates) [s]; inf = never", np.float64, 0),
    "held": ("(N,) int16 index k of the [[inlet]] whose buffer holds the particle, -2 - k for liquid carried out "
             "again by it (inflow.py); -1 = none", np.int16, 0),
}


class ParticleState:
    """The particle arrays of a run, one attribute per entry of :data:`FIELDS` (``s.x``, ``s.p``,
    ...), all with the same number of rows."""

    x: np.ndarray
    v: np.ndarray
    m: np.ndarray
    rho: np.ndarray
    p: np.ndarray
    p_capillary: np.ndarray
    mu: np.ndarray
    T: np.ndarray
    enthalpy: np.ndarray
    k: np.ndarray
    cp: np.ndarray
    phase: np.ndarray
    id: np.ndarray
    tag: np.ndarray
    release: np.ndarray
    held: np.ndarray

    __doc__ += "\n\n    The arrays (shape, unit and meaning):\n\n" + "\n".join(
        f"    - ``{name}``: {meaning}" for name, (meaning, _, _) in FIELDS.items()) + "\n"

    def __init__(self, arrays: dict[str, np.ndarray]):
        """From a mapping with every name of :data:`FIELDS` (and no other)."""
        if set(arrays) != set(FIELDS):
            raise ValueError(f"a particle state needs the arrays {sorted(FIELDS)}; got {sorted(arrays)}")
        for name in FIELDS:
            setattr(self, name, arrays[name])

    def __repr__(self) -> str:
        return f"ParticleState(n={self.n})"

    @property
    def n(self) -> int:
        """The number of particles N (rows of every array)."""
        return self.x.shape[0]

    def arrays(self) -> dict[str, np.ndarray]:
        """Field name -> its array (the arrays themselves, not copies)."""
        return {name: getattr(self, name) for name in FIELDS}

    def head(self, n: int) -> "ParticleState":
        """Views of the first ``n`` rows of every array (writes go through)."""
        return ParticleState({name: a[:n] for name, a in self.arrays().items()})

    def permute(self, order: np.ndarray) -> None:
        """Reorder every per-particle array (cell-order storage after a counting sort)."""
        for name, a in self.arrays().items():
            setattr(self, name, np.ascontiguousarray(a[order]))

    def permute_head(self, order: np.ndarray) -> None:
        """Reorder the first ``order.size`` rows of every per-particle array (in place, a numba
        gather: numpy's a[:m] = a[:m][order] makes two copies)."""
        for a in self.arrays().values():
            (_gather_rows_2d if a.ndim == 2 else _gather_rows_1d)(a, order)

    def keep(self, mask: np.ndarray) -> None:
        """Keep the rows where the boolean (N,) ``mask`` is true (every array)."""
        for name, a in self.arrays().items():
            setattr(self, name, np.ascontiguousarray(a[mask]))

    def append(self, other: "ParticleState") -> None:
        """Add the rows of ``other`` after these (every array)."""
        for name, a in self.arrays().items():
            setattr(self, name, np.concatenate([a, getattr(other, name)]))

    @property
    def liquid(self) -> np.ndarray:
        """(N,) bool: the liquid particles."""
        return self.phase == LIQUID

    @classmethod
    def concatenate(cls, parts: list["ParticleState"]) -> "ParticleState":
        """One state of the rows of ``parts``, in order."""
        return cls({name: np.concatenate([getattr(p, name) for p in parts]) for name in FIELDS})

    # the value of each field in a new block where none is given
    BLOCK_DEFAULTS = {"v": 0.0, "p": 0.0, "p_capillary": 0.0, "enthalpy": 0.0, "k": 0.0, "cp": 0.0, "id": 0, "tag": 0, "release": np.inf,
                      "held": -1}

    @classmethod
    def block(cls, x: np.ndarray, values: dict, v=None) -> "ParticleState":
        """A block of particles at the positions ``x`` (N, 3), every other field constant:
        ``values`` maps field names (:data:`FIELDS`) to their value, which every particle takes
        (phase, m, rho, mu and T have no default, the others BLOCK_DEFAULTS); ``v``: a velocity
        (3,) for all [m/s]."""
        unknown = set(values) - set(FIELDS)
        if unknown:
            raise ValueError(f"unknown particle fields {sorted(unknown)}; known: {sorted(FIELDS)}")
        given = {**cls.BLOCK_DEFAULTS, **values}
        missing = set(FIELDS) - set(given) - {"x", "v"}
        if missing:
            raise ValueError(f"a block needs values for {sorted(missing)}")
        n = x.shape[0]
        arrays = {"x": np.ascontiguousarray(x, dtype=np.float64),
                  "v": np.zeros((n, 3)) if v is None else np.tile(np.asarray(v, float), (n, 1))}
        for name, (_, dtype, _) in FIELDS.items():
            if name not in arrays:
                arrays[name] = np.full(n, given[name], dtype=dtype)
        return cls(arrays)
