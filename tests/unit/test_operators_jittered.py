"""The step's operators on disordered particles: a lattice jittered by 5 and 10 % of dx.

On the exact lattice each operator is exact (kernels.lattice_moments); on jittered particles it
is not, and these tests bound its error, so that a change that makes an operator less accurate
on the disordered particles a run actually has fails here:

* the pressure gradient of eq. (2) (pressure_correction.pressure_predictor) for a linear P;
* the viscous term of eq. (2) (viscosity.apply_viscosity, both operators) for a quadratic,
  divergence-free velocity;
* the position correction (pressure_correction.correct_positions) of a compressed slab, which
  must expand it back to a uniform density.

The bounds are the errors measured at each jitter (fixed seeds) with a margin of a third; the
exact lattice (jitter 0) is checked to round-off.
"""

import numpy as np
import pytest
from conftest import step_sets

from shizuku.config import config_from_tree
from shizuku.physics import pressure_correction as pc
from shizuku.physics import viscosity
from shizuku.records import fields, pairs
from shizuku.run import Simulation
from shizuku.state import LIQUID

DX = 1e-3
L = 0.012          # the periodic cube's edge (12 dx)


def _periodic(jitter: float, seed: int = 11) -> Simulation:
    """A fully periodic 12^3 lattice of water at rest, every particle moved by a normal jitter
    of ``jitter`` dx per axis, lists rebuilt and densities summed at the new positions."""
    cfg = config_from_tree({
        "case": {"name": "cube", "end_time": 0.01, "output_interval": 0.01},
        "numerics": {"dx": DX}, "physics": {"gravity": [0, 0, 0]},
        "body": [{"shape": "box", "lo": [0, 0, 0], "hi": [L, L, L]}],
        "domain": {"lo": [0, 0, 0], "hi": [L, L, L], "periodic": [True, True, True]},
    }, "test")
    sim = Simulation(cfg, None)
    sim.initialise()
    rng = np.random.default_rng(seed)
    sim.state.x[:] = np.mod(sim.state.x + rng.normal(0.0, jitter * DX, sim.state.x.shape), L)
    sim.rebuild()
    from shizuku.physics.density import summation_density
    summation_density(fields(sim.state), pairs(sim.nl), sim.par.kernel)
    return sim


def _inner(x):
    """Rows whose supports (2.4 dx) stay clear of the periodic seams, so a polynomial field is
    smooth over them."""
    return np.all((x > 3.5 * DX) & (x < L - 3.5 * DX), axis=1)


# (max, mean) relative errors over the inner rows: measured 0.250, 0.016 at jitter 0.05 and
# 0.576, 0.034 at 0.10 (the symmetric form is not consistent on disordered particles: its point
# error is of the order of the jitter times the support's particle count, its mean small)
GRADIENT_BOUND = {0.0: (1e-12, 1e-12), 0.05: (0.33, 0.022), 0.10: (0.77, 0.046)}


@pytest.mark.parametrize("jitter", [0.0, 0.05, 0.10])
def test_pressure_gradient_of_a_linear_field(jitter):
    """-dt sum_b m_b (P_a/rho_a^2 + P_b/rho_b^2) grad W_ab (the pressure-gradient term, dt = 1,
    v = 0) for P = G . (x - x_c): the acceleration -grad P / rho of the inner particles within
    the bound (point and mean errors), exact on the lattice."""
    sim = _periodic(jitter)
    s, par, ws = sim.state, sim.par, sim.ws
    G = np.array([300.0, -200.0, 500.0])          # Pa/m
    s.p[:] = (s.x - L / 2) @ G
    s.v[:] = 0.0
    pc.pressure_predictor(fields(s), pairs(sim.nl), step_sets(sim), par.kernel, par.solver, ws.correction(), 1.0,
                          np.zeros((s.n, 3)))
    inner = _inner(s.x)
    want = -G[None, :] / s.rho[inner, None]
    err = np.linalg.norm(s.v[inner] - want, axis=1) / np.linalg.norm(G / par.rho0)
    mean_err = np.linalg.norm((s.v[inner] - want).mean(axis=0)) / np.linalg.norm(G / par.rho0)
    bound_max, bound_mean = GRADIENT_BOUND[jitter]
    assert err.max() < bound_max and mean_err < bound_mean


# (max, mean) relative errors: measured Morris 0.181, 3.6e-4 at jitter 0.05 and 0.354, 1.3e-3
# at 0.10; Monaghan-Cleary-Gingold 0.937, 0.028 and 1.818, 0.066 (its pair term acts along the
# line of centres only, so a disordered neighbourhood leaves a large point error)
LAPLACIAN_BOUND = {("morris", 0.0): (1e-12, 1e-12), ("morris", 0.05): (0.24, 5e-4), ("morris", 0.10): (0.47, 1.7e-3),
                   ("monaghan", 0.0): (1e-12, 1e-12), ("monaghan", 0.05): (1.25, 0.038),
                   ("monaghan", 0.10): (2.4, 0.088)}


