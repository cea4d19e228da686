"""Free-surface detection and normals (Marrone et al. 2010) on a lattice sphere, a slab on a
wall and a full periodic box; the closed-form eigenvalue against numpy."""

import numpy as np
import pytest

from shizuku.config import config_from_tree
from shizuku.physics import surface
from shizuku.records import Sets, fields, pairs
from shizuku.run import Simulation
from shizuku.state import LIQUID


def _sim(tree):
    base = {"case": {"name": "t", "end_time": 0.01, "output_interval": 0.01}, "physics": {"gravity": [0, 0, 0]}}
    base.update(tree)
    sim = Simulation(config_from_tree(base, "test"), None)
    sim.initialise()
    return sim


def _detect(sim):
    out = surface.detect_state(sim.state, sim.nl, sim.par)
    return out.lam, out.normal, out.surface


def _slab_on_wall(dx):
    """A 6 mm liquid slab standing in a wall tray open at the top, periodic in x and y."""
    return _sim({"numerics": {"dx": dx},
                 "body": [{"shape": "box", "lo": [0, 0, 0], "hi": [0.01, 0.01, 0.006]}],
                 "wall": [{"shape": "box", "lo": [0, 0, 0], "hi": [0.01, 0.01, 0.02],
                           "open": ["+z", "-x", "+x", "-y", "+y"]}],
                 "domain": {"lo": [0, 0, -0.005], "hi": [0.01, 0.01, 0.02], "periodic": [True, True, False]}})


def test_min_eigenvalue_matches_numpy():
    rng = np.random.default_rng(1)
    for _ in range(200):
        a = rng.normal(size=(3, 3))
        a = a + a.T
        lam = surface.sym3_min_eigenvalue(a[0, 0], a[0, 1], a[0, 2], a[1, 1], a[1, 2], a[2, 2])
        assert lam == pytest.approx(np.linalg.eigvalsh(a)[0], abs=1e-9)
    assert surface.sym3_min_eigenvalue(2.0, 0.0, 0.0, 1.0, 0.0, 3.0) == 1.0


@pytest.mark.parametrize("kind", ["lattice", "conformed"])
def test_sphere_surface_shell_and_radial_normals(kind):
    R, dx = 1e-3, 1e-4
    sim = _sim({"numerics": {"dx": dx},
                "body": [{"shape": "sphere", "center": [0, 0, 0], "radius": R, "surface": kind}]})
    lam, normal, surf = _detect(sim)
    x = sim.state.x
    r = np.linalg.norm(x, axis=1)
    s = surf == 1
    # the outer shell is found, nothing deep inside is
    assert s[r > R - 0.5 * dx].all()
    assert not s[r < R - 2.5 * dx].any()
    # normals of surface particles point outwards, along the radius
    cosang = np.einsum("ij,ij->i", normal[s], x[s] / r[s, None])
    assert cosang.min() > 0.9
    assert cosang.mean() > 0.97   # raw lattice: the staircase tilts single normals (0.976 measured)
    # interior particles have a full renormalisation matrix
    assert np.allclose(lam[r < R - (3 if kind == "lattice" else 4) * dx], 1.0, atol=1e-3)


def test_full_periodic_box_has_no_surface(periodic_cube):
    sim = Simulation(periodic_cube, None)
    sim.initialise()
    lam, normal, surf = _detect(sim)
    assert not surf.any()
    assert np.allclose(lam, 1.0, atol=1e-9)


def test_slab_on_wall_top_is_surface_bottom_is_not():
    dx = 1e-3
    sim = _slab_on_wall(dx)
    lam, normal, surf = _detect(sim)
    s = sim.state
    liq = s.phase == LIQUID
    z = s.x[:, 2]
    top = liq & (z > 0.0055)
    assert surf[top].all()
    assert np.allclose(normal[top], [0, 0, 1], atol=1e-6)
    assert not surf[liq & (z < 0.004)].any()   # the wall side is covered


