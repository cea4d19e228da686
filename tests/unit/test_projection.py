"""The pressure projection (physics/projection.py) on a ball of water, at 0 and 10 % jitter.

* the consistent divergence is exact for a linear velocity field at every particle, the
  truncated support at the surface included;
* a pressure equal to the void's everywhere gives no acceleration at any particle (balanced by
  construction), and the solve of a source-free ball returns that uniform pressure;
* the Laplacian is exact for z^2 on the lattice, and V times it is symmetric;
* a smooth divergent velocity field is projected: more than a support below the surface the
  divergence left is a small fraction of the one before.
"""

import numpy as np
import pytest
from conftest import jittered_ball

from shizuku.physics import projection as pj
from shizuku.records import fields, pairs
from shizuku.state import LIQUID

DX = 1e-4
R = 8 * DX


def _ball(jitter: float, seed: int = 7):
    return jittered_ball(jitter, seed, {"solver": {"scheme": "projection", "warm_start": False}}, dx=DX)


def _band(sim):
    """Kernel supports to the free surface per particle (surface.surface_band)."""
    from shizuku.physics.shifting import BAND_HOPS
    from shizuku.physics.surface import detect_state, surface_band
    surf = detect_state(sim.state, sim.nl, sim.par).surface
    band = np.zeros(sim.state.n, np.int8)
    surface_band(sim.state.x, sim.state.phase, pairs(sim.nl), sim.par.kernel, surf, BAND_HOPS, band)
    return band


@pytest.mark.parametrize("jitter", [0.0, 0.10])
def test_divergence_exact_for_a_linear_field(jitter):
    sim = _ball(jitter)
    s = sim.state
    A = np.array([[1.0, 2.0, -0.5], [0.3, -3.0, 1.0], [0.0, 0.7, 0.5]]) * 100.0   # [1/s]
    s.v[:] = s.x @ A.T
    n = s.n
    src, rho = np.zeros(n), np.zeros(n)
    band = np.full(n, 2, np.int8)        # below the surface layer alpha = 0 leaves the divergence alone
    dt = 1e-3
    pj.sources(fields(s), pairs(sim.nl), sim.par.kernel, band, 1000.0, dt, 0.0, src, rho, np.zeros(3))
    liq = s.phase == LIQUID
    assert np.allclose(src[liq] * dt, np.trace(A), rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("jitter", [0.0, 0.10])
def test_uniform_void_pressure_is_balanced(jitter):
    sim = _ball(jitter)
    s = sim.state
    liq = np.flatnonzero(s.phase == LIQUID)
    s.p[:] = 0.2
    p_void = np.full(s.n, 0.2)
    vol = np.zeros(s.n)
    vol[liq] = s.m[liq] / 1000.0
    acc = np.zeros((s.n, 3))
    pj.pressure_acceleration(fields(s), pairs(sim.nl), liq, sim.par.kernel, vol, p_void,
                             sim.par.projection._replace(beta_grad=(2.0, 1.3)), _band(sim), acc)
    assert np.abs(acc).max() < 1e-12
    # without the void's share the surface particles would be pushed out (the check can fail)
    pj.pressure_acceleration(fields(s), pairs(sim.nl), liq, sim.par.kernel, vol, np.zeros(s.n),
                             sim.par.projection._replace(beta_grad=(2.0, 1.3)), _band(sim), acc)
    assert np.abs(acc).max() > 1.0


def test_source_free_ball_takes_the_void_pressure():
    sim = _ball(0.10)
    s = sim.state
    s.v[:] = 0.0
    s.p[:] = 0.0
    n = s.n
    iters, res, ok = pj.solve_pressure(fields(s), pairs(sim.nl), sim.par.kernel, sim.par.projection._replace(alpha=0.0), 1e-3,
                                       np.full(n, 2, np.int8), np.full(n, 0.35), np.zeros(n), np.zeros(n))
    liq = s.phase == LIQUID
    assert ok and iters > 0
    assert np.abs(s.p[liq] - 0.35).max() < 1e-6


def test_laplacian_exact_for_a_quadratic_on_the_lattice():
    """V times the Laplacian: symmetric; its row of a particle with a full support, applied to
    z^2, gives 2 V / rho0 (the void rows are left out: they are not full)."""
    sim = _ball(0.0)
    s = sim.state
    par = sim.par
    n = s.n
    A, _, rows, diag = pj.assemble(fields(s), pairs(sim.nl), par.kernel, par.projection._replace(beta=(1.0, 1.0)),
                                   1e-3, _band(sim), np.zeros(n), np.zeros(n), np.zeros(n))
    assert abs(A - A.T).max() < 1e-12 * abs(A).max()
    z = s.x[rows, 2]
    r = np.linalg.norm(s.x[rows], axis=1)
    deep = r < R - 4 * DX
    vol = DX ** 3
    lap = -(A @ (z * z))[deep] / vol          # (A = -(V times the Laplacian))
    assert np.allclose(lap, 2.0 / 1000.0, rtol=1e-9)
    # a deep row is full: no void coupling (its diagonal is the off-diagonal sum)
    off = np.asarray(A.sum(axis=1)).ravel()
    assert np.abs(off[deep]).max() < 1e-9 * diag[deep].max()
    assert off[~deep].max() > 1e-3 * diag.max()


@pytest.mark.parametrize("jitter, left", [(0.0, 0.1), (0.05, 0.5)])
def test_projection_removes_most_of_a_divergence(jitter, left):
    """On the lattice 4 % of the divergence is left, at a 0.05 dx jitter 29 % (the Brookshaw
    Laplacian is not the divergence of the discrete gradient on disordered particles)."""
    sim = _ball(jitter)
    s = sim.state
    par = sim.par
    liq = np.flatnonzero(s.phase == LIQUID)
    s.v[:] = 0.0
    k = np.pi / (2 * R)      # a smooth field, divergent: the projection is approximate at the particle scale
    s.v[liq, 0] = 1e-3 * np.sin(k * s.x[liq, 0]) * np.cos(k * s.x[liq, 1])
    s.v[liq, 2] = 1e-3 * np.sin(k * s.x[liq, 2])
    dt = 5e-4
    band = _band(sim)
    n = s.n
    src, rho = np.zeros(n), np.zeros(n)
    pj.sources(fields(s), pairs(sim.nl), par.kernel, band, 1000.0, dt, 0.0, src, rho, np.zeros(3))
    deep = band[liq] >= 2
    before = np.abs(src[liq][deep]).mean()
    x0 = s.x.copy()
    proj = pj.Projection()
    proj.project(s, pairs(sim.nl), liq, par.kernel, par.projection._replace(alpha=0.0), dt, band, np.zeros(n),
                 np.zeros((n, 3)), True)
    s.v[liq] += (s.x[liq] - x0[liq]) / dt
    pj.sources(fields(s), pairs(sim.nl), par.kernel, band, 1000.0, dt, 0.0, src, rho, np.zeros(3))
    after = np.abs(src[liq][deep]).mean()
    assert after < left * before      # (more than a support below the surface)


def test_void_weights_put_the_condition_on_the_surface():
    """The void's share of a first-layer particle's support sits 1.02 dx above it on average, the
    surface 0.5 dx: weight 2.04; one layer down only the lattice points 2 dx above are void."""
    b0, b1 = pj.void_weights(1.2)
    assert abs(b0 - 2.0448) < 1e-3 and abs(b1 - 4.0 / 3.0) < 1e-9
