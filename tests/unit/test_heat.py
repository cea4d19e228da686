"""Heat conduction (eq. 3) against brute force and an analytic Laplacian; energy conservation;
the enthalpy phase-change rule; the analytic references of the heat validation cases."""

import math

import numpy as np
import pytest

from shizuku import analysis
from shizuku.kernels import lattice_moments, sigma3d
from shizuku.physics import heat, phase_change
from shizuku.records import Fields, Kernel, Pairs, fields, pairs
from shizuku.run import Simulation
from shizuku.state import LIQUID, SOLID, WALL


def _periodic_sim(periodic_cube, **heat_cfg):
    cfg = periodic_cube.model_copy(deep=True)
    cfg.heat.enabled = True
    for k, v in heat_cfg.items():
        setattr(cfg.heat, k, v)
    sim = Simulation(cfg, None)
    sim.initialise()
    return sim


def _brute_rate(s, h, sigma_v, box, rho0, form, wall_fixed, T, rows):
    """dh/dt from the formula, pair by pair over all particles (minimum image), in plain Python."""
    n = s.n
    out = np.zeros(n)
    for a in rows:
        if s.phase[a] == WALL:
            continue
        ra = s.rho[a] if s.phase[a] == LIQUID else rho0
        for b in range(n):
            if b == a or (s.phase[b] == WALL and not wall_fixed[b]):
                continue
            d = s.x[a] - s.x[b]
            for k in range(3):
                if box[k] > 0:
                    d[k] -= box[k] * round(d[k] / box[k])
            r = float(np.linalg.norm(d))
            if r >= 2 * h:
                continue
            q = r / h
            dwdr = sigma_v * ((-3 * q + 2.25 * q * q) / h if q < 1 else -0.75 * (2 - q) ** 2 / h)
            f = dwdr / r
            rb = s.rho[b] if s.phase[b] == LIQUID else rho0
            if form == "paper":
                ca, cb = ra * s.cp[a], rb * s.cp[b]
                kab = 0.5 * (ca + cb) * (s.k[a] / ca + s.k[b] / cb)
            else:
                kab = 4 * s.k[a] * s.k[b] / (s.k[a] + s.k[b])
            out[a] += s.m[b] * kab * f * r * r / (ra * rb * (r * r + 0.01 * h * h)) * (T[a] - T[b])
    return out


@pytest.mark.parametrize("form", ["paper", "harmonic"])
def test_enthalpy_rate_matches_brute_force_and_conserves(periodic_cube, form):
    sim = _periodic_sim(periodic_cube, conduction=form)
    s, par = sim.state, sim.par
    rng = np.random.default_rng(3)
    s.x += rng.uniform(-0.2, 0.2, s.x.shape) * 1e-3          # disordered
    sim.rebuild()
    s = sim.state
    s.rho[:] = 1000.0 * rng.uniform(0.98, 1.02, s.n)
    s.T[:] = rng.uniform(0.0, 100.0, s.n)
    solid = rng.random(s.n) < 0.4                              # mixed materials
    s.phase[solid] = SOLID
    s.k[:] = np.where(solid, 2.2, 0.6)
    s.cp[:] = np.where(solid, 2050.0, 4182.0)
    sim.rebuild()
    s = sim.state
    out = np.zeros(s.n)
    wf = np.zeros(s.n, np.int8)
    heat.enthalpy_rate(fields(s), heat.Thermal(s.T, s.k, s.cp, wf), pairs(sim.nl), np.flatnonzero(s.phase != WALL),
                       par.kernel, par.rho0, form == "harmonic", out)
    sel = np.arange(0, s.n, 97)
    ref = _brute_rate(s, par.h, par.kernel.sigma_v, par.box, par.rho0, form, wf, s.T, sel)
    assert np.allclose(out[sel], ref[sel], rtol=1e-10, atol=1e-12 * np.abs(ref).max())
    total = np.sum(s.m * out)
    assert abs(total) < 1e-12 * np.sum(s.m * np.abs(out))


def test_laplacian_of_quadratic_on_full_lattice(periodic_cube):
    """dT/dt = alpha * 2 for T = x^2 (uniform material): the sigma_v normalisation makes the
    discrete Laplacian exact on the full lattice (checked away from the periodic seam)."""
    sim = _periodic_sim(periodic_cube)
    s, par = sim.state, sim.par
    x0 = 0.006
    s.T[:] = (s.x[:, 0] - x0) ** 2 * 1e6        # degC, curvature 2e6 K/m^2
    out = np.zeros(s.n)
    heat.enthalpy_rate(fields(s), heat.Thermal(s.T, s.k, s.cp, np.zeros(s.n, np.int8)), pairs(sim.nl),
                       np.flatnonzero(s.phase != WALL), par.kernel, par.rho0, False, out)
    alpha = sim.cfg.fluid.conductivity / (1000.0 * sim.cfg.fluid.specific_heat)
    inner = np.abs(s.x[:, 0] - x0) < 0.003
    dTdt = out[inner] / s.cp[inner]
    assert np.allclose(dTdt, alpha * 2e6, rtol=2e-3)


