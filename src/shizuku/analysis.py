"""Case metrics for summary.json, chosen by ``case.analysis`` from a registry of named functions.

Each function gets the configuration and the final particle state and returns a flat dict of
JSON-serialisable numbers; the run loop adds the metrics common to every case.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numba import njit

from .kernels import lattice_sum, sigma3d, w
from .neighbors import connected_components
from .physics import wetting
from .physics.phase_change import solid_fraction_by_enthalpy
from .registry import Registry
from .state import LIQUID, SOLID, WALL, ParticleState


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


def ellipsoid_axes(x: np.ndarray, dx: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Semi-axes (descending), axis directions (columns) and centre of the uniform ellipsoid with
    the same second moments as the particles: a_i = sqrt(5 (lambda_i + dx^2/12)), lambda_i the
    eigenvalues of the covariance of the particle centres (dx^2/12: each particle's own cell)."""
    c = x.mean(axis=0)
    cov = np.cov((x - c).T, bias=True)
    lam, vec = np.linalg.eigh(cov)
    order = np.argsort(lam)[::-1]
    return np.sqrt(5.0 * (lam[order] + dx * dx / 12.0)), vec[:, order], c


def drop_monitor(cfg, s: ParticleState, drop: np.ndarray | None = None) -> dict:
    """Shape of the liquid as one drop, for diagnostics.csv: semi-axes axis_a >= axis_b >= axis_c
    [m] of the moment ellipsoid, aspect_ratio = a / c, the semi-axis along x (the collision axis)
    and across it, spread_diameter (largest diameter across x [m]) and the interior pressure.

    "The drop" is the largest cluster of liquid particles joined within the kernel support 2h
    (neighbors.connected_components); particles not in it (spray shed by the collision) are
    counted in ``detached`` and left out of every shape measure (``drop``: that mask, if known)."""
    liq = main_drop(cfg, s) if drop is None else drop
    x = s.x[liq]
    dx = cfg.numerics.dx
    ax, vec, c = ellipsoid_axes(x, dx)
    d = x - c
    var = (d ** 2).mean(axis=0)
    r_eq = float(np.prod(ax) ** (1.0 / 3.0))
    inner = np.einsum("ij,ij->i", d, d) < (0.5 * r_eq) ** 2
    radial = np.sqrt(d[:, 1] ** 2 + d[:, 2] ** 2)
    return {
        "axis_a": float(ax[0]), "axis_b": float(ax[1]), "axis_c": float(ax[2]),
        "aspect_ratio": float(ax[0] / ax[2]),
        "axis_x": float(np.sqrt(5.0 * (var[0] + dx * dx / 12.0))),
        "axis_yz": float(np.sqrt(5.0 * (0.5 * (var[1] + var[2]) + dx * dx / 12.0))),
        "spread_diameter": float(2.0 * radial.max() + dx),
        "equivalent_radius": r_eq,
        "pressure_inside": float(s.p[liq][inner].mean()) if inner.any() else 0.0,
        "velocity_max_liquid": float(np.sqrt((s.v[liq] ** 2).sum(axis=1).max())),
        "detached": int((s.phase == LIQUID).sum() - liq.sum()),
    }


def main_drop(cfg, s: ParticleState) -> np.ndarray:
    """Mask of the liquid particles in the largest cluster joined within the kernel support 2h."""
    liq = np.flatnonzero(s.phase == LIQUID)
    label = connected_components(s.x[liq], 2.0 * cfg.numerics.h_over_dx * cfg.numerics.dx)
    mask = np.zeros(s.n, bool)
    mask[liq[label == 0]] = True
    return mask


@njit(cache=True)
def _colour_grid(x, lo, n, g, h, sigma, vol):
    """c = sum_b vol W(|r - r_b|, h) on the grid nodes lo + (i + 1/2) g."""
    c = np.zeros((n[0], n[1], n[2]))
    reach = int(np.ceil(2.0 * h / g)) + 1
    for b in range(x.shape[0]):
        i0 = int((x[b, 0] - lo[0]) / g)
        j0 = int((x[b, 1] - lo[1]) / g)
        k0 = int((x[b, 2] - lo[2]) / g)
        for i in range(max(i0 - reach, 0), min(i0 + reach + 1, n[0])):
            ex = lo[0] + (i + 0.5) * g - x[b, 0]
            for j in range(max(j0 - reach, 0), min(j0 + reach + 1, n[1])):
                ey = lo[1] + (j + 0.5) * g - x[b, 1]
                for k in range(max(k0 - reach, 0), min(k0 + reach + 1, n[2])):
                    ez = lo[2] + (k + 0.5) * g - x[b, 2]
                    c[i, j, k] += vol * w(np.sqrt(ex * ex + ey * ey + ez * ez), h, sigma)
    return c


