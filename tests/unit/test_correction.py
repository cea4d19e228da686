"""The position correction's relaxation safeguard (pressure_correction.correction_loop)."""

import numpy as np
import pytest
from conftest import step_sets

from shizuku.config import CaseError, load_case
from shizuku.physics import pressure_correction as pc
from shizuku.physics.walls import liquid_beside_walls, liquid_weight, near_walls
from shizuku.records import Fields, Sets, fields, pairs
from shizuku.run import Simulation
from shizuku.state import LIQUID, SOLID


def _correct(sim, omega, acceleration="none", spectral_radius=0.8, trim_margin=pc.TRIM_MARGIN):
    """One position correction from P = 0 (dt = 1 ms, tolerance 1e-3, at most 300 sweeps):
    (sweeps, max density error, converged, the relaxation reached)."""
    s, par, ws = sim.state, sim.par, sim.ws
    radius = spectral_radius if pc.ACCELERATIONS[acceleration] else 0.0
    sv = par.solver._replace(tol=1e-3, max_iter=300, warm_start=False, radius=radius, trim_margin=trim_margin)
    ws.p_floor[:] = 0.0
    return pc.correct_positions(fields(s), pairs(sim.nl), step_sets(sim), par.kernel, sv, ws.correction(), 1e-3,
                                omega)[:4]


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


def test_chebyshev_weights_follow_the_chebyshev_polynomials():
    """om_{k+1} = 2 T_k(1/r) / (r T_{k+1}(1/r)) (Golub & Varga 1961), the closed form of the
    recurrence chebyshev_weight implements; om -> 2 / (1 + sqrt(1 - r^2))."""
    from numpy.polynomial import chebyshev as C
    for r in (0.5, 0.8, 0.95):
        mu = 1.0 / r
        om = 1.0
        for k in range(1, 80):
            om = pc.chebyshev_weight(k, r, om)
            t_k, t_k1 = C.chebval(mu, [0] * k + [1]), C.chebval(mu, [0] * (k + 1) + [1])
            assert abs(om - 2.0 * t_k / (r * t_k1)) < 1e-12
        assert abs(om - 2.0 / (1.0 + np.sqrt(1.0 - r * r))) < 1e-9
    assert pc.chebyshev_weight(0, 0.8, 1.7) == 1.0 and pc.chebyshev_weight(5, 0.0, 1.7) == 1.0


def test_chebyshev_increments_against_the_formula():
    """dp <- om dp + (om - 1) prev, P + dp >= floor kept; inactive particles (not compressed, P at
    or below the floor) keep their plain increment; om = 1 leaves dp as it is; prev <- dp."""
    rng = np.random.default_rng(1)
    n = 60
    dp, prev, p = rng.normal(size=n), rng.normal(size=n), rng.normal(size=n)
    floor = np.where(rng.random(n) < 0.5, 0.0, -0.3)
    rho = 1000.0 + rng.normal(size=n)
    idx = np.arange(0, n, 2)
    inactive = (rho <= 1000.0) & (p <= floor)
    assert inactive[idx].any() and (~inactive[idx]).any()
    want_dp, want_prev = dp.copy(), prev.copy()
    d = np.maximum(1.6 * dp + 0.6 * prev, floor - p)
    d = np.where(inactive, dp, d)
    want_dp[idx] = d[idx]
    want_prev[idx] = d[idx]
    dp0, dp1, prev1 = dp.copy(), dp.copy(), prev.copy()
    F = Fields(np.zeros((n, 3)), np.zeros((n, 3)), np.ones(n), rho, p, np.zeros(n), np.zeros(n, np.int8))

    def work(dp, prev):
        z = np.zeros(n)
        return pc.Scratch(dp, z, np.zeros((n, 3)), z, z, prev, floor, z)

    pc.chebyshev_increments(F, idx, work(dp, prev), 1000.0, 1.6)
    assert np.allclose(dp, want_dp, rtol=1e-14, atol=1e-14) and np.allclose(prev, want_prev, rtol=1e-14, atol=1e-14)
    active = idx[~inactive[idx]]
    assert np.all(p[active] + dp[active] >= floor[active] - 1e-15)
    pc.chebyshev_increments(F, idx, work(dp1, prev1), 1000.0, 1.0)
    assert np.array_equal(dp1, dp0) and np.array_equal(prev1[idx], dp0[idx])


