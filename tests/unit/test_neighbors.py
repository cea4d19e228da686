"""Neighbour search against brute force, periodic images included (SPEC §4: exact)."""

import numpy as np
import pytest

from shizuku import neighbors
from shizuku.errors import SimulationError


@pytest.mark.parametrize("periodic", [(False, False, False), (True, False, True), (True, True, True)])
@pytest.mark.parametrize("cap_hint", [0, 3, 40])   # two passes; one pass overflowing (redone); one pass
def test_lists_equal_brute_force(periodic, cap_hint):
    rng = np.random.default_rng(1)
    lo, hi = np.zeros(3), np.array([1.0, 0.8, 0.9])
    x = rng.uniform(lo, hi, size=(600, 3))
    radius = 0.21
    box = np.array([hi[k] - lo[k] if periodic[k] else 0.0 for k in range(3)])
    order, grid, start = neighbors.sort_order(x, radius, lo, hi, periodic)
    xs = np.ascontiguousarray(x[order])
    need = np.ones(len(xs), bool)
    nl = neighbors.build_lists(xs, need, grid, start, radius, periodic, box, cap_hint)
    ref = neighbors.brute_force(xs, radius, box)
    assert nl.max_count == max(len(r) for r in ref)
    for i in range(len(xs)):
        got = nl.nbr[nl.start[i]:nl.start[i + 1]]
        assert len(set(got.tolist())) == len(got)
        assert set(got.tolist()) == ref[i]


def test_short_periodic_axis():
    """A period of 2.6 list radii holds 5 half-radius cells: the stencil (+-2 cells) just does not
    meet its own image, and the lists stay exact; under 2.5 radii the grid is refused."""
    rng = np.random.default_rng(3)
    lo, hi = np.zeros(3), np.array([0.3 * 2.6, 0.3 * 4.4, 1.0])
    x = rng.uniform(lo, hi, size=(400, 3))
    periodic = (True, True, False)
    box = np.array([hi[0], hi[1], 0.0])
    order, grid, start = neighbors.sort_order(x, 0.3, lo, hi, periodic)
    assert grid.ncell[0] == 5 and grid.reach.tolist() == [2, 2, 2]
    xs = np.ascontiguousarray(x[order])
    nl = neighbors.build_lists(xs, np.ones(len(xs), bool), grid, start, 0.3, periodic, box)
    ref = neighbors.brute_force(xs, 0.3, box)
    for i in range(len(xs)):
        assert sorted(nl.nbr[nl.start[i]:nl.start[i + 1]].tolist()) == sorted(ref[i])
    with pytest.raises(SimulationError, match="periodic axis x"):
        neighbors.sort_order(x, 0.3, lo, np.array([0.3 * 2.4, 0.3 * 4.4, 1.0]), periodic)


def test_list_components_equal_grid_components():
    """Clusters from the lists (union-find over close list entries) = clusters found directly."""
    rng = np.random.default_rng(4)
    centres = rng.uniform(0, 1, (12, 3))
    x = np.concatenate([c + rng.normal(0, 0.03, (40, 3)) for c in centres])
    order, grid, start = neighbors.sort_order(x, 0.08, x.min(0), x.max(0), (False,) * 3)
    xs = np.ascontiguousarray(x[order])
    nl = neighbors.build_lists(xs, np.ones(len(xs), bool), grid, start, 0.08, (False,) * 3, np.zeros(3))
    roots = neighbors.list_component_roots(xs, nl.start, nl.nbr, np.ones(len(xs), np.bool_), 0.05, np.zeros(3))
    lab = neighbors.connected_components(xs, 0.05)
    # the same partition: a root <-> label bijection
    pairs = set(zip(roots.tolist(), lab.tolist()))
    assert len(pairs) == len(set(roots.tolist())) == len(set(lab.tolist())) > 1
    assert all(roots[roots] == roots) and all(roots <= np.arange(len(xs)))
    # each root is its cluster's lowest index, so the rows joined in any number of index ranges
    # (in parallel, then the pairs across ranges) give the same roots
    for chunks in (1, 2, 3, 7, 64, 10_000):
        assert np.array_equal(neighbors.list_component_roots(xs, nl.start, nl.nbr, np.ones(len(xs), np.bool_), 0.05,
                                                             np.zeros(3), chunks=chunks), roots)
    # unselected particles are their own roots and join nothing
    sel = rng.uniform(size=len(xs)) < 0.7
    r_sel = neighbors.list_component_roots(xs, nl.start, nl.nbr, sel, 0.05, np.zeros(3), chunks=3)
    lab_sel = neighbors.connected_components(xs[sel], 0.05)
    assert np.array_equal(r_sel[~sel], np.flatnonzero(~sel))
    assert len(set(zip(r_sel[sel].tolist(), lab_sel.tolist()))) == len(set(lab_sel.tolist())) == len(set(r_sel[sel].tolist()))


def test_counting_sort_orders_by_cell():
    cell = np.array([3, 1, 2, 1, 0, 3], dtype=np.int64)
    order, start = neighbors.counting_sort(cell, 4)
    assert cell[order].tolist() == sorted(cell.tolist())
    assert order.tolist() == [4, 1, 3, 2, 0, 5]       # stable
    assert start.tolist() == [0, 1, 3, 4, 6]


def test_only_needed_particles_get_lists():
    x = np.random.default_rng(2).uniform(0, 1, (200, 3))
    order, grid, start = neighbors.sort_order(x, 0.3, np.zeros(3), np.ones(3), (False,) * 3)
    xs = np.ascontiguousarray(x[order])
    need = np.zeros(200, bool)
    need[:10] = True
    nl = neighbors.build_lists(xs, need, grid, start, 0.3, (False,) * 3, np.zeros(3))
    counts = np.diff(nl.start)
    assert counts[10:].sum() == 0 and counts[:10].sum() > 0


def test_trimmed_lists_keep_the_close_pairs_in_order():
    """trim_lists: every row keeps exactly its neighbours closer than the cut radius, in order."""
    rng = np.random.default_rng(7)
    box = np.array([1.0, 0.0, 0.0])
    x = rng.uniform(0, 1, (600, 3))
    order, grid, start = neighbors.sort_order(x, 0.15, np.zeros(3), np.ones(3), (True, False, False))
    xs = np.ascontiguousarray(x[order])
    nl = neighbors.build_lists(xs, np.ones(len(xs), bool), grid, start, 0.15, (True, False, False), box)
    ts, tn = neighbors.trim_lists(xs, nl.start, nl.nbr, 0.1, box)
    ref = neighbors.brute_force(xs, 0.1, box)
    for i in range(len(xs)):
        row = nl.nbr[nl.start[i]:nl.start[i + 1]]
        d = xs[i] - xs[row]
        d[:, 0] -= np.rint(d[:, 0])
        kept = row[(d ** 2).sum(1) < 0.01]
        assert tn[ts[i]:ts[i + 1]].tolist() == kept.tolist()
        assert set(kept.tolist()) == ref[i]