@lru_cache(maxsize=16)
def kernel_slice_moment(h_over_dx: float) -> float:
    """M = int W(rho, 0) rho^2 dA / int W(rho, 0) dA [dx^2]: the mean square distance over the
    kernel's mid-plane slice (0.911 dx^2 at h = 1.2 dx), which sets how far the level 1/2 of a
    smoothed indicator moves in on a curved surface (:func:`colour_volume`)."""
    h = float(h_over_dx)
    r = np.linspace(0.0, 2.0 * h, 4001)
    wr = np.array([w(q, h, 1.0) for q in r]) * r
    return float(np.trapezoid(wr * r * r, r) / np.trapezoid(wr, r))


def _level_band(c: np.ndarray, g: float, level: float, band: float):
    """grad c (three arrays), |grad c| and a hat-shaped delta(c - level) of half-width ``band`` on
    a grid field of spacing g: the pieces of a volume integral over the level set c = level."""
    gx, gy, gz = np.gradient(c, g)
    mag = np.sqrt(gx * gx + gy * gy + gz * gz)
    delta = np.where(np.abs(c - level) < band, (1.0 - np.abs(c - level) / band) / band, 0.0)
    return gx, gy, gz, mag, delta


def level_set_area(c: np.ndarray, g: float, level: float = 0.5, band: float = 0.15) -> float:
    """Area [m^2] of the level set c = level of a grid field: int |grad c| delta(c - level) dV."""
    _, _, _, mag, delta = _level_band(c, g, level, band)
    return float(np.sum(mag * delta) * g ** 3)


def total_mean_curvature(c: np.ndarray, g: float, level: float = 0.5, band: float = 0.15) -> float:
    """oint kappa dA [m] over the level set c = level of a grid field (spacing g), kappa = div n the
    sum of the principal curvatures, n = -grad c / |grad c| (outward where c falls), as the volume
    integral of kappa |grad c| delta(c - level) with a hat-shaped delta of half-width ``band``."""
    gx, gy, gz, mag, delta = _level_band(c, g, level, band)
    safe = np.where(mag > 0.0, mag, 1.0)
    kappa = -(np.gradient(gx / safe, g, axis=0) + np.gradient(gy / safe, g, axis=1)
              + np.gradient(gz / safe, g, axis=2))
    return float(np.sum(kappa * mag * delta) * g ** 3)


def colour_grid(x: np.ndarray, dx: float, h_over_dx: float, grid: float = 0.25) -> tuple[np.ndarray, float]:
    """The colour function c(r) = sum_b dx^3 W(r - r_b) of the particles x (c = 1 inside a full
    lattice) on nodes ``grid`` x dx apart, padded by the kernel support; returns (c, node spacing)."""
    x = np.ascontiguousarray(x, dtype=float)
    h = h_over_dx * dx
    g = grid * dx
    lo = x.min(axis=0) - 2.0 * h - 2.0 * g
    n = np.ceil((x.max(axis=0) + 2.0 * h + 2.0 * g - lo) / g).astype(np.int64)
    sigma = sigma3d(h) / lattice_sum(h_over_dx)
    return _colour_grid(x, lo, n, g, h, sigma, dx ** 3), g


