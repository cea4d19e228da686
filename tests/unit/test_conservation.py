"""Mass and momentum in a closed periodic box; uniform lattice stays at rest."""

import numpy as np

from shizuku.run import Simulation


def test_mass_and_momentum_conserved(periodic_cube):
    sim = Simulation(periodic_cube, None)
    sim.initialise()
    sim.next_output = 1e9
    s = sim.state
    rng = np.random.default_rng(0)
    s.v[:] = rng.normal(0, 0.01, s.v.shape)
    s.v -= s.v.mean(axis=0)
    p0 = (s.m[:, None] * s.v).sum(axis=0)
    m0 = s.m.sum()
    for _ in range(10):
        sim.do_step(1.0)
    p1 = (s.m[:, None] * s.v).sum(axis=0)
    scale = (s.m[:, None] * np.abs(s.v)).sum()
    assert s.m.sum() == m0
    assert np.all(np.abs(p1 - p0) < 1e-9 * scale)
    assert sim.last_info.density_error <= periodic_cube.solver.density_tolerance


def test_lattice_at_rest_stays_at_rest(periodic_cube):
    sim = Simulation(periodic_cube, None)
    sim.initialise()
    sim.next_output = 1e9
    x0 = sim.state.x.copy()
    ids = sim.state.id.copy()
    for _ in range(3):
        sim.do_step(1.0)
    order = np.argsort(sim.state.id)
    assert np.abs(sim.state.x[order] - x0[np.argsort(ids)]).max() < 1e-12
    assert np.allclose(sim.state.rho, 1000.0, rtol=1e-12)
