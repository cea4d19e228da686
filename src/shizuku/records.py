"""The typed records the compiled kernels take as arguments.

A pair loop reads the same few groups of data: the particle fields, the neighbour pairs, the
kernel constants and the index sets of the step.  Each group is one ``typing.NamedTuple`` (numba
types it as a heterogeneous tuple and reads a field at no cost), so that a kernel takes a handful
of records instead of a long list of arrays, and a GPU or distributed back end can build the
same records from its own storage.  The records hold references: building one copies nothing,
and writes through its arrays change the arrays it was built from.

* :class:`Kernel` — the M4 kernel's constants and the periodic box (kernels.py);
* :class:`Pairs` — CSR neighbour lists (neighbors.py);
* :class:`Fields` — the particle arrays the step's passes read and write (state.ParticleState);
* :class:`Sets` — the step's index sets and per-particle masks (walls.py).

A kernel reads the fields it uses into local names at its top, before any loop, and uses only
those names: records it only reads may be unpacked (``start, nbr = P``), but an array it writes
is bound with a statement of its own (``rho = F.rho``).  With ``parallel=True`` numba drops
writes through a record's field inside a ``prange`` body, and through names bound by a tuple
assignment from fields (numba issues #7135 and #10338, open in numba 0.68); and fields read
inside a loop compile to another summation order under fastmath than locals do.

Records of one physical term (the position correction's settings, say) live in its module.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class Kernel(NamedTuple):
    """Kernel constants of a run (kernels.lattice_moments)."""

    h: float            # smoothing length [m]; the support is 2h
    sigma: float        # normalisation of W, 1/(pi h^3 S) [1/m^3]
    sigma_g: float      # normalisation of grad W, 1/(pi h^3 K) [1/m^3]
    sigma_v: float      # normalisation of the viscous operator, 1/(pi h^3 L) [1/m^3]
    box: np.ndarray     # (3,) period per axis, 0 = not periodic [m]


class Pairs(NamedTuple):
    """Neighbour lists in CSR form: the neighbours of a are nbr[start[a]:start[a + 1]]."""

    start: np.ndarray   # (N+1,) int64 offsets into nbr
    nbr: np.ndarray     # (M,) int32 neighbour indices (self excluded)


class Fields(NamedTuple):
    """The particle arrays of the step's passes (views of a state.ParticleState, SI units)."""

    x: np.ndarray       # (N, 3) position [m]
    v: np.ndarray       # (N, 3) velocity [m/s]
    m: np.ndarray       # (N,) mass [kg]
    rho: np.ndarray     # (N,) summation density [kg/m^3]
    p: np.ndarray       # (N,) pressure [Pa]
    mu: np.ndarray      # (N,) dynamic viscosity [Pa s]
    phase: np.ndarray   # (N,) int8: state.LIQUID, SOLID or WALL


class Sets(NamedTuple):
    """The step's index sets over the neighbour lists (walls.py), formed once per step."""

    liquid: np.ndarray        # (L,) int64 indices of the liquid particles
    near_walls: np.ndarray    # (W,) int64 wall and solid particles with liquid in their list
    liquid_w: np.ndarray      # (N,) 1.0 liquid, 0.0 wall or solid (walls.liquid_weight)
    beside_walls: np.ndarray  # (N,) bool: liquid with a wall or solid neighbour


def fields(s) -> Fields:
    """The :class:`Fields` record of a state.ParticleState (its arrays, not copies)."""
    return Fields(s.x, s.v, s.m, s.rho, s.p, s.mu, s.phase)


def pairs(nl) -> Pairs:
    """The :class:`Pairs` record of a neighbors.NeighborList."""
    return Pairs(nl.start, nl.nbr)