def colour_volume(x: np.ndarray, dx: float, h_over_dx: float, grid: float = 0.25) -> float:
    """Volume [m^3] inside the level 1/2 of the colour function c(r) = sum_b dx^3 W(r - r_b)
    (normalised so that c = 1 inside a full lattice), counted on nodes ``grid`` x dx apart, with
    the level set's curvature shift added back.

    The level 1/2 of a smoothed indicator lies on the surface only where the surface is flat (on a
    lattice face: half a spacing outside the outer centres, where the cells end).  Where it is
    curved, more of the kernel reaches out of the convex side, and to first order in the
    curvature the level moves inwards by kappa M / 4 (kappa = 1/R1 + 1/R2, M the kernel's
    mid-plane moment, :func:`kernel_slice_moment`), so the counted volume is short by
    (M / 4) oint kappa dA: -1.37 % for a sphere of radius 10 dx at h = 1.2 dx (1.5 M / R^2; the
    two lattice spheres of droplet-collision at t = 0 read -1.35 % uncorrected).  That term is
    measured on the grid (:func:`total_mean_curvature`) and added, so the volume holds for any
    smooth shape, not only spheres.  The space the particles fill, whatever their layering under
    the surface (the moment ellipsoid reads a layered surface as extra volume)."""
    c, g = colour_grid(x, dx, h_over_dx, grid)
    v_level = float(np.count_nonzero(c >= 0.5)) * g ** 3
    return v_level + 0.25 * kernel_slice_moment(h_over_dx) * dx ** 2 * total_mean_curvature(c, g)


def initial_drop_volume(cfg, s: ParticleState) -> float:
    """Sum over the bodies (tags) of their moment-ellipsoid volumes 4/3 pi a b c [m^3] at t = 0."""
    liq = s.phase == LIQUID
    vol = 0.0
    for t in np.unique(s.tag[liq]):
        ax, _, _ = ellipsoid_axes(s.x[liq & (s.tag == t)], cfg.numerics.dx)
        vol += 4.0 / 3.0 * math.pi * float(np.prod(ax))
    return vol


def _centred_after(time, signal, t_from: float) -> tuple[np.ndarray, np.ndarray]:
    """The rows at t >= t_from, the signal less its mean over them."""
    t = np.asarray(time, float)
    y = np.asarray(signal, float)
    m = t >= t_from
    t, y = t[m], y[m]
    return t, (y - y.mean() if y.size else y)


def oscillation_period(time, signal, t_from: float = 0.0) -> tuple[float, int]:
    """Mean period of ``signal`` from its upward crossings of its mean after ``t_from`` (linear
    interpolation between rows); (nan, 0) with fewer than two crossings."""
    t, y = _centred_after(time, signal, t_from)
    if t.size < 4:
        return math.nan, 0
    up = np.flatnonzero((y[:-1] < 0) & (y[1:] >= 0))
    tc = t[up] - y[up] * (t[up + 1] - t[up]) / (y[up + 1] - y[up])
    if tc.size < 2:
        return math.nan, int(tc.size)
    return float(np.mean(np.diff(tc))), int(tc.size)


def damping_time(time, signal, t_from: float = 0.0) -> tuple[float, int]:
    """e-folding time [s] of the envelope of an oscillating ``signal`` after ``t_from``: a
    least-squares line through log |extremum| of the half-cycles (each the largest |y - mean|
    between two crossings of the mean); (nan, n) with fewer than three half-cycles."""
    t, y = _centred_after(time, signal, t_from)
    if t.size < 6:
        return math.nan, 0
    cross = np.flatnonzero(np.sign(y[:-1]) != np.sign(y[1:])) + 1
    tp, ap = [], []
    for i0, i1 in zip(cross[:-1], cross[1:]):
        k = i0 + int(np.argmax(np.abs(y[i0:i1])))
        tp.append(t[k])
        ap.append(abs(y[k]))
    if len(ap) < 3 or min(ap) <= 0.0:
        return math.nan, len(ap)
    slope = np.polyfit(np.asarray(tp), np.log(np.asarray(ap)), 1)[0]
    return (-1.0 / slope if slope < 0 else math.inf), len(ap)


