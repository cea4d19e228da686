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


def _lists(x, radius):
    order, grid, start = neighbors.sort_order(x, radius, x.min(0), x.max(0), (False,) * 3)
    xs = np.ascontiguousarray(x[order])
    return order, xs, neighbors.build_lists(xs, np.ones(len(xs), bool), grid, start, radius, (False,) * 3, np.zeros(3))


def test_component_forest_spans_each_cluster():
    """The forest of the union-find: m - (number of clusters) pairs, each closer than the radius
    and inside one cluster, joining every cluster's particles."""
    rng = np.random.default_rng(7)
    x = np.concatenate([c + rng.normal(0, 0.03, (40, 3)) for c in rng.uniform(0, 1, (8, 3))])
    _, xs, nl = _lists(x, 0.08)
    sel = rng.uniform(size=len(xs)) < 0.8
    for chunks in (1, 2, 5):
        roots, forest = neighbors.list_component_forest(xs, nl.start, nl.nbr, sel, 0.05, np.zeros(3), chunks)
        assert np.array_equal(roots, neighbors.list_component_roots(xs, nl.start, nl.nbr, sel, 0.05, np.zeros(3)))
        assert forest.shape[0] == sel.sum() - len(set(roots[sel].tolist()))
        assert np.all(sel[forest]) and np.all(roots[forest[:, 0]] == roots[forest[:, 1]])
        assert np.all(np.sum((xs[forest[:, 0]] - xs[forest[:, 1]]) ** 2, axis=1) < 0.05 ** 2)
        # the forest alone joins each cluster: its own union-find gives the same roots
        parent = np.arange(len(xs))
        for a, b in forest:
            neighbors._union(parent, a, b)
        assert np.array_equal(neighbors._flatten(parent), roots)


def test_cluster_roots_equal_a_full_search_step_by_step():
    """ClusterRoots (the spanning tree of the last single cluster checked, particles tracked by
    id across reorderings) gives the full search's roots on every state of a sequence that
    moves, reorders, splits, merges and changes the selected set."""
    rng = np.random.default_rng(11)
    g = np.arange(7) * 0.02                  # one blob, a jittered lattice of spacing 0.02: one
    x = np.stack(np.meshgrid(g, g, g[:6], indexing="ij"), -1).reshape(-1, 3)   # cluster at radius 0.05
    n = x.shape[0]
    x = x + rng.normal(0, 0.002, x.shape)
    ids = np.arange(n) + 1000
    sel = np.ones(n, np.bool_)
    cr = neighbors.ClusterRoots()
    searches = []
    for step in range(40):
        x = x + rng.normal(0, 0.0005, x.shape)
        at = {int(i): k for k, i in enumerate(ids)}
        if step == 10:                       # a particle leaves the blob: two clusters
            x[at[1005]] += 1.0
        if step == 20:                       # and comes back
            x[at[1005]] = x[at[1006]] + 0.01
        if step == 25:                       # one fewer selected (and it moves away)
            sel = sel.copy(); sel[at[1007]] = False; x[at[1007]] += 1.0
        if step == 28:                       # the same count selected, another set: two clusters
            sel = sel.copy(); sel[at[1007]] = True; sel[at[1100]] = False
        if step == 31:                       # all selected, one cluster again
            sel = np.ones(n, np.bool_); x[at[1007]] = x[at[1008]] + 0.01
        if step % 3 == 0:                    # a rebuild reorders the particles
            p = rng.permutation(n)
            x, ids, sel = x[p], ids[p], sel[p]
        order, xs, nl = _lists(x, 0.06)
        x, ids, sel = xs, ids[order], sel[order]
        got = cr.roots(x, nl.start, nl.nbr, sel, 0.05, np.zeros(3), ids)
        ref = neighbors.list_component_roots(x, nl.start, nl.nbr, sel, 0.05, np.zeros(3))
        assert np.array_equal(got, ref), step
        searches.append(cr.full_searches)
    # the check took the place of the search on most steps; the split, the return and each change
    # of the selected set made it search again
    assert searches[-1] < 20
    assert all(searches[k] > searches[k - 1] for k in (10, 20, 25, 28, 31))
    assert searches[9] == searches[0] and searches[24] == searches[20]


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
    """trim_into: every row keeps exactly its neighbours closer than the cut radius, in order."""
    rng = np.random.default_rng(7)
    box = np.array([1.0, 0.0, 0.0])
    x = rng.uniform(0, 1, (600, 3))
    order, grid, start = neighbors.sort_order(x, 0.15, np.zeros(3), np.ones(3), (True, False, False))
    xs = np.ascontiguousarray(x[order])
    nl = neighbors.build_lists(xs, np.ones(len(xs), bool), grid, start, 0.15, (True, False, False), box)
    ts, tn = neighbors.room_to_cut(nl.start, nl.nbr)
    neighbors.trim_into(xs, nl.start, nl.nbr, 0.1, box, ts, tn)
    ref = neighbors.brute_force(xs, 0.1, box)
    for i in range(len(xs)):
        row = nl.nbr[nl.start[i]:nl.start[i + 1]]
        d = xs[i] - xs[row]
        d[:, 0] -= np.rint(d[:, 0])
        kept = row[(d ** 2).sum(1) < 0.01]
        assert tn[ts[i]:ts[i + 1]].tolist() == kept.tolist()
        assert set(kept.tolist()) == ref[i]


