"""Contact angle: the spherical-cap fit against exact caps, the Young force, and the fitted normal."""

import math

import numpy as np
import pytest

from shizuku import analysis, geometry
from shizuku.physics import wetting
from shizuku.records import fields, pairs

DX = 1.0e-4


def cap(theta_deg: float, volume: float, conformed: bool, jitter: float = 0.0, seed: int = 0):
    """Lattice points of the spherical cap of the given contact angle and volume on z = 0."""
    t = math.radians(theta_deg)
    R = (3 * volume / (math.pi * (2 - 3 * math.cos(t) + math.cos(t) ** 3))) ** (1 / 3)
    zc = -R * math.cos(t)
    p = geometry.lattice_sphere([0, 0, zc], R, DX)
    p = p[p[:, 2] > 0]
    if conformed:
        p = geometry.conform_sphere(p, [0, 0, zc], R, DX)
    if jitter:
        p = p + np.random.default_rng(seed).normal(0.0, jitter * DX, p.shape)
    return p, R


@pytest.mark.parametrize("theta", [45.0, 60.0, 90.0, 120.0])
@pytest.mark.parametrize("conformed,jitter,tol_deg,tol_r", [
    (True, 0.0, 3.0, 0.05),    # smooth surface, as the particles settle
    (True, 0.1, 3.0, 0.05),    # and disordered by 0.1 dx
    (False, 0.0, 5.0, 0.10),   # the raw staircase of the lattice: a rougher surface to fit
])
def test_spherical_cap_fit_recovers_the_angle(theta, conformed, jitter, tol_deg, tol_r):
    p, R = cap(theta, 2.0 / 3.0 * math.pi * 1e-9, conformed, jitter)
    r = analysis.spherical_cap(p, 0.0, DX)
    assert abs(r["contact_angle"] - theta) < tol_deg, r
    assert abs(r["cap_radius"] / R - 1) < tol_r, r


def test_young_force_vanishes_at_the_static_angle_and_restores_it():
    ce = math.cos(math.radians(60.0))
    assert wetting.young_force(0.07, ce, ce) == 0.0
    # too large an angle (drop not spread enough): cos smaller, the force pulls the line outwards
    assert wetting.young_force(0.07, ce, math.cos(math.radians(80.0))) > 0.0
    assert wetting.young_force(0.07, ce, math.cos(math.radians(40.0))) < 0.0


def test_unknown_wetting_mode_is_refused():
    with pytest.raises(ValueError, match="unknown wetting mode"):
        wetting.make("sticky", 60.0, DX)
    assert wetting.make("perfect", 60.0, DX) is None


def contact_line_on_cap(theta_cap: float, theta_e: float):
    """Contact-line force on a conformed spherical cap of angle theta_cap (volume of a 1 mm
    hemisphere) on a plane wall, with static angle theta_e: (line mask, present angles [deg],
    radial and vertical acceleration on the line particles)."""
    from shizuku.config import config_from_tree
    from shizuku.physics import surface
    from shizuku.run import Simulation

    t = math.radians(theta_cap)
    V = 2.0 / 3.0 * math.pi * 1e-9
    R = (3 * V / (math.pi * (2 - 3 * math.cos(t) + math.cos(t) ** 3))) ** (1 / 3)
    cfg = config_from_tree({
        "case": {"name": "contact-line", "end_time": 0.01, "output_interval": 0.01},
        "physics": {"gravity": [0, 0, 0]}, "numerics": {"dx": DX},
        "surface_tension": {"coefficient": 0.07, "wetting": "contact-angle", "contact_angle_deg": theta_e},
        "wall": [{"shape": "plane", "origin": [-3e-3, 0, 0], "length": 6e-3, "width": 6e-3}],
        "body": [{"shape": "sphere", "center": [0, 0, -R * math.cos(t)], "radius": R, "z_min": 0.0}]}, "test")
    sim = Simulation(cfg, None)
    sim.initialise()
    s, ws, par = sim.state, sim.ws, sim.par
    surface.detect(fields(s), pairs(sim.nl), None, par.kernel, par.rho0, ws.surface_fields())
    sim.tension.curvatures(s, ws, par)
    acc = np.zeros((s.n, 3))
    is_surf = (ws.surface != 0) & (s.phase == 0)
    cl = sim.tension.wetting
    cl.add(s, sim.nl, par, is_surf, sim.tension.normal_fit, sim.tension.fit_ok, ws.lam, 0.07, acc)
    on = cl.on_line > 0
    # a second call with no surface and no truncated support finds no line: the marks are reset
    again = wetting.make("contact-angle", theta_e, DX)
    again.add(s, sim.nl, par, is_surf, sim.tension.normal_fit, sim.tension.fit_ok, ws.lam, 0.07, np.zeros_like(acc))
    again.add(s, sim.nl, par, np.zeros_like(is_surf), sim.tension.normal_fit, sim.tension.fit_ok,
              np.ones_like(ws.lam), 0.07, np.zeros_like(acc))
    assert not again.on_line.any() and not again.cos_d.any()
    radial = s.x[on, :2] / np.linalg.norm(s.x[on, :2], axis=1)[:, None]
    return on, np.degrees(np.arccos(cl.cos_d[on])), (acc[on, :2] * radial).sum(axis=1), acc[on, 2]