def droplet(cfg, s: ParticleState, t: float, diag: dict | None = None, initial: dict | None = None) -> dict:
    """Final drop metrics (SPEC §2/§4): radius, aspect ratio, volume change, pressure inside
    against 2 gamma / R, spread and the l = 2 oscillation period against Rayleigh's."""
    drop = main_drop(cfg, s)
    m = drop_monitor(cfg, s, drop)
    gamma = cfg.surface_tension.coefficient
    rho0 = cfg.fluid.density
    r_eq = m["equivalent_radius"]
    v_ref = (initial or {}).get("initial_volume")
    v_liquid = (initial or {}).get("liquid_volume")   # M / rho0 at t = 0 (runs older than this key: nan)
    v_final = colour_volume(s.x[drop], cfg.numerics.dx, cfg.numerics.h_over_dx)
    out = {
        # equivalent-volume radius of the space the drop fills (colour function), and its change
        # against the liquid's volume M / rho0 at t = 0 (the union of the lattice cells)
        "final_radius": (3.0 * v_final / (4.0 * math.pi)) ** (1.0 / 3.0), "final_volume": v_final,
        "volume_change": v_final / v_liquid - 1.0 if v_liquid else math.nan,
        "final_aspect_ratio": m["aspect_ratio"],
        "final_axes": [m["axis_a"], m["axis_b"], m["axis_c"]],
        # the same from the moment ellipsoid (biased by the layering of a coarse drop's surface)
        "final_moment_radius": r_eq,
        "volume_change_moments": (4.0 / 3.0 * math.pi * r_eq ** 3 / v_ref - 1.0) if v_ref else math.nan,
        "initial_volume": v_ref,
        "pressure_inside": m["pressure_inside"],
        "laplace_pressure": 2.0 * gamma / r_eq if gamma > 0 else 0.0,
        "velocity_max_final": m["velocity_max_liquid"],
        "detached_particles": m["detached"],
    }
    if gamma > 0:
        out["laplace_pressure_error"] = m["pressure_inside"] / out["laplace_pressure"] - 1.0
        omega = math.sqrt(8.0 * gamma / (rho0 * r_eq ** 3))
        out["rayleigh_period"] = 2.0 * math.pi / omega
    if diag and diag.get("time"):
        out["max_spread_diameter"] = float(np.nanmax(np.asarray(diag["spread_diameter"], float)))
        out["velocity_max_over_run"] = float(np.nanmax(np.asarray(diag["velocity_max_liquid"], float)))
        t_merge = (initial or {}).get("oscillation_from", 0.0)
        sig = np.asarray(diag["axis_x"], float) - np.asarray(diag["axis_yz"], float)
        period, n = oscillation_period(diag["time"], sig, t_merge)
        out["oscillation_period"] = period
        out["oscillation_crossings"] = n
        tau, nh = damping_time(diag["time"], sig, t_merge)
        out["damping_time"] = tau
        out["damping_half_cycles"] = nh
        mu = cfg.fluid.viscosity
        # Lamb (1932) section 355: amplitude of the l = 2 mode decays as exp(-t / tau),
        # tau = rho R^2 / ((l - 1)(2 l + 1) mu) = rho R^2 / (5 mu)
        out["lamb_damping_time"] = rho0 * r_eq ** 2 / (5.0 * mu) if mu > 0 else math.inf
        if gamma > 0 and not math.isnan(period):
            out["oscillation_period_error"] = period / out["rayleigh_period"] - 1.0
    return out


# -- sessile drop: contact angle from a spherical-cap fit ------------------------------------


def outer_points(x: np.ndarray, centre: np.ndarray, dx: float, bin_width: float = 3.0,
                 depth: float = 0.3) -> np.ndarray:
    """Mask of the outermost particles of a compact body seen from ``centre``: in each small solid
    angle (``bin_width`` dx wide at the body's extent) the particles within ``depth`` dx of the
    farthest one."""
    d = x - centre
    r = np.sqrt(np.einsum("ij,ij->i", d, d))
    r_safe = np.where(r > 0, r, 1.0)
    key = np.round(d / r_safe[:, None] * (r.max() / (bin_width * dx))).astype(np.int64)
    _, inv = np.unique(key, axis=0, return_inverse=True)
    inv = inv.ravel()
    rmax = np.zeros(inv.max() + 1)
    np.maximum.at(rmax, inv, r)
    return r >= rmax[inv] - depth * dx


def fit_sphere(p: np.ndarray) -> tuple[np.ndarray, float]:
    """Least-squares sphere through points p (algebraic fit: |x|^2 = 2 c . x + k, R^2 = k + |c|^2)."""
    A = np.column_stack([2.0 * p, np.ones(p.shape[0])])
    sol = np.linalg.lstsq(A, np.einsum("ij,ij->i", p, p), rcond=None)[0]
    c = sol[:3]
    return c, float(math.sqrt(sol[3] + c @ c))


