"""The position correction's relaxation safeguard (pressure_correction.correction_loop)."""

import numpy as np

from shizuku.physics import pressure_correction as pc
from shizuku.physics.walls import near_walls
from shizuku.run import Simulation
from shizuku.state import LIQUID


def _correct(sim, omega, **extra):
    s, par, ws = sim.state, sim.par, sim.ws
    return pc.correct_positions(
        par.method, x=s.x, m=s.m, phase=s.phase, liquid_w=(s.phase == LIQUID).astype(float), start=sim.nl.start,
        nbr=sim.nl.nbr,
        idx=np.flatnonzero(s.phase == LIQUID), widx=near_walls(s.phase, sim.nl.start, sim.nl.nbr), h=par.h, sigma=par.sigma,
        sigma_g=par.sigma_g, box=par.box, rho0=par.rho0, g=par.gravity, rho=s.rho, p=s.p, dt=1e-3, omega=omega,
        d_uniform=par.d_uniform, tol=1e-3, max_iter=300, warm_start=False, dp=ws.dp, err=ws.err, work=ws.vec,
        p_floor=ws.p_floor, coef=ws.coef, diag=ws.diag, **extra)


def _jittered(cfg, amplitude):
    sim = Simulation(cfg, None)
    sim.initialise()
    L = np.asarray(cfg.domain.hi)
    rng = np.random.default_rng(3)
    sim.state.x[:] = np.mod(sim.state.x + rng.normal(0.0, amplitude * cfg.numerics.dx, sim.state.x.shape), L)
    sim.rebuild()
    return sim


def test_relaxation_above_the_stability_limit_is_lowered(periodic_cube):
    """omega = 1 is above the relaxed-Jacobi limit on a jittered lattice: the loop must lower it
    and still converge; omega = 0.5 converges as configured, untouched."""
    sweeps_hi, err_hi, ok_hi, w_hi = _correct(_jittered(periodic_cube, 0.02), 1.0)
    sweeps_lo, err_lo, ok_lo, w_lo = _correct(_jittered(periodic_cube, 0.02), 0.5)
    assert ok_lo and w_lo == 0.5
    assert ok_hi and err_hi <= 1e-3
    assert w_hi < 0.5
    assert sweeps_hi < 2 * sweeps_lo


def test_sweeps_over_cut_lists_equal_sweeps_over_the_full_lists(periodic_cube):
    """The sweeps after the first run over lists cut to (2 + margin) h, cut again as the particles
    move: the same sweeps and, to round-off, the same positions and pressures as over the full
    lists; a margin so small that the lists are cut again nearly every sweep changes nothing."""
    runs = {}
    for margin in (0.0, pc.TRIM_MARGIN, 1e-4):
        sim = _jittered(periodic_cube, 0.05)
        runs[margin] = (_correct(sim, 0.5, trim_margin=margin), sim.state.x.copy(), sim.state.p.copy())
    (ref, x0, p0) = runs[0.0]
    assert ref[0] > 2 and ref[2]
    for margin in (pc.TRIM_MARGIN, 1e-4):
        res, x, p = runs[margin]
        assert res[0] == ref[0] and res[2]
        assert np.abs(x - x0).max() < 1e-12 * periodic_cube.numerics.dx
        assert np.abs(p - p0).max() < 1e-9 * np.abs(p0).max()