@pytest.mark.parametrize("theta_e,outwards", [(60.0, True), (120.0, False)])
def test_contact_line_force_on_a_hemisphere(theta_e, outwards):
    on, angle, a_r, a_z = contact_line_on_cap(90.0, theta_e)
    # the whole rim is found: about 2 pi R / dx particles
    assert 0.8 * 2 * math.pi * 10 < on.sum() < 1.5 * 2 * math.pi * 10
    assert abs(angle.mean() - 90.0) < 5.0
    # in the wall plane, radially out (theta_e < 90: spread) or in (theta_e > 90: pull back), on every particle
    assert np.all(a_r > 0) if outwards else np.all(a_r < 0)
    assert np.abs(a_z).max() < 0.05 * np.abs(a_r).mean()


@pytest.mark.parametrize("theta_e,outwards", [(115.0, True), (155.0, False)])
def test_contact_line_under_an_overhang(theta_e, outwards):
    """On a 135 deg cap the first layer at the line is not found as surface (the wall and the
    overhang fill the umbrella cone); it is on the line with its surface neighbours' normals."""
    on, angle, a_r, a_z = contact_line_on_cap(135.0, theta_e)
    t = math.radians(135.0)
    R = (3 * (2.0 / 3.0 * math.pi * 1e-9) / (math.pi * (2 - 3 * math.cos(t) + math.cos(t) ** 3))) ** (1 / 3)
    ring = 2 * math.pi * R * math.sin(t) / DX   # particles on the line, one per dx
    assert 0.8 * ring < on.sum() < 1.6 * ring
    # the borrowed normals are those 1-2 dx up the cap, turned towards the horizontal
    assert 120.0 < angle.mean() < 135.0
    assert np.all(a_r > 0) if outwards else np.all(a_r < 0)
    assert np.abs(a_z).max() < 0.05 * np.abs(a_r).mean()


def test_fluid_interface_gradient_beside_a_wall():
    """The surface force's colour gradient in contact-angle mode: the detection's own (walls
    counted) away from walls; beside a wall the liquid's own gradient less its part along the wall
    normal: 0 under a flat layer of liquid, and pair by pair the formula."""
    from shizuku.config import config_from_tree
    from shizuku.kernels import dw_dr_shape, w
    from shizuku.physics import surface
    from shizuku.run import Simulation
    from shizuku.state import LIQUID

    cfg = config_from_tree({
        "case": {"name": "layer", "end_time": 0.01, "output_interval": 0.01},
        "physics": {"gravity": [0, 0, 0]}, "numerics": {"dx": DX},
        "surface_tension": {"coefficient": 0.07, "wetting": "contact-angle", "contact_angle_deg": 60.0},
        "wall": [{"shape": "plane", "origin": [-1e-3, 0, 0], "length": 2e-3, "width": 2e-3}],
        "body": [{"shape": "box", "lo": [-0.8e-3, -0.8e-3, 0.0], "hi": [0.8e-3, 0.8e-3, 0.8e-3]}]}, "test")
    sim = Simulation(cfg, None)
    sim.initialise()
    s, ws, par = sim.state, sim.ws, sim.par
    surface.detect(fields(s), pairs(sim.nl), None, par.kernel, par.rho0, ws.surface_fields())
    liq = np.flatnonzero(s.phase == LIQUID)
    g = sim.tension.wetting.surface_gradient(s, sim.nl, liq, par, ws.grad_c)
    h = par.h
    wall = s.x[s.phase != LIQUID]
    near = np.array([np.min(np.linalg.norm(wall - s.x[a], axis=1)) < 2 * h for a in liq])
    assert near.any() and (~near).any()
    assert np.array_equal(g[liq[~near]], ws.grad_c[liq[~near]])
    # under the layer's middle, beyond the reach of its sides (whose density is lower): nothing left
    x = s.x[liq]
    middle = near & (np.abs(x[:, 0]) < 0.8e-3 - 4 * h) & (np.abs(x[:, 1]) < 0.8e-3 - 4 * h)
    scale = np.abs(ws.grad_c[liq]).max()
    assert middle.sum() > 20 and np.abs(g[liq[middle]]).max() < 1e-9 * scale
    # pair by pair, at the layer's edge (the gradient has a part along the wall there)
    edge = liq[near & ~middle][:5]
    K = par.kernel
    for a in edge:
        d = s.x[a] - s.x
        r = np.linalg.norm(d, axis=1)
        inside = (r < 2 * h) & (r > 0)
        lq = inside & (s.phase == LIQUID)
        wl = inside & (s.phase != LIQUID)
        q = r[lq] / h
        dwdr = dw_dr_shape(q, h) * K.sigma_g
        grad = ((s.m[lq] / s.rho[lq] * dwdr / r[lq])[:, None] * d[lq]).sum(axis=0)
        wt = np.array([w(ri, h, K.sigma) for ri in r[wl]])
        nw = (wt[:, None] * d[wl]).sum(axis=0)
        nw /= np.linalg.norm(nw)
        expect = grad - (grad @ nw) * nw
        assert np.allclose(g[a], expect, rtol=1e-9, atol=1e-9 * scale), (g[a], expect)
