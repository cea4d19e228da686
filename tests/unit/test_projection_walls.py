"""The pressure projection (physics/projection.py) with walls: water in a closed tank, open at the
top, on the lattice and with its liquid particles jittered by 10 % of dx.

* the hydrostatic pressure rho0 g (H - z) balances gravity exactly wherever the support holds no
  void (the renormalised gradient, walls continued hydrostatically), at any arrangement of the
  particles, next to the walls included; on the lattice in the surface layers too;
* V times the Laplacian stays symmetric with walls (their pairs are Neumann terms of the right
  side);
* with the walls moving at dt g in the viscous ghost velocity a liquid at rest feels no drag;
* the Poisson solve of the tank at rest, moved by dt^2 g at v = dt g by the inertial move,
  returns the hydrostatic pressure of the positions before it, and the multigrid preconditioner
  the same pressure in fewer iterations.
"""

import numpy as np
import pytest

from shizuku.config import config_from_tree
from shizuku.physics import projection as pj
from shizuku.physics.density import summation_density
from shizuku.records import fields, pairs
from shizuku.run import Simulation
from shizuku.state import LIQUID

DX = 1e-3
H = 8 * DX          # water depth [m]
G = 9.81


def _tank(jitter: float, seed: int = 3):
    tree = {
        "case": {"name": "tank", "end_time": 0.01, "output_interval": 0.01},
        "numerics": {"dx": DX}, "physics": {"gravity": [0.0, 0.0, -G]},
        "solver": {"scheme": "projection"},
        "domain": {"lo": [-0.004, -0.004, -0.004], "hi": [0.010, 0.010, 0.016]},
        "body": [{"shape": "box", "lo": [0.0, 0.0, 0.0], "hi": [0.006, 0.006, H]}],
        "wall": [{"shape": "box", "lo": [0.0, 0.0, 0.0], "hi": [0.006, 0.006, 0.012], "open": ["+z"]}],
    }
    sim = Simulation(config_from_tree(tree, "test"), None)
    sim.initialise()
    s = sim.state
    liq = s.phase == LIQUID
    rng = np.random.default_rng(seed)
    s.x[liq] += rng.normal(0.0, jitter * DX, (int(liq.sum()), 3))
    sim.rebuild()
    summation_density(fields(sim.state), pairs(sim.nl), sim.par.kernel)
    return sim


def _band(sim):
    """Layers below the flat free surface at z = H (0: the surface layer), 5 deeper than two."""
    z = sim.state.x[:, 2]
    depth = (H - z) / DX
    return np.where(depth < 1.0, 0, np.where(depth < 2.0, 1, 5)).astype(np.int8)


@pytest.mark.parametrize("jitter", [0.0, 0.10])
def test_hydrostatic_pressure_balances_gravity(jitter):
    sim = _tank(jitter)
    s, par = sim.state, sim.par
    liq = np.flatnonzero(s.phase == LIQUID)
    s.p[:] = 0.0
    s.p[liq] = 1000.0 * G * (H - s.x[liq, 2])
    band = _band(sim)
    acc = np.zeros((s.n, 3))
    pj.pressure_acceleration(fields(s), pairs(sim.nl), liq, par.kernel, s.m / 1000.0, np.zeros(s.n),
                             par.projection, band, acc)
    res = np.linalg.norm(acc[liq] + par.gravity, axis=1)
    deep = band[liq] >= 2
    assert res[deep].max() < 1e-9 * G
    if jitter == 0.0:
        # the surface layers too, away from the contact line (the walls' continued pressure
        # above the surface is not the void's)
        x = s.x[liq]
        inner = (np.minimum(x[:, 0], 0.006 - x[:, 0]) > 2.4 * DX) & (np.minimum(x[:, 1], 0.006 - x[:, 1]) > 2.4 * DX)
        assert res[inner].max() < 1e-9 * G
    # the same sums without the walls' hydrostatic continuation do not balance (the check can fail)
    flat = par.projection._replace(g=np.zeros(3))
    pj.pressure_acceleration(fields(s), pairs(sim.nl), liq, par.kernel, s.m / 1000.0, np.zeros(s.n), flat, band, acc)
    assert np.linalg.norm(acc[liq] + par.gravity, axis=1).max() > 0.1 * G