def spherical_cap(x: np.ndarray, z_wall: float, dx: float, passes: int = 3) -> dict:
    """Contact angle of a drop on the floor z = z_wall from a sphere fitted to its free surface.

    The outermost particles seen from the sphere's centre (:func:`outer_points`, bins 3 dx wide,
    within 0.3 dx of the farthest in each) above the contact-line region (z > z_wall + 2 dx) are
    fitted with a sphere (:func:`fit_sphere`); the centre starts on the floor under the drop and is
    refined ``passes`` times.  Surface particle centres lie dx/2 inside the surface, so
    R = R_fit + dx/2.  Then cos theta = (z_wall - z_c) / R (theta through the liquid) and the base
    radius is sqrt(R^2 - (z_wall - z_c)^2)."""
    centre = np.array([x[:, 0].mean(), x[:, 1].mean(), z_wall])
    r_fit = math.nan
    for _ in range(passes):
        sel = outer_points(x, centre, dx, bin_width=3.0, depth=0.3) & (x[:, 2] > z_wall + 2.0 * dx)
        if sel.sum() < 10:
            return {"contact_angle": math.nan, "cap_radius": math.nan, "base_radius": math.nan,
                    "cap_height": math.nan}
        centre, r_fit = fit_sphere(x[sel])
    R = r_fit + 0.5 * dx
    cos_t = float(np.clip((z_wall - centre[2]) / R, -1.0, 1.0))
    return {"contact_angle": math.degrees(math.acos(cos_t)), "cap_radius": R,
            "base_radius": math.sqrt(max(R * R - (z_wall - centre[2]) ** 2, 0.0)),
            "cap_height": float(x[:, 2].max() + 0.5 * dx - z_wall)}


def _floor_height(cfg) -> float:
    w = cfg.wall[0]
    if getattr(w, "shape", "") != "plane" or w.angle_deg != 0.0:
        raise ValueError("the sessile analysis needs a horizontal plane as wall[0]")
    return float(w.origin[2])


def sessile_monitor(cfg, s: ParticleState) -> dict:
    """Diagnostics columns: contact angle [deg], cap radius, base radius and height [m]."""
    liq = s.phase == LIQUID
    return spherical_cap(s.x[liq], _floor_height(cfg), cfg.numerics.dx)


def sessile(cfg, s: ParticleState, t: float, diag: dict | None = None, initial: dict | None = None) -> dict:
    """Final contact angle against surface_tension.contact_angle_deg: at the end and averaged
    over the last quarter of the run (the drop may still oscillate a little)."""
    out = sessile_monitor(cfg, s)
    target = cfg.surface_tension.contact_angle_deg if wetting.MODES.name(cfg.surface_tension.wetting) == "Huber2016" else math.nan
    out["contact_angle_target"] = target
    out["contact_angle_error"] = out["contact_angle"] - target
    if diag and diag.get("time"):
        tt = np.asarray(diag["time"], float)
        th = np.asarray(diag["contact_angle"], float)
        late = tt >= 0.75 * tt.max()
        out["contact_angle_late_mean"] = float(np.nanmean(th[late]))
        out["contact_angle_late_error"] = out["contact_angle_late_mean"] - target
        out["contact_angle_initial"] = float(th[0])
    return out


# -- heat transfer (SPEC §4 rows 9-11) ------------------------------------------------------


def _slab_setup(cfg):
    """Wall face position (x of the fixed-temperature wall's inside), T_s, T_i of a 1D slab case."""
    w = cfg.wall[0]
    b = cfg.body[0]
    t_i = cfg.fluid.temperature_C if b.temperature_C is None else b.temperature_C
    return float(w.lo[0]), float(w.temperature_C), float(t_i)


def slab_temperature(x, t: float, t_s: float, t_i: float, alpha: float) -> np.ndarray:
    """Semi-infinite slab with its face suddenly held at T_s (Carslaw & Jaeger 1959, §2.4):
    T = T_s + (T_i - T_s) erf(x / (2 sqrt(alpha t)))."""
    x = np.asarray(x, float)
    if t <= 0:
        return np.full_like(x, t_i)
    return t_s + (t_i - t_s) * np.vectorize(math.erf)(x / (2.0 * math.sqrt(alpha * t)))


def conduction_slab(cfg, s: ParticleState, t: float) -> dict:
    """Temperatures of the liquid against the erf solution; error relative to |T_i - T_s|."""
    x0, t_s, t_i = _slab_setup(cfg)
    alpha = cfg.fluid.conductivity / (cfg.fluid.density * cfg.fluid.specific_heat)
    liq = s.phase == LIQUID
    xr = s.x[liq, 0] - x0
    ref = slab_temperature(xr, t, t_s, t_i, alpha)
    err = (s.T[liq] - ref) / abs(t_i - t_s)
    return {"temperature_max_error": float(np.max(np.abs(err))), "temperature_rms_error": float(np.sqrt(np.mean(err ** 2))),
            "diffusion_length": 2.0 * math.sqrt(alpha * t), "thermal_diffusivity": alpha}


