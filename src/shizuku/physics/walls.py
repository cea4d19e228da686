"""Wall particles' values extrapolated from the liquid around them (Adami, Hu & Adams 2012,
J. Comput. Phys. 231, 7057):

    q_w = (sum_f q_f W_wf + b . sum_f (r_w - r_f) W_wf) / sum_f W_wf

with b = rho0 g for the pressure (eq. 27) and b = 0 for the velocity (eq. 23, the ghost velocity
being minus this average for a wall at rest)."""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from ..kernels import separation, w
from ..state import LIQUID, SOLID, WALL


@njit(inline="always", fastmath=True, cache=True)
def extrapolation_row(x, P, K, liquid_w, a, q, body, out, vector):
    """One wall row of :func:`extrapolate_from_liquid` over the pairs ``P`` (records.Pairs) with
    the kernel ``K`` (records.Kernel); ``vector``: q has 3 columns (else 1), a constant in each
    compiled loop (:func:`_extrapolation_pass`), so that it carries only its own sums."""
    start, nbr = P   # (locals: records.py)
    h, sigma, _, _, box = K
    a0 = 0.0   # scalar accumulators: no allocation in the hot loop
    a1 = 0.0
    a2 = 0.0
    den = 0.0
    for k in range(start[a], start[a + 1]):
        b = nbr[k]
        dx, dy, dz, r2 = separation(x, x, a, b, box)
        wab = w(np.sqrt(r2), h, sigma) * liquid_w[b]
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


def _extrapolation_pass(vector: bool):
    """The parallel loop of :func:`extrapolate_from_liquid` over the walls ``S.near_walls``, for
    q with 3 columns (``vector``) or 1: one compiled loop per variant, as a column count tested
    per pair keeps LLVM from vectorising the loop."""

    @njit(parallel=True, fastmath=True, cache=True)
    def run(x, P, S, K, q, body, out):
        widx = S.near_walls   # (locals: records.py)
        liquid_w = S.liquid_w
        for i in prange(widx.shape[0]):
            extrapolation_row(x, P, K, liquid_w, widx[i], q, body, out, vector)

    return run


_extrapolate_1 = _extrapolation_pass(False)
_extrapolate_3 = _extrapolation_pass(True)


@njit(cache=True)
def extrapolate_from_liquid(x, P, S, K, q, body, out):
    """out[w, :] = Shepard average of q[f, :] (1 or 3 columns) over the liquid neighbours f of
    every wall or solid w in ``S.near_walls`` (records.Sets: the walls with liquid in their list,
    :func:`near_walls`), plus body . (r_w - r_f) averaged the same way into column 0 (the
    module's formula).  Rows of liquid particles are left alone, so ``out`` may be ``q`` itself.
    A wall with no liquid nearby gets 0.  The weight W_wf is multiplied by ``S.liquid_w``
    (:func:`liquid_weight`) instead of testing the neighbour's phase in the loop, and the
    distance is not tested (W is 0 beyond the support, kernels.w)."""
    if q.shape[1] > 1:
        _extrapolate_3(x, P, S, K, q, body, out)
    else:
        _extrapolate_1(x, P, S, K, q, body, out)


@njit(parallel=True, cache=True)
def liquid_weight(phase, out):
    """out_a = 1.0 for a liquid particle, 0.0 for a wall or solid one.  Pair loops that treat
    liquid and other neighbours differently multiply by this instead of testing the neighbour's
    int8 phase: that gathered test in the inner loop keeps LLVM from vectorising it."""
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
    (pressure_correction.density_row: the other rows skip the liquid/wall split).  With the
    build's rows and no solid it is one copy."""
    if wall_rows is None:
        out[:] = False
        _mark_liquid_neighbours(phase, start, nbr, widx, out)
        return
    out[:] = wall_rows & (phase == LIQUID)
    solids = widx[phase[widx] == SOLID]
    if solids.shape[0]:
        _mark_liquid_neighbours(phase, start, nbr, solids, out)


def liquid_next_to_walls(phase, wall_rows):
    """Indices of the liquid and solid particles with a wall particle (of a geometric wall, not a
    solidified one) in their neighbour list: ``wall_rows`` as the lists' build found them
    (neighbors.NeighborList.wall_rows, at the same phases).  A point inside a wall's solid region
    lies within sqrt(3)/2 dx of one of the wall's particles, which fill it on a lattice, so while
    the lists hold every pair within 2h only these particles can have entered a wall: the
    non-penetration guard (geometry.push_out_of_walls, run twice a step) tests those of them that
    are liquid at the time.  The solid ones are kept because a solid next to a warm wall can melt
    before the next rebuild (the film's tank floor at 80 degC beside the 10 degC slope) and then
    moves as liquid."""
    return np.flatnonzero(wall_rows & (phase != WALL))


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
