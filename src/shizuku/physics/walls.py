"""Wall particles' values extrapolated from the liquid around them (Adami, Hu & Adams 2012,
J. Comput. Phys. 231, 7057):

    q_w = (sum_f q_f W_wf + b . sum_f (r_w - r_f) W_wf) / sum_f W_wf

with b = rho0 g for the pressure (eq. 27) and b = 0 for the velocity (eq. 23, the ghost velocity
being minus this average for a wall at rest)."""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from ..kernels import pair_vector, w
from ..state import LIQUID, SOLID


@njit(inline="always", fastmath=True, cache=True)
def extrapolation_row(x, liquid_w, start, nbr, a, h, sigma, box, q, body, out, vector):
    """One wall row of :func:`extrapolate_from_liquid`; ``vector``: q has 3 columns (else 1), a
    constant at each call, so that the compiled loop carries only its own sums."""
    a0 = 0.0   # scalar accumulators: no allocation in the hot loop
    a1 = 0.0
    a2 = 0.0
    den = 0.0
    for k in range(start[a], start[a + 1]):
        b = nbr[k]
        dx, dy, dz = pair_vector(x, x, a, b, box)
        wab = w(np.sqrt(dx * dx + dy * dy + dz * dz), h, sigma) * liquid_w[b]
        a0 += (q[b, 0] + body[0] * dx + body[1] * dy + body[2] * dz) * wab
        if vector:
            a1 += q[b, 1] * wab
            a2 += q[b, 2] * wab
        den += wab
    inv = 1.0 / den if den > 0.0 else 0.0
    out[a, 0] = a0 * inv
    if vector:
        out[a, 1] = a1 * inv
        out[a, 2] = a2 * inv


@njit(parallel=True, fastmath=True, cache=True)
def extrapolate_from_liquid(x, liquid_w, start, nbr, widx, h, sigma, box, q, body, out):
    """out[w, :] = Shepard average of q[f, :] (1 or 3 columns) over liquid neighbours f of every non-liquid w in
    ``widx`` (the walls with liquid in their neighbour list: see :func:`near_walls`),
    plus body . (r_w - r_f) averaged the same way into column 0.  Rows of liquid particles are
    left alone, so ``out`` may be ``q`` itself.  A wall with no liquid nearby gets 0.
    ``liquid_w``: 1.0 for liquid particles, 0.0 otherwise (:func:`liquid_weight`): the weight
    W_wf is multiplied by it instead of testing the neighbour's phase in the loop, and the
    distance is not tested (W is 0 beyond the support, kernels.w).  The one- and three-column
    variants are two loops over :func:`extrapolation_row` (the column count tested per pair kept
    LLVM from vectorising the loop, as in surface.renormalisation)."""
    if q.shape[1] > 1:
        for i in prange(widx.shape[0]):
            extrapolation_row(x, liquid_w, start, nbr, widx[i], h, sigma, box, q, body, out, True)
    else:
        for i in prange(widx.shape[0]):
            extrapolation_row(x, liquid_w, start, nbr, widx[i], h, sigma, box, q, body, out, False)


@njit(parallel=True, cache=True)
def liquid_weight(phase, out):
    """out_a = 1.0 for a liquid particle, 0.0 for a wall or solid one.  Pair loops that treat
    liquid and other neighbours differently multiply by this instead of testing the neighbour's
    int8 phase: that gathered test in the inner loop kept LLVM from vectorising it (measured
    2026-12-16 on the film at t = 0.25 s and the collision: the wall extrapolation 2.9x and the
    density pass that forms the Jacobi diagonal 2.8x faster without it)."""
    for a in prange(phase.shape[0]):
        out[a] = 1.0 if phase[a] == LIQUID else 0.0


@njit(parallel=True, cache=True)
def _rows_with_neighbour(phase, start, nbr, out):
    """out_a = whether a wall or solid row a has a liquid neighbour in its list (False for the
    liquid rows)."""
    for a in prange(phase.shape[0]):
        out[a] = False
        if phase[a] == LIQUID:
            continue
        for k in range(start[a], start[a + 1]):
            if phase[nbr[k]] == LIQUID:
                out[a] = True
                break


@njit(parallel=True, cache=True)
def _mark_liquid_neighbours(phase, start, nbr, rows, out):
    """out_b = True for every liquid b in the lists of the particles ``rows`` (others untouched;
    two rows may mark the same b, both writing True)."""
    for i in prange(rows.shape[0]):
        a = rows[i]
        for k in range(start[a], start[a + 1]):
            b = nbr[k]
            if phase[b] == LIQUID:
                out[b] = True


def liquid_beside_walls(phase, start, nbr, widx, out, wall_rows=None):
    """out_a = whether a is a liquid particle with a wall or solid particle in its neighbour list.
    Found from the lists of ``widx`` (:func:`near_walls` of the same lists): the lists are
    symmetric, so each such liquid particle is in one of theirs.  ``wall_rows``: the rows with a
    wall particle, as the lists' build found them (neighbors.NeighborList.wall_rows); then only
    the solid particles of ``widx`` are walked (wall particles keep their phase between builds,
    solids may not).  The pass that forms the Jacobi diagonal reads it
    (pressure_correction.density_row: the other rows skip the liquid/wall split).  On the dam
    break of benchmarks/compare.py, walking every row of ``widx`` took 0.06 ms at 2 threads; with
    the build's rows and no solid, one copy."""
    if wall_rows is None:
        out[:] = False
        _mark_liquid_neighbours(phase, start, nbr, widx, out)
        return
    out[:] = wall_rows & (phase == LIQUID)
    solids = widx[phase[widx] == SOLID]
    if solids.shape[0]:
        _mark_liquid_neighbours(phase, start, nbr, solids, out)


def liquid_next_to_walls(phase, wall_rows):
    """Indices of the liquid particles with a wall particle (of a geometric wall, not a solidified
    one) in their neighbour list: ``wall_rows`` as the lists' build found them
    (neighbors.NeighborList.wall_rows, at the same phases).  A point inside a wall's solid region
    lies within sqrt(3)/2 dx of one of the wall's particles, which fill it on a lattice, so while
    the lists hold every pair within 2h only these liquid particles can have entered a wall: the
    non-penetration guard (geometry.push_out_of_walls, run twice a step) tests them alone."""
    return np.flatnonzero(wall_rows & (phase == LIQUID))


def near_walls(phase, start, nbr):
    """Indices of the wall and solid particles with a liquid particle in their neighbour list:
    the only non-liquid particles whose extrapolated values (pressure, ghost velocity) a liquid
    particle can read, as every liquid particle within 2h of one is in its list (the lists are
    symmetric and cover the support plus the skin).  The others keep pressure 0 and take part in
    no pair loop over walls: late in the film 15,000 solid particles and the walls under them
    have lists but no liquid near."""
    flag = np.empty(phase.shape[0], np.bool_)
    _rows_with_neighbour(phase, start, nbr, flag)
    return np.flatnonzero(flag)
