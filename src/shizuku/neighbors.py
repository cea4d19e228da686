"""Cell-linked-list neighbour search with counting sort and periodic images.

``build`` bins particles into cubic cells of edge >= the list radius (kernel support + skin),
sorts them by cell with a counting sort (the caller permutes its arrays by ``order`` so pair
loops walk memory in cell order), then writes a CSR neighbour list (32-bit indices) for the
particles that need one.  Periodic axes wrap cell indices and pair vectors use the minimum
image, which is exact while the period is at least three cells long.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numba
import numpy as np
from numba import njit, prange

from .errors import SimulationError
from .kernels import pair_vector


@dataclass
class NeighborList:
    start: np.ndarray    # (N+1,) int64 offsets into nbr
    nbr: np.ndarray      # (M,) int32 neighbour indices (self excluded)
    radius: float        # list radius [m] (support + skin)
    x_built: np.ndarray  # positions at build time (for the skin criterion)
    max_count: int = 0   # longest list of a built (non-wall) particle: the next build's buffer hint
    # (N,) bool: the rows, of liquid or solid particles, with a wall particle in them at the build
    # (build_material_and_wall_lists; None where not formed).  Wall particles never change phase
    # between builds, and a cut keeps a row's entries or fewer, so it holds for every cut.
    wall_rows: np.ndarray | None = None

    def head(self, n: int) -> "NeighborList":
        """The lists of the first ``n`` particles (those past them are empty: the far walls)."""
        if n == self.start.shape[0] - 1:
            return self
        return NeighborList(self.start[:n + 1], self.nbr, self.radius, self.x_built, self.max_count,
                            None if self.wall_rows is None else self.wall_rows[:n])

    def max_displacement(self, x: np.ndarray, box: np.ndarray) -> float:
        return float(_max_disp(x[:self.x_built.shape[0]], self.x_built, box))   # (rows past it: far walls)


@njit(parallel=True, fastmath=True, cache=True)
def _max_disp(x, x0, box):
    n = x.shape[0]
    d = np.zeros(n)
    for i in prange(n):
        s = 0.0
        for k in range(3):
            e = x[i, k] - x0[i, k]
            if box[k] > 0.0:
                e -= box[k] * np.rint(e / box[k])
            s += e * e
        d[i] = s
    return np.sqrt(d.max()) if n > 0 else 0.0


@njit(parallel=True, cache=True)
def _cells(x, lo, inv_cell, ncell):
    n = x.shape[0]
    c = np.empty(n, np.int64)
    for i in prange(n):
        idx = 0
        for k in range(3):
            j = int(np.floor((x[i, k] - lo[k]) * inv_cell[k]))
            j = min(max(j, 0), ncell[k] - 1)
            idx = idx * ncell[k] + j
        c[i] = idx
    return c


@njit(cache=True)
def counting_sort(cell, ncells):
    """Stable counting sort: returns (order, cell_start) with particles of cell c at
    order[cell_start[c]:cell_start[c+1]]."""
    count = np.zeros(ncells + 1, np.int64)
    for c in cell:
        count[c + 1] += 1
    for c in range(ncells):
        count[c + 1] += count[c]
    start = count.copy()
    order = np.empty(cell.shape[0], np.int64)
    fill = count[:-1].copy()
    for i in range(cell.shape[0]):
        c = cell[i]
        order[fill[c]] = i
        fill[c] += 1
    return order, start


@njit(fastmath=True, cache=True)
def _axis_gap(xk, lo, edge, c, d):
    """Distance along one axis from a point in cell ``c`` to the slab of cell ``c + d`` (0 for d = 0)."""
    if d > 0:
        return lo + (c + d) * edge - xk
    if d < 0:
        return xk - (lo + (c + d + 1) * edge)
    return 0.0


@njit(inline="always", fastmath=True, cache=True)
def _scan(x, i, j0, j1, periods, r2, out, cursor, stride, write):
    """Test the candidates j0 <= j < j1 against particle i (see :func:`_pairs`); ``periods``: the
    box's three periods (0: open), ``cursor``: (pos, end, cnt) before the run; returns the
    advanced (pos, cnt)."""
    bx0, bx1, bx2 = periods
    pos, end, cnt = cursor
    xi0 = x[i, 0]
    xi1 = x[i, 1]
    xi2 = x[i, 2]
    periodic = bx0 > 0.0 or bx1 > 0.0 or bx2 > 0.0
    if stride > 0 and not periodic and pos + (j1 - j0) <= end:
        # buffered, open axes, room for every candidate: the loop without a test per candidate
        for j in range(j0, j1):
            d0 = xi0 - x[j, 0]
            d1 = xi1 - x[j, 1]
            d2 = xi2 - x[j, 2]
            ok = 1 if (d0 * d0 + d1 * d1 + d2 * d2 < r2 and j != i) else 0
            out[pos] = j
            pos += ok
            cnt += ok
        return pos, cnt
    for j in range(j0, j1):
        d0 = xi0 - x[j, 0]
        d1 = xi1 - x[j, 1]
        d2 = xi2 - x[j, 2]
        if periodic:
            if bx0 > 0.0:
                d0 -= bx0 * np.rint(d0 / bx0)
            if bx1 > 0.0:
                d1 -= bx1 * np.rint(d1 / bx1)
            if bx2 > 0.0:
                d2 -= bx2 * np.rint(d2 / bx2)
        ok = 1 if (d0 * d0 + d1 * d1 + d2 * d2 < r2 and j != i) else 0
        if stride > 0:
            if pos < end:      # the slot after the last neighbour is scratch
                out[pos] = j
            pos += ok
        elif write and ok == 1:
            out[pos] = j
            pos += 1
        cnt += ok
    return pos, cnt


class Cells(NamedTuple):
    """The cell grid a pair search walks (:class:`Grid` with the periodic axes and the box)."""

    cell_start: np.ndarray   # (cells + 1,) first particle of each cell in the cell order
    ncell: np.ndarray        # (3,) cells per axis
    reach: np.ndarray        # (3,) cells per list radius (the stencil spans +-reach cells)
    lo: np.ndarray           # (3,) the grid's origin [m]
    inv_cell: np.ndarray     # (3,) 1 / cell edge [1/m]
    periodic: np.ndarray     # (3,) bool
    box: np.ndarray          # (3,) period per axis, 0 = open [m]


class Found(NamedTuple):
    """Where a pair search puts what it finds (:func:`_pairs`)."""

    counts: np.ndarray    # (N,) neighbours of each particle
    out: np.ndarray       # the neighbour indices (int32): CSR or a buffer of ``stride`` slots per particle
    offsets: np.ndarray   # (N+1,) CSR offsets (read where writing CSR)


@njit(parallel=True, fastmath=True, cache=True)
def _pairs(x, need, cells, r2, found, stride, write):
    """Count the neighbours of the particles ``need`` (an index list, so that the threads share the
    work even where they are a small contiguous part of x) into ``counts`` and, with ``write``,
    store them: at ``out[offsets[i]:]`` (CSR, stride = 0) or, stride > 0, at ``out[ii * stride:]``
    up to ``stride`` of them (the counts stay exact, so an overflow is seen by the caller).  Cells
    are ``1 / reach`` of the list radius along each axis; a column (x, y) of the (2 reach + 1)^3
    stencil whose box lies farther than the radius from the particle is skipped before its
    particles are read, and the 2 reach + 1 cells of a column, consecutive in the cell order, are
    read as one run of particles (cell by cell, each tested against the radius, only where the
    column wraps through a periodic z face).  The candidates come in the same order either way, so
    the lists are the same.  In the buffered mode every candidate is stored and the position
    advances only for a neighbour (no unpredictable branch), and the periods are read into
    scalars once (read from ``box`` in the loop they are not hoisted past its stores).
    :func:`_scan` reads particle i's position once per run and tests the periods once (without
    periodic axes and with room in the buffer for the whole run, no test per candidate)."""
    cell_start, ncell, reach, lo, inv_cell, periodic, box = cells   # (read only: records.py)
    counts = found.counts
    out = found.out
    offsets = found.offsets
    periods = (box[0], box[1], box[2])
    for ii in prange(need.shape[0]):
        i = need[ii]
        # cell of i, clamped (scalars: no allocation inside the parallel loop)
        c0 = min(max(int(np.floor((x[i, 0] - lo[0]) * inv_cell[0])), 0), ncell[0] - 1)
        c1 = min(max(int(np.floor((x[i, 1] - lo[1]) * inv_cell[1])), 0), ncell[1] - 1)
        c2 = min(max(int(np.floor((x[i, 2] - lo[2]) * inv_cell[2])), 0), ncell[2] - 1)
        e0 = 1.0 / inv_cell[0]
        e1 = 1.0 / inv_cell[1]
        e2 = 1.0 / inv_cell[2]
        # the z range of the stencil: one run of cells unless it wraps through a periodic face
        zlo = c2 - reach[2]
        zhi = c2 + reach[2]
        wraps = periodic[2] and (zlo < 0 or zhi >= ncell[2])
        zlo = max(zlo, 0)
        zhi = min(zhi, ncell[2] - 1)
        cnt = 0
        pos = ii * stride if stride > 0 else (offsets[i] if write else 0)
        end = pos + stride if stride > 0 else pos + (1 << 62)
        for da in range(-reach[0], reach[0] + 1):
            a = c0 + da
            if a < 0 or a >= ncell[0]:
                if periodic[0]:
                    a %= ncell[0]
                else:
                    continue
            ga = _axis_gap(x[i, 0], lo[0], e0, c0, da)
            ga2 = ga * ga if ga > 0.0 else 0.0
            if ga2 >= r2:
                continue
            for db in range(-reach[1], reach[1] + 1):
                b = c1 + db
                if b < 0 or b >= ncell[1]:
                    if periodic[1]:
                        b %= ncell[1]
                    else:
                        continue
                gb = _axis_gap(x[i, 1], lo[1], e1, c1, db)
                gab2 = ga2 + (gb * gb if gb > 0.0 else 0.0)
                if gab2 >= r2:
                    continue
                col = (a * ncell[1] + b) * ncell[2]
                if not wraps:
                    pos, cnt = _scan(x, i, cell_start[col + zlo], cell_start[col + zhi + 1], periods, r2, out,
                                     (pos, end, cnt), stride, write)
                    continue
                for dc in range(-reach[2], reach[2] + 1):
                    c = (c2 + dc) % ncell[2]
                    gc = _axis_gap(x[i, 2], lo[2], e2, c2, dc)
                    if gab2 + (gc * gc if gc > 0.0 else 0.0) >= r2:
                        continue
                    pos, cnt = _scan(x, i, cell_start[col + c], cell_start[col + c + 1], periods, r2, out,
                                     (pos, end, cnt), stride, write)
        counts[i] = cnt


@njit(parallel=True, cache=True)
def _compact(need, counts, offsets, buf, stride, out):
    for ii in prange(need.shape[0]):
        i = need[ii]
        o = offsets[i]
        b = ii * stride
        for k in range(counts[i]):
            out[o + k] = buf[b + k]


@dataclass
class Grid:
    lo: np.ndarray
    inv_cell: np.ndarray
    ncell: np.ndarray
    reach: np.ndarray    # (3,) cells per list radius along each axis (the stencil spans +-reach cells)


@njit(cache=True)
def _bounds(x):
    """(min, max) of the points along each axis, one pass (x has at least one row)."""
    lo = x[0].copy()
    hi = x[0].copy()
    for i in range(1, x.shape[0]):
        for k in range(3):
            if x[i, k] < lo[k]:
                lo[k] = x[i, k]
            elif x[i, k] > hi[k]:
                hi[k] = x[i, k]
    return lo, hi


def _grid(x, radius, domain_lo, domain_hi, periodic, r, bounds=None):
    """Cells of edge >= radius / r along every axis (the stencil then spans +-r cells);
    ``bounds``: (min, max) of x per axis if already known."""
    lo = np.empty(3)
    inv = np.empty(3)
    nc = np.empty(3, np.int64)
    for k in range(3):
        if periodic[k]:
            L = domain_hi[k] - domain_lo[k]
            # the stencil must not wrap onto itself: 2 r + 1 distinct cells along the period
            n = int(np.floor(L * r / radius))
            if n < 2 * r + 1:
                raise SimulationError(f"periodic axis {'xyz'[k]} is {L:g} m long, shorter than {2 * r + 1} neighbour "
                                      f"cells of {radius / r:g} m (the list radius is {radius:g} m); enlarge the "
                                      "domain or reduce numerics.dx.")
            lo[k], inv[k], nc[k] = domain_lo[k], n / L, n
        else:
            a, b = (float(bounds[0][k]), float(bounds[1][k])) if x.shape[0] else (0.0, 1.0)
            n = max(1, int(np.floor((b - a) * r / radius)) + 1)
            lo[k], inv[k], nc[k] = a, r / radius, n
    return lo, inv, nc


# half-radius cells are used up to this many cells whatever the particle count (small subsets,
# such as the surface particles' fit lists, are faster so)
HALF_CELLS_FLOOR = 1 << 16


def make_grid(x: np.ndarray, radius: float, domain_lo, domain_hi, periodic) -> Grid:
    """The cell grid of the particles ``x``: cells of half the list radius (a 5^3 stencil, pruned
    by distance) where they number no more than the particles (or HALF_CELLS_FLOOR), else of the
    list radius (3^3).
    Half-radius cells test fewer candidates in a compact body; over a large, sparsely filled box
    (the film's wall particles) the counting sort over the cells would cost more than it saves."""
    r = 2
    bounds = _bounds(x) if x.shape[0] else None
    lo, inv, nc = _grid(x, radius, domain_lo, domain_hi, periodic, r, bounds)
    if float(np.prod(nc.astype(float))) > max(x.shape[0], HALF_CELLS_FLOOR):
        try:
            lo, inv, nc = _grid(x, radius, domain_lo, domain_hi, periodic, 1, bounds)
            r = 1
        except SimulationError:   # a period of 2.5-3 radii holds 5 half cells but not 3 whole ones
            pass
    if float(np.prod(nc.astype(float))) > 2.0e8:
        raise SimulationError(f"the neighbour grid would need {np.prod(nc.astype(float)):.3g} cells: particles are "
                              "spread over a far larger region than the kernel support (has the run blown up?)")
    return Grid(lo, inv, nc, np.full(3, r, np.int64))


def sort_order(x: np.ndarray, radius: float, domain_lo, domain_hi, periodic) -> tuple[np.ndarray, Grid, np.ndarray]:
    """Cell order of the particles: (order, grid, cell_start in the sorted order)."""
    g = make_grid(x, radius, domain_lo, domain_hi, periodic)
    cell = _cells(x, g.lo, g.inv_cell, g.ncell)
    order, start = counting_sort(cell, int(np.prod(g.ncell)))
    return order, g, start


ONE_PASS_MAX_ENTRIES = 1 << 23   # largest buffer (int32 entries, 32 MB) of the one-pass build: beyond it two passes, no buffer


def build_lists(x: np.ndarray, need: np.ndarray, grid: Grid, cell_start: np.ndarray, radius: float,
                periodic, box: np.ndarray, cap_hint: int = 0) -> NeighborList:
    """CSR lists for particles with ``need``; ``x`` must already be in cell order.

    With ``cap_hint`` (the longest list of the previous build) the pairs are found in one pass
    into a buffer of 1.25 cap_hint + 8 slots per particle and compacted; a particle with more
    neighbours than that costs a second (writing) pass, never a lost neighbour."""
    n = x.shape[0]
    per = np.asarray(periodic, dtype=np.bool_)
    need = np.flatnonzero(need)
    counts = np.zeros(n, np.int64)
    offsets = np.zeros(n + 1, np.int64)
    r2 = radius * radius
    stride = int(1.25 * cap_hint) + 8 if cap_hint > 0 else 0
    cells = Cells(cell_start, grid.ncell, grid.reach, grid.lo, grid.inv_cell, per, box)
    if stride > 0 and need.shape[0] * stride <= ONE_PASS_MAX_ENTRIES:
        buf = np.empty(need.shape[0] * stride, np.int32)
        _pairs(x, need, cells, r2, Found(counts, buf, offsets), stride, True)
        np.cumsum(counts, out=offsets[1:])
        nbr = np.empty(int(offsets[-1]), np.int32)
        longest = int(counts.max(initial=0))
        if longest <= stride:
            _compact(need, counts, offsets, buf, stride, nbr)
            return NeighborList(offsets, nbr, radius, x.copy(), longest)
    else:
        _pairs(x, need, cells, r2, Found(counts, np.zeros(1, np.int32), offsets), 0, False)
        np.cumsum(counts, out=offsets[1:])
        nbr = np.empty(int(offsets[-1]), np.int32)
    _pairs(x, need, cells, r2, Found(counts, nbr, offsets), 0, True)
    return NeighborList(offsets, nbr, radius, x.copy(), int(counts.max(initial=0)))


@njit(parallel=True, fastmath=True, cache=True)
def _mark_within(x, start, nbr, r2, box, keep, counts):
    """Per row, which neighbours are closer than sqrt(r2) (``keep``, one byte per entry) and how
    many (``counts[a + 1]``, so that a prefix sum makes the offsets)."""
    for a in prange(start.shape[0] - 1):
        c = 0
        for k in range(start[a], start[a + 1]):
            dx, dy, dz = pair_vector(x, x, a, nbr[k], box)
            inside = dx * dx + dy * dy + dz * dz < r2
            keep[k] = inside
            c += 1 if inside else 0
        counts[a + 1] = c


GATHER_RANGES = 64   # ranges of rows a cut's copy is split into for the threads (:func:`_gather_kept`)


@njit(inline="always", cache=True)
def _copy_kept(start, nbr, keep, offsets, out, a, end):
    """Row a's kept entries to out[offsets[a]:], in order.  Branch-free where the slot after the
    row lies before ``end`` (the end of its range's output): each entry is written and the
    position advances for a kept one, so a row whose tail is not kept also writes that slot,
    the first of a later row of the range, which that row, taken after it by the same thread,
    writes again."""
    o = offsets[a]
    if offsets[a + 1] < end:
        for k in range(start[a], start[a + 1]):
            out[o] = nbr[k]
            o += 1 if keep[k] else 0
    else:
        for k in range(start[a], start[a + 1]):
            if keep[k]:
                out[o] = nbr[k]
                o += 1


@njit(parallel=True, cache=True)
def _gather_kept(start, nbr, keep, offsets, out, chunks):
    """:func:`_copy_kept` over ``chunks`` ranges of rows in parallel, each range's rows in order."""
    n = start.shape[0] - 1
    for c in prange(chunks):
        lo = c * n // chunks
        hi = (c + 1) * n // chunks
        for a in range(lo, hi):
            _copy_kept(start, nbr, keep, offsets, out, a, offsets[hi])


def room_to_cut(start: np.ndarray, nbr: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Arrays that any cut of the CSR lists (start, nbr) fits in (:func:`trim_into`)."""
    return np.empty_like(start), np.empty_like(nbr)


@njit(cache=True)
def trim_into(x, start, nbr, radius, box, out_start, out_nbr):
    """CSR lists (start, nbr) cut to the pairs closer than ``radius`` (< the list radius), every
    row in its order, written into ``out_start`` (N+1,) and ``out_nbr`` with room for ``nbr``'s
    entries (:func:`room_to_cut`), which may hold an earlier cut: it is overwritten, so one pair
    of arrays serves every cut of a step.  A pair loop over the cut sums the same terms in the
    same order as over the full lists, as long as no pair within its support has moved in from
    beyond ``radius`` (the caller tracks that).  The lists carry the skin, 34 % of their entries
    at 2.3 h in a flow (on a lattice at rest 1-2 %), which every pass tests and rejects; the
    position correction runs its sweeps over lists cut to 2h plus a small margin instead
    (pressure_correction.correction_loop).  A pass marks the pairs kept (a temporary byte per
    entry), a second copies them.  Returns the cut's entries; (out_start, out_nbr) are its lists
    as they are (a pass reads rows through ``out_start`` only)."""
    n = start.shape[0] - 1
    keep = np.empty(nbr.shape[0], np.bool_)
    out_start[0] = 0
    _mark_within(x, start, nbr, radius * radius, box, keep, out_start)
    for a in range(n):
        out_start[a + 1] += out_start[a]
    _gather_kept(start, nbr, keep, out_start, out_nbr, GATHER_RANGES)
    return out_start[n]


def brute_force(x: np.ndarray, radius: float, box: np.ndarray) -> list[set[int]]:
    """Reference O(N^2) neighbour sets (tests only)."""
    d = x[:, None, :] - x[None, :, :]
    for k in range(3):
        if box[k] > 0:
            d[..., k] -= box[k] * np.rint(d[..., k] / box[k])
    r2 = np.einsum("ijk,ijk->ij", d, d)
    np.fill_diagonal(r2, np.inf)
    return [set(np.flatnonzero(row < radius * radius).tolist()) for row in r2]


@njit(parallel=True, cache=True)
def _with_wall_lists(start, nbr, is_wall, chunks, wall_rows):
    """CSR lists of the material particles plus, for every wall particle that appears in them,
    the list of the material particles it neighbours (the transpose: lists are symmetric, so no
    distance test is needed).  ``wall_rows`` (out, (n,) bool): whether a material row has a wall
    particle in it, found on the way (NeighborList.wall_rows).  Wall rows hold no wall
    neighbours: every kernel that runs over a wall particle's list (pressure and ghost
    extrapolation) reads only liquid and solid ones.
    The material rows are split into ``chunks`` ranges, done in parallel: each counts, then
    writes, its own share of every wall row, behind the shares of the ranges before it, so a wall
    row lists its material neighbours in increasing order, as a serial pass would."""
    n = start.shape[0] - 1
    share = np.zeros((chunks, n), np.int32)   # per range of rows: the entries of each wall row
    for c in prange(chunks):
        for a in range(c * n // chunks, (c + 1) * n // chunks):
            wall_rows[a] = False
            if is_wall[a]:
                continue
            for k in range(start[a], start[a + 1]):
                b = nbr[k]
                if is_wall[b]:
                    share[c, b] += 1
                    wall_rows[a] = True
    off = np.zeros(n + 1, np.int64)
    for a in range(n):
        if is_wall[a]:
            t = 0
            for c in range(chunks):
                t += share[c, a]
            off[a + 1] = off[a] + t
        else:
            off[a + 1] = off[a] + start[a + 1] - start[a]
    for b in prange(n):   # each range's first slot in each wall row
        if is_wall[b]:
            p = off[b]
            for c in range(chunks):
                t = share[c, b]
                share[c, b] = p
                p += t
    out = np.empty(off[n], np.int32)
    for c in prange(chunks):
        for a in range(c * n // chunks, (c + 1) * n // chunks):
            if is_wall[a]:
                continue
            p = off[a]
            for k in range(start[a], start[a + 1]):
                b = nbr[k]
                out[p] = b
                p += 1
                if is_wall[b]:
                    out[share[c, b]] = a
                    share[c, b] += 1
    return off, out


def build_material_and_wall_lists(x: np.ndarray, is_wall: np.ndarray, grid: Grid, cell_start: np.ndarray,
                                  radius: float, periodic, box: np.ndarray, cap_hint: int = 0,
                                  n_total: int | None = None) -> NeighborList:
    """Full lists for liquid and solid particles, transposed lists for the wall particles near them.
    ``n_total``: the lists cover the first ``x.shape[0]`` of that many particles; the rest (far
    walls) get empty rows."""
    nl = build_lists(x, ~is_wall, grid, cell_start, radius, periodic, box, cap_hint)
    wall_rows = np.zeros(x.shape[0] if n_total is None else max(n_total, x.shape[0]), np.bool_)
    start, nbr = ((nl.start, nl.nbr) if not is_wall.any()
                  else _with_wall_lists(nl.start, nl.nbr, is_wall, numba.get_num_threads(), wall_rows))
    if n_total is not None and n_total > x.shape[0]:
        start = np.concatenate([start, np.full(n_total - x.shape[0], start[-1], start.dtype)])
    return NeighborList(start, nbr, radius, nl.x_built, nl.max_count, wall_rows)


@njit(cache=True)
def _find(parent, a):
    while parent[a] != a:
        parent[a] = parent[parent[a]]   # path halving
        a = parent[a]
    return a


@njit(cache=True)
def _link(parent, ra, rb):
    """Join the clusters of the roots ra and rb (the lower index becomes the root); returns it."""
    if ra != rb:
        parent[max(ra, rb)] = min(ra, rb)
    return min(ra, rb)


@njit(cache=True)
def _union(parent, a, b):
    """Join the clusters of a and b."""
    _link(parent, _find(parent, a), _find(parent, b))


@njit(cache=True)
def _flatten(parent):
    for a in range(parent.shape[0]):
        parent[a] = _find(parent, a)
    return parent


@njit(cache=True)
def _component_roots(x, radius):
    """Union-find over the pairs closer than ``radius``, cells found by sorting a 64-bit cell key
    (no dense grid, so a particle far away costs nothing)."""
    n = x.shape[0]
    parent = np.arange(n)
    if n == 0:
        return parent
    inv = 1.0 / radius
    lo = np.empty(3)
    for k in range(3):
        lo[k] = x[:, k].min()
    c = np.empty((n, 3), np.int64)
    for a in range(n):
        for k in range(3):
            c[a, k] = np.int64(np.floor((x[a, k] - lo[k]) * inv)) + 1
    nx = c[:, 0].max() + 2
    ny = c[:, 1].max() + 2
    key = c[:, 0] + nx * (c[:, 1] + ny * c[:, 2])
    order = np.argsort(key)
    ks = key[order]
    r2 = radius * radius
    for a in range(n):
        for dz in range(-1, 2):
            for dy in range(-1, 2):
                for dxc in range(-1, 2):
                    kk = (c[a, 0] + dxc) + nx * ((c[a, 1] + dy) + ny * (c[a, 2] + dz))
                    i = np.searchsorted(ks, kk)
                    while i < n and ks[i] == kk:
                        b = order[i]
                        i += 1
                        if b <= a:
                            continue
                        d2 = 0.0
                        for k in range(3):
                            e = x[a, k] - x[b, k]
                            d2 += e * e
                        if d2 < r2:
                            _union(parent, a, b)
    return _flatten(parent)


class Joins(NamedTuple):
    """What the union-find over the lists reads (:func:`list_component_roots`)."""

    x: np.ndarray       # (N, 3) positions [m]
    start: np.ndarray   # (N+1,) CSR offsets
    nbr: np.ndarray     # (M,) neighbour indices
    sel: np.ndarray     # (N,) bool: the particles that may join
    r2: float           # squared joining distance [m^2]
    box: np.ndarray     # (3,) periods, 0 = open [m]


class Forest(NamedTuple):
    """What the union-find writes: the cluster links and the joining pairs."""

    parent: np.ndarray  # (N,) union-find parents
    cross: np.ndarray   # (m,) uint8: the row has a pair past its chunk's range
    edges: np.ndarray   # (m, 2) int64 pairs that joined two clusters


@njit(cache=True)
def _join_rows(J, forest, idx, lo, hi, bmax, ne):
    """Union-find over the rows idx[lo:hi]: a is joined to each neighbour b > a with ``sel``
    closer than sqrt(r2), the distance being tested only where b's parent is not a's root already
    (in one drop, most pairs).  Neighbours past ``bmax`` are left out and their rows flagged in
    ``cross`` (1), so that the rows of disjoint index ranges can be joined at once
    (:func:`list_component_roots`).  Each pair that joined two clusters is written to
    ``edges[ne]`` (ne advancing; returned): they form a spanning forest of the clusters.
    ``J``: :class:`Joins`; ``forest``: :class:`Forest`."""
    x, start, nbr, sel, r2, box = J   # (read only: records.py)
    parent = forest.parent
    cross = forest.cross
    edges = forest.edges
    for i in range(lo, hi):
        a = idx[i]
        ra = _find(parent, a)
        c = 0
        for k in range(start[a], start[a + 1]):
            b = nbr[k]
            if b <= a or not sel[b]:
                continue
            if b > bmax:
                c = 1
                continue
            if parent[b] == ra:
                continue
            dx, dy, dz = pair_vector(x, x, a, b, box)
            if dx * dx + dy * dy + dz * dz < r2:
                rb = _find(parent, b)
                if rb != ra:
                    edges[ne, 0] = a
                    edges[ne, 1] = b
                    ne += 1
                ra = _link(parent, ra, rb)
        cross[i] = c
    return ne


@njit(parallel=True, cache=True)
def _join_chunks(J, forest, idx, chunks, counts):
    """:func:`_join_rows` over ``chunks`` consecutive ranges of idx at once: a chunk's rows are
    joined only to neighbours within its own index range (b > a, and links keep the lower root),
    so no two chunks touch the same parent entries.  A chunk's edges join clusters of its own
    particles, so there are fewer than its rows: it writes them from ``edges[lo]`` on, their
    number into ``counts[c]``."""
    m = idx.shape[0]
    for c in prange(chunks):
        lo = c * m // chunks
        hi = (c + 1) * m // chunks
        counts[c] = 0
        if hi > lo:
            counts[c] = _join_rows(J, forest, idx, lo, hi, idx[hi - 1], lo) - lo


def list_component_roots(x, start, nbr, sel, radius, box, chunks=None):
    """Root index of each particle's cluster (its lowest index), particles with ``sel`` being
    joined when closer than ``radius`` (<= the list radius), from the neighbour lists (minimum
    image); particles without ``sel`` are their own root.  The rows are joined in ``chunks``
    (None: one per thread) index ranges in parallel (the pairs within a range), then the rows with a pair across ranges
    serially; as each link keeps the lower root, the roots do not depend on the chunks.  Only the
    rows of ``sel`` are walked (in the film a small share of all), and the distance is tested
    only for pairs not joined already."""
    return list_component_forest(x, start, nbr, sel, radius, box, chunks)[0]


def list_component_forest(x, start, nbr, sel, radius, box, chunks=None):
    """(roots, edges): :func:`list_component_roots`, and a spanning forest of the clusters, (k, 2)
    pairs of particle indices closer than ``radius`` (one cluster of m particles: m - 1 of them)."""
    return _component_roots_of_lists(x, start, nbr, sel, float(radius), box,
                                     numba.get_num_threads() if chunks is None else int(chunks))


@njit(cache=True)
def _component_roots_of_lists(x, start, nbr, sel, radius, box, chunks):
    n = x.shape[0]
    idx = np.flatnonzero(sel)
    m = idx.shape[0]
    parent = np.arange(n)
    r2 = radius * radius
    cross = np.zeros(m, np.uint8)
    chunks = max(1, min(chunks, m))
    edges = np.empty((m, 2), np.int64)      # the chunks' edges, each from its own first row's slot
    counts = np.zeros(chunks, np.int64)
    later = np.empty((m, 2), np.int64)      # those of the rows across ranges
    J = Joins(x, start, nbr, sel, r2, box)
    _join_chunks(J, Forest(parent, cross, edges), idx, chunks, counts)
    nl = 0
    for i in range(m):
        if cross[i]:   # (all its pairs now: nothing lies past n; its flag is cleared)
            nl = _join_rows(J, Forest(parent, cross, later), idx, i, i + 1, n, nl)
    for i in range(m):   # the others are their own roots
        parent[idx[i]] = _find(parent, idx[i])
    forest = np.empty((counts.sum() + nl, 2), np.int64)
    k = 0
    for c in range(chunks):
        lo = c * m // chunks
        for j in range(counts[c]):
            forest[k, 0] = edges[lo + j, 0]
            forest[k, 1] = edges[lo + j, 1]
            k += 1
    for j in range(nl):
        forest[k, 0] = later[j, 0]
        forest[k, 1] = later[j, 1]
        k += 1
    return parent, forest


HOLDS, BROKEN, STALE = 0, 1, 2   # _tree_status


@njit(cache=True)
def _tree_status(x, ids, sel, tree, tree_ids, r2, box):
    """STALE where an edge of ``tree`` (index pairs) no longer holds the particles ``tree_ids`` (the
    state was reordered since), else BROKEN where an edge no longer joins two ``sel`` particles
    closer than sqrt(r2) (the comparison :func:`_join_rows` makes), else HOLDS.  (No fastmath: a
    NaN distance breaks the edge.)"""
    n = x.shape[0]
    for k in range(tree.shape[0]):
        a = tree[k, 0]
        b = tree[k, 1]
        if a >= n or b >= n or ids[a] != tree_ids[k, 0] or ids[b] != tree_ids[k, 1]:
            return STALE
    periodic = box[0] > 0.0 or box[1] > 0.0 or box[2] > 0.0
    for k in range(tree.shape[0]):
        a = tree[k, 0]
        b = tree[k, 1]
        if not sel[a] or not sel[b]:
            return BROKEN
        if periodic:
            dx, dy, dz = pair_vector(x, x, a, b, box)
        else:   # (the same differences, without pair_vector's periodic tests)
            dx = x[a, 0] - x[b, 0]
            dy = x[a, 1] - x[b, 1]
            dz = x[a, 2] - x[b, 2]
        if not dx * dx + dy * dy + dz * dz < r2:
            return BROKEN
    return HOLDS


@njit(cache=True)
def _remap_tree(ids, sel, tree, tree_ids, slot):
    """Point the edges ``tree_ids`` (pairs of particle ids) at the particles' present indices, in
    ``tree`` (lower index first, the edges in order of it, so that a check reads the state in
    order); ``slot``: work array over the ids.  False where an id is not among the ``sel``
    particles (the tree is then of no use)."""
    n = ids.shape[0]
    for a in range(n):
        if sel[a]:
            slot[ids[a]] = a
    k = tree_ids.shape[0]
    lo = np.empty(k, np.int64)
    hi = np.empty(k, np.int64)
    for e in range(k):
        a = slot[tree_ids[e, 0]]
        b = slot[tree_ids[e, 1]]
        if a < 0 or b < 0 or a >= n or b >= n or ids[a] != tree_ids[e, 0] or ids[b] != tree_ids[e, 1]:
            return False
        lo[e] = min(a, b)
        hi[e] = max(a, b)
    first = np.zeros(n + 1, np.int64)   # counting sort by the lower index
    for e in range(k):
        first[lo[e] + 1] += 1
    for a in range(n):
        first[a + 1] += first[a]
    for e in range(k):
        j = first[lo[e]]
        first[lo[e]] += 1
        tree[j, 0] = lo[e]
        tree[j, 1] = hi[e]
        tree_ids[j, 0] = ids[lo[e]]
        tree_ids[j, 1] = ids[hi[e]]
    return True


class ClusterRoots:
    """:func:`list_component_roots` from step to step, for liquid that is one body most of the time
    (a merged drop).  When the last full search found the ``sel`` particles to be a single cluster,
    its spanning tree (m - 1 pairs, by index and by particle id) is checked instead: if the ``sel``
    particles are the same m and every tree pair is still closer than ``radius``, they are still
    one cluster, whose root is the lowest index among them: the same roots as a full search,
    which runs otherwise.  After a rebuild's reordering the tree's indices are found again from
    the ids.  The tree kept is that of the pairs closer than SHORT x ``radius`` where they alone
    join the cluster: the union-find's own tree links each particle to the first neighbour found
    in list order, often near ``radius``, and some such pair crosses it within a step or two.
    The check costs a third of the search on a merged drop, with the same roots.  (Where the lists miss a pair within ``radius``, which
    the skin test is there to prevent, a tree pair is still counted: the roots are then those
    of the positions, not of the lists.)"""

    SHORT = 0.6   # 1.2 h for the support's 2h: the lattice's nearest and face-diagonal neighbours

    def __init__(self):
        self.tree = None      # (m - 1, 2) indices of the last single cluster's spanning tree
        self.tree_ids = None  # the same pairs as particle ids
        self.count = -1       # its m
        self.slot = np.zeros(0, np.int64)
        self.full_searches = 0

    def _holds(self, x, sel, radius, box, ids) -> bool:
        status = _tree_status(x, ids, sel, self.tree, self.tree_ids, float(radius) ** 2, box)
        if status == STALE:
            if self.slot.shape[0] <= ids.max():
                self.slot = np.full(int(ids.max()) + 1, -1, np.int64)
            if not _remap_tree(ids, sel, self.tree, self.tree_ids, self.slot):
                return False
            status = _tree_status(x, ids, sel, self.tree, self.tree_ids, float(radius) ** 2, box)
        return status == HOLDS

    def roots(self, x, start, nbr, sel, radius, box, ids):
        m = int(np.count_nonzero(sel))
        if self.tree is not None and m == self.count and m > 0 and self._holds(x, sel, radius, box, ids):
            root = np.arange(x.shape[0])
            root[sel] = int(np.argmax(sel))
            return root
        self.full_searches += 1
        root, forest = list_component_forest(x, start, nbr, sel, radius, box)
        self.tree = None
        if m > 0 and forest.shape[0] == m - 1:   # one cluster
            short = list_component_forest(x, start, nbr, sel, self.SHORT * radius, box)[1]
            self.tree = np.ascontiguousarray(short if short.shape[0] == m - 1 else forest)
            self.tree_ids = ids[self.tree]
        self.count = m
        return root


def connected_components(x: np.ndarray, radius: float) -> np.ndarray:
    """Label of each point's cluster, points being joined when closer than ``radius`` (not
    periodic): 0 for the largest cluster, 1 for the next, ... (ties by lowest index)."""
    x = np.ascontiguousarray(x, dtype=float)
    if x.shape[0] == 0:
        return np.zeros(0, np.int64)
    roots = _component_roots(x, float(radius))
    uniq, inverse, counts = np.unique(roots, return_inverse=True, return_counts=True)
    rank = np.empty(uniq.size, np.int64)
    rank[np.lexsort((uniq, -counts))] = np.arange(uniq.size)
    return rank[inverse]