def neumann_lambda(st_solid: float, k_ratio: float, nu: float) -> float:
    """Root lambda of the two-phase Neumann problem of solidification (Carslaw & Jaeger 1959,
    §11.2; Alexiades & Solomon 1993, §2.2), front s(t) = 2 lambda sqrt(alpha_s t):

        exp(-l^2)/erf(l) - k_ratio nu exp(-nu^2 l^2)/erfc(nu l) = l sqrt(pi) / St_s ,

    St_s = C_s (T_m - T_w) / L, k_ratio = (K_l/K_s)(T_i - T_m)/(T_m - T_w), nu = sqrt(alpha_s/alpha_l).
    The left side falls monotonically from +inf, so bisection finds the root."""
    def f(l):
        return (math.exp(-l * l) / math.erf(l) - k_ratio * nu * math.exp(-nu * nu * l * l) / math.erfc(nu * l)
                - l * math.sqrt(math.pi) / st_solid)
    lo, hi = 1e-9, 5.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if f(mid) > 0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def stefan_reference(cfg) -> dict:
    """lambda and the front law s(t) = 2 lambda sqrt(alpha_s t) for the stefan case's numbers.
    Particles keep their volume on freezing, so both phases have the liquid's density here."""
    x0, t_w, t_i = _slab_setup(cfg)
    pc = cfg.phase_change
    rho = cfg.fluid.density
    a_s = pc.solid_conductivity / (rho * pc.solid_specific_heat)
    a_l = cfg.fluid.conductivity / (rho * cfg.fluid.specific_heat)
    st_s = pc.solid_specific_heat * (pc.melting_point_C - t_w) / pc.latent_heat
    k_ratio = cfg.fluid.conductivity / pc.solid_conductivity * (t_i - pc.melting_point_C) / (pc.melting_point_C - t_w)
    lam = neumann_lambda(st_s, k_ratio, math.sqrt(a_s / a_l))
    return {"lambda": lam, "alpha_solid": a_s, "alpha_liquid": a_l, "stefan_number_solid": st_s}


def cross_section(cfg) -> float:
    """Area across x of a slab case: the domain's periodic y and z extents [m^2]."""
    d = cfg.domain
    return float((d.hi[1] - d.lo[1]) * (d.hi[2] - d.lo[2]))


def stefan_monitor(cfg, s: ParticleState) -> dict:
    """Front position: frozen volume (enthalpy fractions) over the cross-section [m]."""
    mat = s.phase != WALL
    frac = solid_fraction_by_enthalpy(s.enthalpy[mat], cfg.phase_change.latent_heat)
    vol = cfg.numerics.dx ** 3
    return {"front_position": float(frac.sum() * vol / cross_section(cfg))}