def test_chebyshev_acceleration_reaches_the_tolerance_in_fewer_sweeps(periodic_cube):
    """The accelerated sweeps converge to the same tolerance from P = 0 on a jittered lattice in
    fewer sweeps (measured: 73 plain, 42 at radius 0.8, 29 at 0.9, omega 0.45), with omega
    untouched and the density uniform at the end: no particle compressed beyond the tolerance,
    none that carries pressure expanded beyond it."""
    plain = _correct(_jittered(periodic_cube, 0.02), 0.45)
    runs = {}
    for r in (0.8, 0.9):
        sim = _jittered(periodic_cube, 0.02)
        res = _correct(sim, 0.45, acceleration="chebyshev", spectral_radius=r)
        e = sim.state.rho / sim.par.rho0 - 1.0
        runs[r] = res
        assert res[2] and res[1] <= 1e-3 and res[3] == 0.45
        assert e.max() <= 1e-3 and np.abs(e[sim.state.p > 0.0]).max() <= 1e-3
    assert plain[2]
    assert runs[0.8][0] <= 0.7 * plain[0]
    assert runs[0.9][0] < runs[0.8][0]


def test_rows_beside_walls_are_marked_and_the_others_skip_the_split_to_round_off():
    """walls.liquid_beside_walls marks exactly the liquid particles with a wall neighbour in their
    lists (against a brute-force scan); the pass that forms the Jacobi diagonal then gives the
    same density and diagonal as with every row taking the liquid/wall split."""
    from shizuku import load_case

    # benchmarks/compare.py's dam break at a coarser spacing: a 1 m column in the corner of a 4 x 1.5 x 3 m box
    sim = Simulation(load_case("dam-break", overrides={"numerics.dx": 0.1, "body.0.hi": [1.0, 1.0, 1.0],
                                                       "wall.0.hi": [4.0, 1.5, 3.0]}), None)
    sim.initialise()
    s, par, nl, ws = sim.state, sim.par, sim.nl, sim.ws
    liquid = np.flatnonzero(s.phase == LIQUID)
    flag = np.ones(s.n, np.bool_)
    liquid_beside_walls(s.phase, nl.start, nl.nbr, near_walls(s.phase, nl.start, nl.nbr), flag)
    brute = np.zeros(s.n, np.bool_)
    for a in liquid:
        brute[a] = bool(np.any(s.phase[nl.nbr[nl.start[a]:nl.start[a + 1]]] != LIQUID))
    assert np.array_equal(flag, brute)
    assert 0 < flag.sum() < liquid.size      # both kinds of row are exercised
    # the same from the rows the build found with a wall, and with solids (which may appear
    # between builds) marked from their own rows: a slab of the column turned solid
    quick = np.ones(s.n, np.bool_)
    liquid_beside_walls(s.phase, nl.start, nl.nbr, near_walls(s.phase, nl.start, nl.nbr), quick, nl.wall_rows)
    assert np.array_equal(quick, brute)
    phase = s.phase.copy()
    phase[(phase == LIQUID) & (np.abs(s.x[:, 0] - 0.5) < 0.1)] = SOLID
    brute_s = np.zeros(s.n, np.bool_)
    for a in np.flatnonzero(phase == LIQUID):
        brute_s[a] = bool(np.any(phase[nl.nbr[nl.start[a]:nl.start[a + 1]]] != LIQUID))
    liquid_beside_walls(phase, nl.start, nl.nbr, near_walls(phase, nl.start, nl.nbr), quick, nl.wall_rows)
    assert np.array_equal(quick, brute_s) and brute_s.sum() > brute.sum()
    lw = np.empty(s.n)
    liquid_weight(s.phase, lw)
    out = {}
    for name, marks in (("marked", flag), ("all split", np.ones(s.n, np.bool_))):
        rho, diag = np.zeros(s.n), np.zeros(s.n)
        F = fields(s)._replace(rho=rho, p=s.p.copy())
        S = Sets(liquid, near_walls(s.phase, nl.start, nl.nbr), lw, marks)
        scratch = ws.correction()._replace(diag=diag)
        pc.density_and_increment(F, pairs(nl), S, par.kernel, par.solver, scratch, 1e-6, 0.5, True)
        out[name] = rho[liquid], diag[liquid]
    np.testing.assert_allclose(out["marked"][0], out["all split"][0], rtol=1e-13)
    np.testing.assert_allclose(out["marked"][1], out["all split"][1], rtol=1e-12)
    assert np.all(out["marked"][1] > 0.0)


def test_restart_near_surface_clears_exactly_the_band():
    """The 'interior' warm-start region: P = 0 for the listed liquid within `depth` supports of the
    surface (band <= depth), every other value untouched (walls, deeper liquid, unlisted rows)."""
    rng = np.random.default_rng(7)
    n = 400
    band = rng.integers(0, 4, n).astype(np.int8)     # 0 surface, 1-2 below it, 3 deeper (FAR-like)
    idx = np.sort(rng.choice(n, 300, replace=False))  # the liquid
    p0 = rng.uniform(-1.0, 5.0, n)
    p = p0.copy()
    pc.restart_near_surface(p, idx, band, pc.restart_depth("interior"))
    listed = np.zeros(n, bool)
    listed[idx] = True
    cleared = listed & (band <= 1)
    assert cleared.sum() > 50 and (listed & (band > 1)).sum() > 50
    assert np.all(p[cleared] == 0.0)
    assert np.array_equal(p[~cleared], p0[~cleared])
    assert pc.restart_depth("all") is None
    with pytest.raises(ValueError, match="unknown warm-start region"):
        pc.restart_depth("surface")