def test_a_cut_into_arrays_that_hold_an_earlier_cut_is_that_of_new_arrays():
    """trim_into over arrays holding a cut at other positions and another radius (the step's one
    pair of cut arrays, step.Lists) gives the cut that it makes into new arrays."""
    rng = np.random.default_rng(11)
    box = np.zeros(3)
    x = rng.uniform(0, 1, (500, 3))
    order, grid, start = neighbors.sort_order(x, 0.15, np.zeros(3), np.ones(3), (False,) * 3)
    xs = np.ascontiguousarray(x[order])
    nl = neighbors.build_lists(xs, np.ones(len(xs), bool), grid, start, 0.15, (False,) * 3, box)
    out_start, out_nbr = neighbors.room_to_cut(nl.start, nl.nbr)
    m = neighbors.trim_into(xs, nl.start, nl.nbr, 0.14, box, out_start, out_nbr)
    assert m == out_start[-1] and 0 < m < nl.nbr.size
    moved = xs + rng.normal(0, 0.01, xs.shape)
    m2 = neighbors.trim_into(moved, nl.start, nl.nbr, 0.1, box, out_start, out_nbr)
    ts, tn = neighbors.room_to_cut(nl.start, nl.nbr)
    assert neighbors.trim_into(moved, nl.start, nl.nbr, 0.1, box, ts, tn) == m2 < m
    assert np.array_equal(out_start, ts) and np.array_equal(out_nbr[:m2], tn[:m2])


def test_a_cut_with_empty_rows_between_the_rows_is_exact():
    """trim_into where many rows are empty or keep nothing (walls without lists, a small cut
    radius): every row is that of the brute-force cut, whatever the ranges the rows are split
    into for the threads."""
    rng = np.random.default_rng(5)
    box = np.zeros(3)
    x = rng.uniform(0, 1, (400, 3))
    order, grid, start = neighbors.sort_order(x, 0.2, np.zeros(3), np.ones(3), (False,) * 3)
    xs = np.ascontiguousarray(x[order])
    need = rng.uniform(size=400) < 0.3
    nl = neighbors.build_lists(xs, need, grid, start, 0.2, (False,) * 3, box)
    out_start = np.empty_like(nl.start)
    out_nbr = np.full_like(nl.nbr, -1)
    m = neighbors.trim_into(xs, nl.start, nl.nbr, 0.08, box, out_start, out_nbr)
    ref = neighbors.brute_force(xs, 0.08, box)
    for i in range(len(xs)):
        row = out_nbr[out_start[i]:out_start[i + 1]].tolist()
        assert row == sorted(row, key=nl.nbr[nl.start[i]:nl.start[i + 1]].tolist().index)
        assert set(row) == (ref[i] if need[i] else set())
    assert m == out_start[-1]
    # the ranges in the order that threads could least afford (each after the one behind it)
    keep = np.zeros(nl.nbr.size, bool)
    for i in range(len(xs)):
        for k in range(nl.start[i], nl.start[i + 1]):
            keep[k] = nl.nbr[k] in ref[i]
    worst = np.full_like(nl.nbr, -1)
    n, chunks = len(xs), 16
    for c in reversed(range(chunks)):
        lo, hi = c * n // chunks, (c + 1) * n // chunks
        for a in range(lo, hi):
            neighbors._copy_kept.py_func(nl.start, nl.nbr, keep, out_start, worst, a, out_start[hi])
    assert np.array_equal(worst[:m], out_nbr[:m])