def test_ghost_temperature_mirrors_about_wall():
    """Wall particles at T_s with material at T_f around them get 2 T_s - T_f."""
    from shizuku.neighbors import brute_force

    dx = 1e-3
    h = 1.2 * dx
    x = np.array([[0.0, 0, 0], [dx, 0, 0], [-dx, 0, 0]])
    phase = np.array([WALL, LIQUID, WALL], np.int8)
    T = np.array([10.0, 80.0, 10.0])
    sets = brute_force(x, 2.3 * h, np.zeros(3))
    start = np.cumsum([0] + [len(q) for q in sets]).astype(np.int64)
    nbr = np.array([b for q in sets for b in sorted(q)], np.int32)
    out = np.zeros(3)
    sigma = sigma3d(h) / lattice_moments(1.2)[0]
    F = Fields(x, np.zeros((3, 3)), np.ones(3), np.ones(3), np.zeros(3), np.zeros(3), phase)
    heat.ghost_temperature(F, T, np.array([1, 0, 0], np.int8), Pairs(start, nbr), Kernel(h, sigma, sigma, sigma, np.zeros(3)),
                           out)
    assert out[0] == pytest.approx(2 * 10.0 - 80.0)
    assert out[1] == 80.0
    assert out[2] == 10.0    # adiabatic: untouched


def test_enthalpy_method_temperature_and_transitions():
    tm, L, cs, cl = 71.0, 2.03e5, 1763.0, 2300.0
    T = phase_change.temperature_from_enthalpy
    assert T(-cs * 10, tm, L, cs, cl) == pytest.approx(61.0)
    assert T(0.5 * L, tm, L, cs, cl) == tm
    assert T(L + cl * 9, tm, L, cs, cl) == pytest.approx(80.0)
    h = phase_change.enthalpy_from_temperature([80.0, 61.0], [LIQUID, SOLID], tm, L, cs, cl)
    assert h == pytest.approx([L + 9 * cl, -10 * cs])
    # liquid at T_m keeps its phase until the latent heat is gone; solid likewise until absorbed
    enth = np.array([0.5 * L, -1.0, 0.5 * L, L + 1.0, L + 1.0])
    ph = np.array([LIQUID, LIQUID, SOLID, SOLID, SOLID], np.int8)
    v = np.ones((5, 3))
    k = np.full(5, 0.2)
    cp = np.array([cl, cl, cs, cs, cs])
    Tn = np.zeros(5)
    ph_off = ph.copy()
    phase_change.update(enth, Tn, ph, v, k, cp, phase_change.Material(tm, L, 0.3, cs, 0.17, cl, True))
    assert list(ph) == [LIQUID, SOLID, SOLID, LIQUID, LIQUID]
    assert np.all(v[1] == 0) and np.all(v[3] == 0) and np.all(v[0] == 1)
    assert k[1] == 0.3 and cp[1] == cs and k[3] == 0.17 and cp[3] == cl
    assert Tn[0] == tm and Tn[2] == tm
    phase_change.update(enth, Tn, ph_off, np.ones((5, 3)), k, cp, phase_change.Material(tm, L, 0.3, cs, 0.17, cl, False))
    assert list(ph_off) == [LIQUID, SOLID, SOLID, SOLID, SOLID]   # no melting when switched off


def test_neumann_root_limits():
    # one-phase limit (no superheat): lambda exp(lambda^2) erf(lambda) = St / sqrt(pi)
    lam = analysis.neumann_lambda(0.5, 0.0, 1.0)
    assert lam * math.exp(lam ** 2) * math.erf(lam) * math.sqrt(math.pi) == pytest.approx(0.5, rel=1e-10)
    # superheated liquid slows the front
    assert analysis.neumann_lambda(0.5, 0.3, 1.0) < lam


def test_slab_solution():
    T = analysis.slab_temperature([0.0, 1.0, 1e3], 1.0, 10.0, 80.0, 0.25)
    assert T[0] == 10.0 and T[1] == pytest.approx(10 + 70 * math.erf(1.0)) and T[2] == pytest.approx(80.0)


def test_film_front_metrics():
    """Front position along the slope, width of the front band and stream count on a synthetic film."""
    import shizuku
    from shizuku.state import ParticleState

    cfg = shizuku.load_case("film-solidification")
    dx = cfg.numerics.dx
    a = math.radians(19.5)
    down = np.array([math.cos(a), 0.0, -math.sin(a)])
    pts = []
    for s_along in np.arange(0.0, 0.020, dx):          # two streams 6 mm apart, 3 particles wide
        for y0 in (-3e-3, 3e-3):
            for j in range(3):
                pts.append(s_along * down + np.array([0.0, y0 + j * dx, 0.0]))
    pts.append(0.05 * down)                            # a lone splashed particle far ahead: ignored
    x = np.array(pts)
    st = ParticleState.block(x, {"phase": LIQUID, "m": 1.0, "rho": 847.0, "mu": 0.01, "T": 80.0})
    m = analysis.film_monitor(cfg, st)
    assert abs(m["front_position"] - (0.020 - dx)) <= dx   # the front is resolved to a particle spacing
    assert m["front_width"] == pytest.approx(6e-3 + 3 * dx, abs=1e-9)
    assert m["front_streams"] == 2