@pytest.mark.parametrize("form", ["morris", "monaghan"])
@pytest.mark.parametrize("jitter", [0.0, 0.05, 0.10])
def test_viscous_laplacian_of_a_quadratic_field(jitter, form):
    """a_visc = nu lap v = 2 nu c e_x for v = (c z^2, 0, 0) (divergence free), both operators:
    the inner particles' acceleration within the bounds (point and mean errors relative to
    2 nu c), exact on the lattice."""
    sim = _periodic(jitter)
    s, par, nl = sim.state, sim.par, sim.nl
    c = 50.0                                      # 1/(m s)
    z = s.x[:, 2] - L / 2
    v = np.zeros((s.n, 3))
    v[:, 0] = c * z * z
    liq = np.flatnonzero(s.phase == LIQUID)
    vg = v.copy()
    F = fields(s)._replace(x=s.x.copy(), v=v.copy())
    visc = viscosity.Viscous(viscosity.mcg_weight(form), par.viscous.xi)
    acc = np.zeros((s.n, 3))
    viscosity.apply_viscosity(F, pairs(nl), liq, par.kernel, visc, 1.0, acc, vg, np.zeros(s.n))
    nu = s.mu[0] / par.rho0
    want = np.array([2.0 * nu * c, 0.0, 0.0])
    inner = _inner(s.x)
    err = np.linalg.norm(acc[inner] - want, axis=1) / (2.0 * nu * c)
    mean_err = np.linalg.norm(acc[inner].mean(axis=0) - want) / (2.0 * nu * c)
    bound_max, bound_mean = LAPLACIAN_BOUND[(form, jitter)]
    assert err.max() < bound_max and mean_err < bound_mean


# the slab's thickness (standard deviation of z) after the correction against the lattice's, and
# the sweeps it took: measured 0.9978 / 1.0000 / 1.0046 and 8 / 57 / 59 sweeps at jitter 0 / 0.05
# / 0.10 (pressed to 0.98 before)
SLAB_BOUND = {0.0: (0.003, 11), 0.05: (0.003, 76), 0.10: (0.0065, 79)}


@pytest.mark.parametrize("jitter", [0.0, 0.05, 0.10])
def test_correction_expands_a_compressed_slab(jitter):
    """A slab periodic in x and y with free faces in z, its particles pressed together by 2 %
    along z (and jittered): the correction from P = 0 reaches the density tolerance, leaves no
    particle compressed beyond it, keeps P >= 0, and gives the slab back its thickness (the
    standard deviation of z, within the bound) in a bounded number of sweeps."""
    H = 0.008
    cfg = config_from_tree({
        "case": {"name": "slab", "end_time": 0.01, "output_interval": 0.01},
        "numerics": {"dx": DX}, "physics": {"gravity": [0, 0, 0]}, "shifting": {"method": "none"},
        "body": [{"shape": "box", "lo": [0, 0, 0], "hi": [L, L, H]}],
        "domain": {"lo": [0, 0, -L], "hi": [L, L, 2 * L], "periodic": [True, True, False]},
    }, "test")
    sim = Simulation(cfg, None)
    sim.initialise()
    s = sim.state
    z0 = s.x[:, 2].copy()
    rng = np.random.default_rng(5)
    s.x[:, 2] = H / 2 + 0.98 * (s.x[:, 2] - H / 2)
    s.x[:, :2] = np.mod(s.x[:, :2] + rng.normal(0.0, jitter * DX, (s.n, 2)), L)
    s.x[:, 2] += rng.normal(0.0, jitter * DX, s.n)
    sim.rebuild()
    s, par, ws = sim.state, sim.par, sim.ws
    sv = par.solver._replace(tol=1e-3, max_iter=300, warm_start=False)
    ws.p_floor[:] = 0.0
    sweeps, err, ok, _, _, _ = pc.correct_positions(fields(s), pairs(sim.nl), step_sets(sim), par.kernel, sv,
                                                    ws.correction(), 1e-3, 0.5)
    bound_thickness, bound_sweeps = SLAB_BOUND[jitter]
    assert ok and err <= 1e-3 and 0 < sweeps <= bound_sweeps
    e = s.rho / par.rho0 - 1.0
    assert e.max() <= 1e-3
    assert s.p.min() >= 0.0
    assert abs(s.x[:, 2].std() / z0.std() - 1.0) < bound_thickness