def test_laplacian_with_walls_is_symmetric():
    sim = _tank(0.10)
    n = sim.state.n
    A, _, _, _ = pj.assemble(fields(sim.state), pairs(sim.nl), sim.par.kernel, sim.par.projection, 1e-3, _band(sim),
                             np.zeros(n), np.zeros(n), np.zeros(n))
    assert abs(A - A.T).max() < 1e-12 * abs(A).max()


def test_tank_at_rest_solves_to_the_hydrostatic_pressure():
    sim = _tank(0.0)
    s, par = sim.state, sim.par
    dt = 1e-3
    liq = s.phase == LIQUID
    s.v[liq] = dt * par.gravity          # after the inertial move from rest
    z0 = s.x[liq, 2].copy()
    s.x[liq] += dt * dt * par.gravity
    s.p[:] = 0.0
    n = s.n
    iters, res, ok = pj.solve_pressure(fields(s), pairs(sim.nl), par.kernel, par.projection, dt, _band(sim),
                                       np.zeros(n), np.zeros(n), np.zeros(n))
    assert ok and iters > 0
    err = s.p[liq] - 1000.0 * G * (H - z0)
    assert np.abs(err).max() < 0.005 * 1000.0 * G * H


def test_multigrid_preconditioner_same_pressure_fewer_iterations():
    """The algebraic-multigrid preconditioner (pyamg) gives the Jacobi one's pressure to the
    solver's tolerance in a fraction of its iterations, keeps its hierarchy for the next solve of
    the same size and builds a new one when the number of unknowns changes."""
    out = {}
    for name in ("Jacobi", "Vanek1996"):
        sim = _tank(0.10)
        s, par = sim.state, sim.par
        dt = 1e-3
        liq = s.phase == LIQUID
        s.v[liq] = dt * par.gravity
        s.x[liq] += dt * dt * par.gravity
        s.p[:] = 0.0
        n = s.n
        pre = pj.Preconditioner(name)
        sv = par.projection._replace(preconditioner=name)
        iters, res, ok = pj.solve_pressure(fields(s), pairs(sim.nl), par.kernel, sv, dt, _band(sim), np.zeros(n),
                                           np.zeros(n), np.zeros(n), pre)
        assert ok
        out[name] = (iters, s.p[liq].copy(), pre)
    (ij, pj_, _), (ia, pa, pre) = out["Jacobi"], out["Vanek1996"]
    assert np.abs(pa - pj_).max() < 1e-5 * 1000.0 * G * H
    assert ia < ij / 2
    A1 = pre.ml
    from scipy.sparse import identity
    pre.operator(identity(len(pa), format="csr") * 2.0, None)
    assert pre.ml is A1 and pre.builds == 1   # same size: kept
    pre.operator(identity(len(pa) - 1, format="csr") * 2.0, None)
    assert pre.builds == 2


def test_viscous_walls_move_with_the_gravity_increment():
    """With the walls' ghost velocity taken to move at dt g (viscosity.wall_ghost_velocity, the
    projection's choice), a liquid at rest after the inertial move, v = dt g, feels no viscous
    drag from the floor; with walls at rest its bottom layer does (the check can fail)."""
    from shizuku.physics import viscosity
    from shizuku.step import form_sets

    sim = _tank(0.0)
    s, par = sim.state, sim.par
    dt = 1e-3
    liq = np.flatnonzero(s.phase == LIQUID)
    S = form_sets(s, sim.nl, sim.ws)
    drag = {}
    for name, wall_v in (("moving", dt * par.gravity), ("at rest", np.zeros(3))):
        s.v[:] = 0.0
        s.v[liq] = dt * par.gravity
        x0 = s.x.copy()
        vg = np.zeros((s.n, 3))
        acc = np.zeros((s.n, 3))
        viscosity.wall_ghost_velocity(fields(s), pairs(sim.nl), S, par.kernel, vg, wall_v)
        viscosity.apply_viscosity(fields(s), pairs(sim.nl), liq, par.kernel, par.viscous, dt, acc, vg, np.zeros(s.n))
        drag[name] = np.abs(acc[liq]).max()
        s.x[:] = x0
    assert drag["moving"] < 1e-9 * G
    assert drag["at rest"] > 1e-3 * G
