"""Heat and solidification: the conduction slab, the Stefan problem and the insulated box's
enthalpy; their summary metrics and validation rows."""

from __future__ import annotations

import math

import numpy as np

from ..physics.phase_change import solid_fraction_by_enthalpy
from ..state import LIQUID, WALL, ParticleState
from .rows import Check, _plot, _plot_series, _plot_xy, _run_case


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


FINE_HEAT = {"numerics.dx": 2.5e-4}   # the heat rows' spacing without --quick


def _heat_case(name, quick, out):
    """(result, summary) of a heat case run to its end, at the case's spacing with --quick."""
    res = _run_case(name, {} if quick else FINE_HEAT, out / name)
    return res, res.summary


def check_conduction(quick, out):
    c = Check("heat conduction", "semi-infinite slab, T = T_s + (T_i - T_s) erf(x / 2 sqrt(alpha t))", "< 2 %")
    res, s = _heat_case("conduction-slab", quick, out)
    c.measured = (f"max |T - T_ref| = {100 * s['temperature_max_error']:.2f} % of |T_i - T_s| (rms "
                  f"{100 * s['temperature_rms_error']:.2f} %) at t = {s['time']:.4g} s, diffusion length "
                  f"{1e3 * s['diffusion_length']:.2f} mm")
    c.error = s["temperature_max_error"]
    c.passed = s["temperature_max_error"] < 0.02
    x0, t_s, t_i = _slab_setup(res.config)
    liq = res.state.phase == 0
    c.plot = _plot_xy(out / "conduction_slab.png", res.state.x[liq, 0] - x0, res.state.T[liq],
                      lambda x: slab_temperature(x, s["time"], t_s, t_i, s["thermal_diffusivity"]),
                      "x from the wall [m]", "T [degC]")
    return c


def check_stefan(quick, out):
    c = Check("solidification", "two-phase Stefan problem, Neumann solution for the front", "front within 5 %")
    res, s = _heat_case("stefan", quick, out)
    c.measured = (f"front {1e3 * s['front_position_1']:.3f} mm vs {1e3 * s['front_reference_1']:.3f} mm at "
                  f"t = {s['front_time_1']:.4g} s ({100 * s['front_error_1']:+.2f} %), {1e3 * s['front_position_2']:.3f} mm "
                  f"vs {1e3 * s['front_reference_2']:.3f} mm at t = {s['front_time_2']:.4g} s "
                  f"({100 * s['front_error_2']:+.2f} %); worst over {s['front_checked_times']} output times "
                  f"{100 * s['front_error_max']:.2f} %; lambda = {s['neumann_lambda']:.4f}")
    c.error = max(abs(s["front_error_1"]), abs(s["front_error_2"]))
    c.passed = c.error < 0.05
    ref = stefan_reference(res.config)
    d = res.diagnostics
    t = np.asarray(d["time"], float)

    def draw(ax):
        ax.plot(t, np.asarray(d["front_position"], float), "o", ms=3, label="shizuku")
        ts = np.linspace(0, t.max(), 200)
        ax.plot(ts, 2 * ref["lambda"] * np.sqrt(ref["alpha_solid"] * ts), "k-", label="Neumann")
    c.plot = _plot(out / "stefan_front.png", "t [s]", "front position [m]", draw)
    return c


def check_energy(quick, out):
    c = Check("energy", "insulated box with phase change: total enthalpy", "drift < 0.1 %")
    res = _run_case("heat-energy", {}, out / "heat-energy")
    s = res.summary
    c.measured = (f"max |E(t) - E(0)| / |E(0)| = {s['enthalpy_drift_max']:.2e} over {s['time']:.4g} s; solid particles "
                  f"{s['n_solid_initial']} -> {s['n_solid_max']} (froze) -> {s['n_solid_final']} (re-melted)")
    c.error = s["enthalpy_drift_max"]
    c.passed = (s["enthalpy_drift_max"] < 1e-3 and s["n_solid_max"] > s["n_solid_initial"]
                and s["n_solid_final"] < s["n_solid_initial"])
    d = res.diagnostics
    t = np.asarray(d["time"], float)
    e = np.asarray(d["total_enthalpy"], float)
    c.plot = _plot_series(out / "energy_drift.png", t, (e - e[0]) / abs(e[0]), 0.0, "t [s]", "(E - E0) / |E0|")
    return c