def test_warm_start_region_needs_a_warm_start_and_the_surface_detection():
    """'interior' without solver.warm_start, or where no free-surface detection runs (no surface
    tension, no shifting), is a configuration error naming the keys; an unknown name is refused."""
    with pytest.raises(CaseError, match="needs solver.warm_start = true"):
        load_case("static-droplet", ["solver.warm_start=false", "solver.warm_start_region=interior"])
    with pytest.raises(CaseError, match="needs the free-surface detection"):
        load_case("static-droplet", ["surface_tension.coefficient=0.0", "shifting.method=none",
                                     "solver.warm_start_region=interior"])
    with pytest.raises(CaseError, match="warm_start_region"):
        load_case("static-droplet", ["solver.warm_start_region=surface"])
    assert load_case("static-droplet", ["solver.warm_start_region=interior"]).solver.warm_start_region == "interior"


def test_interior_warm_start_keeps_the_deep_pressure_and_clears_the_band():
    """A step of a resting drop with the 'interior' region, from a state that carries a pressure:
    the step clears P on the band (surface particles and the liquid within 2h of them) before its
    predictor, and leaves the deeper liquid's carried P as it was."""
    cfg = load_case("static-droplet", ["numerics.dx=1.5e-4", "solver.warm_start_region=interior",
                                       "case.end_time=0.01"])
    sim = Simulation(cfg, None)
    sim.initialise()
    sim.next_output = 1e9      # (no output: do_step would end its step at the next output time)
    for _ in range(3):
        sim.do_step(1e9)
    seen = {}
    orig = pc.restart_near_surface

    def spy(p, idx, band, depth):
        seen["band"] = band.copy()
        seen["idx"] = idx.copy()
        seen["before"] = p.copy()
        orig(p, idx, band, depth)
        seen["after"] = p.copy()

    pc.restart_near_surface = spy
    try:
        sim.do_step(1e9)
    finally:
        pc.restart_near_surface = orig
    band, before, after = seen["band"], seen["before"], seen["after"]
    liquid = np.zeros(band.shape[0], bool)
    liquid[seen["idx"]] = True
    near = liquid & (band <= 1)
    deep = liquid & (band > 1)
    assert near.sum() > 0 and deep.sum() > 0
    assert np.all(after[near] == 0.0)
    assert np.array_equal(after[deep], before[deep])
    assert np.abs(before[near]).max() > 0.0      # the band did carry a pressure, which was cleared


def test_shift_vectors_against_brute_force_with_equal_and_unequal_masses():
    """pressure_correction.shift_vectors (eq. 2's pressure-gradient shift) against the pair sum
    -dt^2 sum_b m_b (c_a + c_b) grad_a W_ab over every pair within the support, formed in numpy:
    with every mass equal (the loop without the m_b gather, uniform_value) and with one mass
    changed (the loop that gathers m_b)."""
    from shizuku import load_case
    from shizuku.kernels import dw_over_r

    sim = Simulation(load_case("dam-break", overrides={"numerics.dx": 0.1, "body.0.hi": [1.0, 1.0, 1.0],
                                                       "wall.0.hi": [4.0, 1.5, 3.0]}), None)
    sim.initialise()
    s, par, nl = sim.state, sim.par, sim.nl
    liquid = np.flatnonzero(s.phase == LIQUID)
    rng = np.random.default_rng(7)
    x = s.x + rng.normal(0.0, 0.05 * sim.cfg.numerics.dx, s.x.shape) * (s.phase == LIQUID)[:, None]
    coef = rng.normal(0.0, 1.0, s.n)
    dt2 = 1e-6
    a_s = liquid[::7]
    for masses in ("equal", "unequal"):
        m = s.m.copy()
        if masses == "unequal":
            m[liquid[::3]] *= 1.5
        assert (pc.uniform_value(m) > 0.0) == (masses == "equal")
        out = np.zeros((s.n, 3))
        F = fields(s)._replace(x=x, m=m)
        pc.shift_vectors(F, pairs(nl), par.kernel, liquid, dt2, coef, out)
        for a in a_s:
            d = x[a] - x                       # every particle, no lists
            r = np.sqrt(np.einsum("ij,ij->i", d, d))
            near = (r < 2.0 * par.h) & (np.arange(s.n) != a)
            f = np.array([dw_over_r(ri, par.h, par.kernel.sigma_g) for ri in r[near]])
            ref = -dt2 * ((m[near] * (coef[a] + coef[near]) * f)[:, None] * d[near]).sum(axis=0)
            np.testing.assert_allclose(out[a], ref, rtol=1e-10, atol=1e-12 * np.abs(ref).max())
