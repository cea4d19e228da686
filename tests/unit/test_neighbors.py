"""Neighbour search against brute force, periodic images included (SPEC §4: exact)."""

import numpy as np
import pytest

from shizuku import neighbors


@pytest.mark.parametrize("periodic", [(False, False, False), (True, False, True), (True, True, True)])
def test_lists_equal_brute_force(periodic):
    rng = np.random.default_rng(1)
    lo, hi = np.zeros(3), np.array([1.0, 0.8, 0.9])
    x = rng.uniform(lo, hi, size=(600, 3))
    radius = 0.21
    box = np.array([hi[k] - lo[k] if periodic[k] else 0.0 for k in range(3)])
    order, grid, start = neighbors.sort_order(x, radius, lo, hi, periodic)
    xs = np.ascontiguousarray(x[order])
    need = np.ones(len(xs), bool)
    nl = neighbors.build_lists(xs, need, grid, start, radius, periodic, box)
    ref = neighbors.brute_force(xs, radius, box)
    for i in range(len(xs)):
        got = nl.nbr[nl.start[i]:nl.start[i + 1]]
        assert len(set(got.tolist())) == len(got)
        assert set(got.tolist()) == ref[i]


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