def test_surface_band_counts_supports():
    R, dx = 1e-3, 1e-4
    sim = _sim({"numerics": {"dx": dx}, "body": [{"shape": "sphere", "center": [0, 0, 0], "radius": R}]})
    lam, normal, surf = _detect(sim)
    band = np.empty(sim.state.n, np.int8)
    surface.surface_band(sim.state.x, sim.state.phase, pairs(sim.nl), sim.par.kernel, surf, 2, band)
    r = np.linalg.norm(sim.state.x, axis=1)
    assert (band[surf == 1] == 0).all()
    assert (band[r < R - 6 * sim.par.h] == surface.FAR).all()
    assert set(np.unique(band)) <= {0, 1, 2, surface.FAR}


def test_fused_predictor_sum_equals_the_predictors_own_pass():
    """The detection's pass may form the pressure predictor's sum too (step.advance, stage 0):
    with walls (their pressure extrapolated), a jittered slab and a hydrostatic-like pressure,
    the velocity it gives equals pressure_predictor's to round-off, and lambda, the normals and
    grad C are those of the detection alone."""
    from shizuku.physics import pressure_correction as pc
    from shizuku.physics.walls import liquid_weight, near_walls
    dx = 1e-3
    sim = _slab_on_wall(dx)
    s, par, nl = sim.state, sim.par, sim.nl
    liq = np.flatnonzero(s.phase == LIQUID)
    rng = np.random.default_rng(5)
    s.x[liq] += rng.normal(0.0, 0.05 * dx, (liq.size, 3))
    s.p[liq] = 1000.0 * 9.81 * (0.006 - s.x[liq, 2]) + rng.normal(0.0, 1.0, liq.size)
    s.rho[liq] *= 1.0 + rng.normal(0.0, 1e-3, liq.size)
    n = s.n
    lw = np.empty(n)
    liquid_weight(s.phase, lw)
    walls = near_walls(s.phase, nl.start, nl.nbr)
    g = np.array([0.0, 0.0, -9.81])
    dt = 1e-4
    S = Sets(liq, walls, lw, np.zeros(n, np.bool_))
    sv = par.solver._replace(g=g)

    def scratch():
        z = np.zeros
        return pc.Scratch(z(n), z(n), z((n, 3)), z(n), z(n), z(n), z(n), z(n))

    def out():
        return surface.SurfaceFields(np.empty(n), np.empty((n, 3)), np.zeros((n, 3)), np.empty(n, np.int8))

    # the predictor's own pass
    v1, p1 = s.v.copy(), s.p.copy()
    pc.pressure_predictor(fields(s)._replace(v=v1, p=p1), pairs(nl), S, par.kernel, sv, scratch(), dt, np.zeros((n, 3)))
    # the detection alone
    out0 = out()
    surface.detect(fields(s), pairs(nl), liq, par.kernel, par.rho0, out0)
    gc0 = out0.grad_c
    # fused
    v2, p2, grad_p = s.v.copy(), s.p.copy(), np.zeros((n, 3))
    work = scratch()
    pc.predictor_coefficients(fields(s)._replace(p=p2), pairs(nl), S, par.kernel, sv, work)
    out1 = out()
    surface.detect(fields(s), pairs(nl), liq, par.kernel, par.rho0, out1, coef=work.coef, grad_p=grad_p)
    gc1 = out1.grad_c
    pc.add_pressure_velocity(v2, liq, grad_p, dt)
    dv1, dv2 = v1 - s.v, v2 - s.v
    assert np.abs(dv1[liq]).max() > 1e-3                         # the pressure gradient moves the liquid
    assert np.abs(dv2 - dv1).max() <= 1e-12 * np.abs(dv1).max()
    assert np.array_equal(p1, p2)                                 # the walls' extrapolated pressure
    assert np.abs(gc1 - gc0).max() <= 1e-12 * np.abs(gc0).max()
    assert np.allclose(out1[0], out0[0], rtol=0, atol=1e-12) and np.array_equal(out1[2], out0[2])
    assert np.allclose(out1[1], out0[1], rtol=0, atol=1e-12)