def stefan(cfg, s: ParticleState, t: float, diag: dict | None = None, initial: dict | None = None) -> dict:
    """Front position against the Neumann solution at every output time from the first that
    has the front two particles deep; the two named times are the middle and the last row."""
    ref = stefan_reference(cfg)
    out = {"neumann_lambda": ref["lambda"]}
    if not diag or not diag.get("time"):
        return out
    tt = np.asarray(diag["time"], float)
    front = np.asarray(diag["front_position"], float)
    law = 2.0 * ref["lambda"] * np.sqrt(ref["alpha_solid"] * tt)
    ok = law >= 2.0 * cfg.numerics.dx
    if not ok.any():
        return out
    err = np.abs(front[ok] / law[ok] - 1.0)
    idx = np.flatnonzero(ok)
    mid, last = idx[len(idx) // 2], idx[-1]
    out.update({"front_error_max": float(err.max()), "front_checked_times": int(ok.sum()),
                "front_time_1": float(tt[mid]), "front_position_1": float(front[mid]), "front_reference_1": float(law[mid]),
                "front_error_1": float(front[mid] / law[mid] - 1.0),
                "front_time_2": float(tt[last]), "front_position_2": float(front[last]), "front_reference_2": float(law[last]),
                "front_error_2": float(front[last] / law[last] - 1.0)})
    return out


def enthalpy_budget(cfg, s: ParticleState, t: float, diag: dict | None = None, initial: dict | None = None) -> dict:
    """Total enthalpy drift of an insulated box over the run, and how far it froze and re-melted."""
    out: dict = {}
    if not diag or not diag.get("time"):
        return out
    e = np.asarray(diag["total_enthalpy"], float)
    n_s = np.asarray(diag["n_solid"], float)
    e0 = e[0]
    out.update({"enthalpy_drift_max": float(np.max(np.abs(e - e0)) / abs(e0)),
                "enthalpy_drift_final": float((e[-1] - e0) / abs(e0)),
                "n_solid_initial": int(n_s[0]), "n_solid_max": int(n_s.max()), "n_solid_final": int(n_s[-1]),
                "time_of_most_solid": float(np.asarray(diag["time"], float)[int(np.argmax(n_s))])})
    return out


# -- film flow on a slope (paper Fig. 2) -------------------------------------------------------


def _slope(cfg):
    """(origin, downhill unit vector) of the case's first inclined-plane wall."""
    for w in cfg.wall:
        if w.shape == "plane":
            a = math.radians(w.angle_deg)
            return np.asarray(w.origin, float), np.array([math.cos(a), 0.0, -math.sin(a)])
    raise ValueError("the film analysis needs a [[wall]] with shape = 'plane'")


def _clusters_1d(y: np.ndarray, gap: float, min_count: int) -> int:
    """Number of groups of sorted values separated by more than ``gap`` with >= min_count members."""
    if y.size == 0:
        return 0
    y = np.sort(y)
    cuts = np.flatnonzero(np.diff(y) > gap)
    sizes = np.diff(np.concatenate([[0], cuts + 1, [y.size]]))
    return int(np.sum(sizes >= min_count))


def film_monitor(cfg, s: ParticleState) -> dict:
    """Front of the liquid-and-solid film on the slope: position along the slope from its top edge
    (the most downhill particle in a 2 dx cell holding at least 2 particles, so a lone splashed
    particle does not count; resolution about dx), width across the slope of what lies within 5 mm of the front, and
    the number of separate streams (gaps > 2 dx across y) in that band."""
    dx = cfg.numerics.dx
    origin, down = _slope(cfg)
    mat = s.phase != WALL
    x = s.x[mat]
    along = (x - origin) @ down
    key = np.floor(x / (2 * dx)).astype(np.int64)
    _, inv, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    dense = counts[inv.ravel()] >= 2
    if not dense.any():
        return {"front_position": 0.0, "front_width": 0.0, "front_streams": 0}
    front = float(along[dense].max())
    band = dense & (along > front - 5.0e-3)
    y = x[band, 1]
    return {"front_position": front, "front_width": float(y.max() - y.min() + dx),
            "front_streams": _clusters_1d(y, 2 * dx, 3)}


def film(cfg, s: ParticleState, t: float, diag: dict | None = None, initial: dict | None = None) -> dict:
    """Paper Fig. 2 metrics: front position and width, solid fraction, time to stop, rivulets."""
    m = film_monitor(cfg, s)
    n_mat = int((s.phase != WALL).sum())
    out = {"front_position": m["front_position"], "front_width": m["front_width"], "rivulet_count": m["front_streams"],
           "solid_fraction": float((s.phase == SOLID).sum() / n_mat) if n_mat else 0.0}
    if diag and diag.get("time"):
        tt = np.asarray(diag["time"], float)
        fp = np.asarray(diag["front_position"], float)
        # stopped: from the first row after which the front never again advances by more than dx
        moving = np.flatnonzero(fp[-1] - fp > cfg.numerics.dx)
        i_stop = int(moving[-1]) + 1 if moving.size else 0
        out["stopped"] = bool(i_stop < len(tt) - 1)
        out["time_to_stop"] = float(tt[i_stop]) if out["stopped"] else math.nan
        w = np.asarray(diag["front_width"], float)
        out["front_width_max"] = float(np.nanmax(w))
        out["front_width_min_after_max"] = float(np.nanmin(w[int(np.nanargmax(w)):]))
    return out


@dataclass(frozen=True)
class CaseAnalysis:
    """Everything a case's ``case.analysis`` name brings, in one place: its summary.json metrics,
    diagnostics columns, values taken at t = 0, the plots of ``shizuku plot`` and the camera of
    ``shizuku render``.  The validation rows that run a case are in validation.py (CHECKS)."""

    final: Callable                    # (cfg, state, t, diagnostics, initial) -> summary.json metrics
    monitor: Callable | None = None    # (cfg, state) -> diagnostics columns of one output row
    initial: Callable | None = None    # (cfg, state) -> values at t = 0 (kept in the checkpoint)
    plots: tuple = ()                  # (file stem, diagnostics columns, axis label) per plot
    view: str = "iso"                  # render's default camera (viz.VIEWS)


def _now(fn):
    """An analysis of the final state alone, as (cfg, s, t, diag, initial) -> dict."""
    return lambda cfg, s, t, diag=None, initial=None: fn(cfg, s, t)


def droplet_initial(cfg, s: ParticleState) -> dict:
    """The drop's volume at t = 0 (moment ellipsoids and M / rho0) and when its oscillation is counted from."""
    return {"initial_volume": initial_drop_volume(cfg, s), "oscillation_from": oscillation_start(cfg),
            "liquid_volume": float(s.m[s.phase == LIQUID].sum()) / cfg.fluid.density}


# registry: case.analysis -> CaseAnalysis
ANALYSES = Registry("case analysis", {
    "none": CaseAnalysis(_now(lambda cfg, s, t: {})),
    "hydrostatic": CaseAnalysis(_now(lambda cfg, s, t: hydrostatic(cfg, s))),
    "poiseuille": CaseAnalysis(_now(poiseuille), view="xz"),
    "dam-break": CaseAnalysis(_now(lambda cfg, s, t: dam_break(cfg, s))),
    "conduction-slab": CaseAnalysis(_now(conduction_slab)),
    "droplet": CaseAnalysis(droplet, drop_monitor, droplet_initial, view="xz", plots=(
        ("drop_axes", ["axis_a", "axis_b", "axis_c", "axis_x", "axis_yz"], "semi-axis [m]"),
        ("aspect_ratio", ["aspect_ratio"], "longest / shortest axis [-]"),
        ("spread", ["spread_diameter"], "spread diameter [m]"),
        ("pressure_inside", ["pressure_inside"], "mean P inside the drop [Pa]"))),
    "stefan": CaseAnalysis(stefan, stefan_monitor, plots=(("front", ["front_position"], "frozen depth [m]"),)),
    "enthalpy": CaseAnalysis(enthalpy_budget),
    "film": CaseAnalysis(film, film_monitor, plots=(
        ("front", ["front_position"], "front position along the slope [m]"),
        ("front_width", ["front_width"], "front width across the slope [m]"),
        ("front_streams", ["front_streams"], "separate streams at the front [-]"))),
    "sessile": CaseAnalysis(sessile, sessile_monitor, view="xz", plots=(
        ("contact_angle", ["contact_angle"], "contact angle, spherical-cap fit [deg]"),
        ("cap", ["cap_radius", "base_radius", "cap_height"], "cap radius, base radius, height [m]"))),
})


def analyse(cfg, s: ParticleState, t: float, diag: dict | None = None, initial: dict | None = None) -> dict:
    """The case's summary.json metrics (its registered CaseAnalysis.final)."""
    return ANALYSES[cfg.case.analysis].final(cfg, s, t, diag, initial)


def monitor(cfg, s: ParticleState) -> dict:
    """Case-specific diagnostics columns for one output row ({} for most cases)."""
    fn = ANALYSES[cfg.case.analysis].monitor
    return fn(cfg, s) if fn else {}


def initial_values(cfg, s: ParticleState) -> dict:
    """Reference values taken at t = 0 for the final analysis (stored in the checkpoint)."""
    fn = ANALYSES[cfg.case.analysis].initial
    return fn(cfg, s) if fn else {}


def oscillation_start(cfg) -> float:
    """When the drop oscillation is counted from: after the drops have met and merged (gap closed
    at their approach speed, plus the same again) for colliding drops, 0 for a single drop."""
    if len(cfg.body) < 2:
        return 0.0
    b0, b1 = cfg.body[0], cfg.body[1]
    c0, c1 = np.asarray(b0.center), np.asarray(b1.center)
    gap = float(np.linalg.norm(c1 - c0)) - b0.radius - b1.radius
    vrel = float(np.linalg.norm(np.asarray(b0.velocity) - np.asarray(b1.velocity)))
    return 2.0 * gap / vrel + 0.1 if vrel > 0 else 0.0
