"""Liquid at rest and in plane flow: the hydrostatic tank, Poiseuille flow and the dam break;
their summary metrics and validation rows."""

from __future__ import annotations

import math

import numpy as np

from ..state import LIQUID, ParticleState
from .rows import Check, _plot_xy, _run_case


def hydrostatic(cfg, s: ParticleState) -> dict:
    """Pressure against P = rho0 |g| (H - z) in a tank at rest (SPEC §4).

    H is the top of the liquid block (its initial free surface), z measured upwards against g."""
    b = cfg.body[0]
    g = np.asarray(cfg.physics.gravity, float)
    gmag = float(np.linalg.norm(g))
    up = -g / gmag
    liq = s.phase == LIQUID
    top = float(np.max(np.asarray(b.hi) @ up)) if hasattr(b, "hi") else float(s.x[liq] @ up).max()
    bottom = float(np.min(np.asarray(b.lo) @ up)) if hasattr(b, "lo") else float((s.x[liq] @ up).min())
    rho0 = cfg.fluid.density
    scale = rho0 * gmag * (top - bottom)
    z = s.x[liq] @ up
    ref = rho0 * gmag * (top - z)
    err = s.p[liq] - ref
    return {
        "pressure_rms_error": float(np.sqrt(np.mean(err ** 2)) / scale),
        "pressure_max_error": float(np.max(np.abs(err)) / scale),
        "pressure_scale_rho_g_H": scale,
        "pressure_gradient_ratio": float(-np.polyfit(z, s.p[liq], 1)[0] / (rho0 * gmag)),
        "liquid_height": top - bottom,
    }


def poiseuille_velocity(zeta: np.ndarray, t: float, L: float, F: float, nu: float, terms: int = 200) -> np.ndarray:
    """Start-up plane Poiseuille flow between plates at zeta = 0 and L driven by body force F
    (Morris, Fox & Zhu 1997, J. Comput. Phys. 136, eq. 21):

        u(zeta, t) = F/(2 nu) zeta (L - zeta)
                     - sum_n 4 F L^2 / (nu pi^3 (2n+1)^3) sin(pi zeta (2n+1) / L) exp(-(2n+1)^2 pi^2 nu t / L^2)
    """
    u = F / (2 * nu) * zeta * (L - zeta)
    for n in range(terms):
        k = 2 * n + 1
        u -= 4 * F * L ** 2 / (nu * math.pi ** 3 * k ** 3) * np.sin(math.pi * zeta * k / L) * math.exp(-k * k * math.pi ** 2 * nu * t / L ** 2)
    return u


def poiseuille(cfg, s: ParticleState, t: float) -> dict:
    """L2 error of the x-velocity profile against the series solution, plates bounding body[0] in z."""
    b = cfg.body[0]
    z0, z1 = b.lo[2], b.hi[2]
    F = cfg.physics.gravity[0]
    nu = cfg.fluid.viscosity / cfg.fluid.density
    liq = s.phase == LIQUID
    zeta = s.x[liq, 2] - z0
    u_ex = poiseuille_velocity(zeta, t, z1 - z0, F, nu)
    u = s.v[liq, 0]
    steady = F / (8 * nu) * (z1 - z0) ** 2
    return {
        "velocity_l2_error": float(np.sqrt(np.sum((u - u_ex) ** 2) / np.sum(u_ex ** 2))),
        "velocity_max": float(u.max()),
        "velocity_max_exact": float(u_ex.max()),
        "velocity_max_steady": float(steady),
        "transverse_velocity_max": float(np.abs(s.v[liq, 1:]).max()),
    }


def dam_break(cfg, s: ParticleState) -> dict:
    """Front position (largest x of the liquid, measured from the column's back wall) and height."""
    b = cfg.body[0]
    liq = s.phase == LIQUID
    x0 = b.lo[0]
    width = b.hi[0] - b.lo[0]
    front = float(s.x[liq, 0].max() - x0)
    return {
        "front_position": front,
        "front_position_over_width": front / width,
        "liquid_height_max": float(s.x[liq, 2].max() - b.lo[2]),
    }


def check_hydrostatic(quick, out):
    c = Check("hydrostatic tank at rest", "P = rho g (H - z)", "rms error < 2 % of rho g H; density error < 0.1 %")
    res = _run_case("hydrostatic", {} if quick else {"case.end_time": 0.4}, out / "hydrostatic")
    s = res.summary
    c.measured = (f"rms {100 * s['pressure_rms_error']:.2f} % of rho g H at t = {s['time']:.3g} s; density error "
                  f"{100 * s['density_error_max']:.3f} %; dP/dz / rho g = {s['pressure_gradient_ratio']:.4f}")
    c.error = s["pressure_rms_error"]
    c.passed = s["pressure_rms_error"] < 0.02 and s["density_error_max"] < 1e-3 and s["nonconverged_steps"] == 0
    c.plot = _plot_xy(out / "hydrostatic_pressure.png", res.state.x[res.state.phase == 0, 2],
                      res.state.p[res.state.phase == 0], lambda z: 1000 * 9.81 * (0.02 - z), "z [m]", "P [Pa]")
    return c


def check_poiseuille(quick, out):
    c = Check("Poiseuille flow (periodic)", "Morris et al. 1997 series solution", "L2 error < 2 %")
    res = _run_case("poiseuille", {} if quick else {"case.end_time": 1.0}, out / "poiseuille")
    s = res.summary
    c.measured = f"L2 error {100 * s['velocity_l2_error']:.3f} % at t = {s['time']:.3g} s"
    c.error = s["velocity_l2_error"]
    c.passed = s["velocity_l2_error"] < 0.02
    cfg = res.config
    b = cfg.body[0]
    L = b.hi[2] - b.lo[2]
    liq = res.state.phase == 0
    zeta = res.state.x[liq, 2] - b.lo[2]
    c.plot = _plot_xy(out / "poiseuille_profile.png", zeta, res.state.v[liq, 0],
                      lambda z: poiseuille_velocity(z, s["time"], L, cfg.physics.gravity[0],
                                                             cfg.fluid.viscosity / cfg.fluid.density),
                      "z [m]", "u [m/s]")
    return c
