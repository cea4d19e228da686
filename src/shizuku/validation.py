"""``shizuku validate``: the validation table of SPEC §4, run and reported.

Every row of the table is listed in the report: measured against its reference where the
capability exists, marked *not implemented* (a failure) where it does not yet, never left out.
``--quick`` runs coarse, CI-sized versions; ``--full`` the publication ones.
"""

from __future__ import annotations

import html
import json
import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from . import analysis
from .config import config_from_tree, load_case
from .io.atomic import write_text
from .io.provenance import metadata_line, provenance


@dataclass
class Check:
    name: str
    reference: str
    target: str
    measured: str = ""
    error: float | None = None
    passed: bool = False
    status: str = "fail"          # pass | fail | not implemented
    details: dict = field(default_factory=dict)
    plot: str | None = None
    seconds: float = 0.0


# -- particle sets for the curvature checks -------------------------------------------------

def prepared_surface(body: dict, dx: float, keep=None, move=None, fit_radius: float | None = None):
    """A Simulation of one body with surface particles, normals and curvatures computed (no step
    taken).  ``keep``/``move`` cut the body's particles and move them (e.g. an ellipsoid)."""
    from .physics import surface
    from .records import fields, pairs
    from .physics.density import summation_density
    from .run import Simulation

    st = {"coefficient": 0.07}
    if fit_radius is not None:
        st["fit_radius"] = fit_radius
    cfg = config_from_tree({"case": {"name": "surface", "end_time": 0.01, "output_interval": 0.01},
                            "physics": {"gravity": [0, 0, 0]}, "numerics": {"dx": dx},
                            "surface_tension": st, "body": [body]}, "validation")
    sim = Simulation(cfg, None)
    sim.initialise()
    s = sim.state
    if keep is not None:
        s.keep(keep(s.x))
        s.x[:] = move(s.x)
        sim.rebuild()
        s = sim.state
        summation_density(fields(s), pairs(sim.nl), sim.par.kernel)
    ws = sim.ws
    surface.detect(fields(s), pairs(sim.nl), None, sim.par.kernel, sim.par.rho0, ws.surface_fields())
    sim.tension.curvatures(s, ws, sim.par)
    return sim


def conformed_ellipsoid(axes, dx: float):
    """(keep, move, inner axes): lattice points inside the ellipsoid, the outermost shell moved onto
    the ellipsoid half a spacing inside (as spheres are conformed)."""
    A = np.asarray(axes, float)
    Ai = A - 0.5 * dx

    def keep(x):
        return ((x / A) ** 2).sum(axis=1) <= 1.0

    def move(x):
        f = np.sqrt(((x / Ai) ** 2).sum(axis=1))
        shell = np.sqrt(((x / A) ** 2).sum(axis=1)) > 1 - 1.5 * dx / A.min()
        out = x.copy()
        out[shell] /= f[shell, None]
        return out

    return keep, move, Ai


def ellipsoid_tip_errors(axes, dx: float) -> list[tuple[str, float, float, float, float]]:
    """(tip, kappa1, exact1, kappa2, exact2) at the six axis tips of a conformed ellipsoid."""
    keep, move, Ai = conformed_ellipsoid(axes, dx)
    A = np.asarray(axes, float)
    sim = prepared_surface({"shape": "box", "lo": list(-A - dx), "hi": list(A + dx)}, dx, keep, move)
    s, st, surf = sim.state, sim.tension, sim.ws.surface == 1
    rows = []
    for ax in range(3):
        o = [i for i in range(3) if i != ax]
        kin = np.array(sorted([Ai[ax] / Ai[o[0]] ** 2, Ai[ax] / Ai[o[1]] ** 2], reverse=True))
        exact = kin / (1 + kin * 0.5 * dx)          # the parallel surface half a spacing further out
        for sign in (1, -1):
            tip = np.zeros(3)
            tip[ax] = sign * Ai[ax]
            near = surf & (np.linalg.norm(s.x - tip, axis=1) < 1.5 * dx)
            rows.append((f"{'+-'[sign < 0]}{'xyz'[ax]}", float(st.kappa1[near].mean()), float(exact[0]),
                         float(st.kappa2[near].mean()), float(exact[1])))
    return rows


# -- the checks --------------------------------------------------------------------------------

def check_kernel(quick, out):
    from .kernels import dw_over_r, lattice_moments, sigma3d, w

    c = Check("kernel", "sum m W / rho0 = 1 and sum grad W = 0 on a full lattice", "1e-3")
    hf = 1.2
    S = lattice_moments(hf)[0]
    n = 4
    g = np.arange(-n, n + 1, dtype=float)
    X, Y, Z = np.meshgrid(g, g, g, indexing="ij")
    pts = np.column_stack([X.ravel(), Y.ravel(), Z.ravel()])   # neighbours of a lattice particle, dx = 1
    r = np.linalg.norm(pts, axis=1)
    wsum = sum(w(float(ri), hf, sigma3d(hf) / S) for ri in r)
    gsum = np.abs(sum(dw_over_r(float(ri), hf, sigma3d(hf)) * p for ri, p in zip(r, pts)))
    err = max(abs(wsum - 1.0), float(np.max(gsum)) * hf)
    c.measured = f"largest of abs(sum W dx^3 - 1) and h abs(sum grad W) dx^3: {err:.2e}"
    c.error = err
    c.passed = err < 1e-3
    return c


def check_neighbours(quick, out):
    from .neighbors import brute_force, build_lists, sort_order

    c = Check("neighbour search", "brute force, periodic images included", "exact")
    rng = np.random.default_rng(3)
    x = rng.uniform(0, 1, (600, 3))
    box = np.array([1.0, 1.0, 0.0])
    order, grid, cs = sort_order(x, 0.2, np.zeros(3), np.ones(3), (True, True, False))
    xs = x[order]
    nl = build_lists(xs, np.ones(len(xs), np.bool_), grid, cs, 0.2, (True, True, False), box)
    ref = brute_force(xs, 0.2, box)
    bad = sum(set(nl.nbr[nl.start[i]:nl.start[i + 1]].tolist()) != ref[i] for i in range(len(xs)))
    c.measured = f"{bad} of {len(xs)} particles with a different neighbour set"
    c.error = float(bad)
    c.passed = bad == 0
    return c


def _run_case(name, overrides, out):
    from .run import run

    return run(load_case(name, overrides), out=out, force=True)


FINE_HEAT = {"numerics.dx": 2.5e-4}   # the heat rows' spacing without --quick


def _heat_case(name, quick, out):
    """(result, summary) of a heat case run to its end, at the case's spacing with --quick."""
    res = _run_case(name, {} if quick else FINE_HEAT, out / name)
    return res, res.summary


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
                      lambda z: analysis.poiseuille_velocity(z, s["time"], L, cfg.physics.gravity[0],
                                                             cfg.fluid.viscosity / cfg.fluid.density),
                      "z [m]", "u [m/s]")
    return c


def check_curvature(quick, out):
    c = Check("curvature of a sphere and an ellipsoid", "kappa = 2/R; both principal curvatures of an ellipsoid",
              "mean within 5 %, principal within 10 %")
    dx = 1e-4
    sim = prepared_surface({"shape": "sphere", "center": [0, 0, 0], "radius": 1e-3}, dx)
    surf = sim.ws.surface == 1
    kR = sim.tension.kappa[surf] * 1e-3
    rows = ellipsoid_tip_errors([1.5e-3, 1.25e-3, 1.1e-3], dx)
    worst = max(max(abs(k1 / e1 - 1), abs(k2 / e2 - 1)) for _, k1, e1, k2, e2 in rows)
    sphere_err = abs(kR.mean() / 2 - 1)
    c.measured = (f"sphere R = 10 dx: mean kappa R = {kR.mean():.4f} (std {kR.std():.3f}); ellipsoid tips: "
                  f"worst principal-curvature error {100 * worst:.1f} %")
    c.error = max(sphere_err, worst)
    c.passed = sphere_err < 0.05 and worst < 0.10
    c.details = {"ellipsoid_tips": rows}
    return c


def check_static_drop(quick, out):
    c = Check("static drop", "Laplace pressure 2 gamma / R", "within 5 %")
    T = 0.2 if quick else 0.5
    res = _run_case("static-droplet", {"case.end_time": T, "case.output_interval": 0.002, "output.frames": False},
                    out / "static-droplet")
    d = res.diagnostics
    t = np.asarray(d["time"], float)
    p = np.asarray(d["pressure_inside"], float)
    late = t >= 0.3 * T
    p_mean = float(p[late].mean())
    ref = res.summary["laplace_pressure"]
    err = p_mean / ref - 1
    c.measured = (f"interior P averaged over t >= {0.3 * T:.3g} s: {p_mean:.4f} Pa against {ref:.4f} Pa "
                  f"({100 * err:+.1f} %; samples {p[late].min():.3f} .. {p[late].max():.3f} Pa); largest spurious "
                  f"speed {res.summary['velocity_max_over_run']:.2e} m/s")
    c.error = abs(err)
    c.passed = abs(err) < 0.05
    c.plot = _plot_series(out / "static_drop_pressure.png", t, p, ref, "t [s]", "interior P [Pa]")
    return c


def _damping_text(s: dict) -> str:
    tau, lamb = s.get("damping_time", math.nan), s.get("lamb_damping_time", math.nan)
    if not math.isfinite(tau):
        return f"amplitude damping not resolved in {s['time']:.3g} s (Lamb's time {lamb:.3g} s)"
    return f"amplitude damping time {tau:.3g} s (Lamb {lamb:.3g} s)"


def check_oscillating_drop(quick, out):
    c = Check("oscillating drop (l = 2)", "Rayleigh omega^2 = 8 gamma / (rho R^3)", "period within 5 %")
    res = _run_case("oscillating-droplet", {} if quick else {"case.end_time": 1.5}, out / "oscillating-droplet")
    s = res.summary
    period, ref = s.get("oscillation_period", math.nan), s["rayleigh_period"]
    err = period / ref - 1 if period == period else math.nan
    c.measured = (f"period {period:.4f} s from {s.get('oscillation_crossings', 0)} upward crossings of a_x - a_yz, "
                  f"Rayleigh {ref:.4f} s for R = {1e3 * s['final_radius']:.4f} mm ({100 * err:+.1f} %); " + _damping_text(s))
    c.error = abs(err) if err == err else None
    c.passed = err == err and abs(err) < 0.05
    d = res.diagnostics
    t = np.asarray(d["time"], float)
    c.plot = _plot_series(out / "oscillating_drop_axes.png", t,
                          np.asarray(d["axis_x"], float) - np.asarray(d["axis_yz"], float), 0.0, "t [s]",
                          "a_x - a_yz [m]")
    return c


def check_sessile(quick, out):
    c = Check("sessile drop", "static contact angle theta_e = 60 and 90 deg (spherical-cap fit)", "within 10 deg")
    T = 0.8 if quick else 1.5
    parts, errs, series = [], [], []
    for theta in (60.0, 90.0):
        res = _run_case("sessile-droplet", {"surface_tension.contact_angle_deg": theta, "case.end_time": T,
                                            "output.frames": False}, out / f"sessile-{theta:.0f}")
        s = res.summary
        errs.append(s["contact_angle_late_error"])
        parts.append(f"theta_e {theta:.0f}: {s['contact_angle_late_mean']:.1f} deg over the last quarter "
                     f"({s['contact_angle_late_error']:+.1f}), {s['contact_angle']:.1f} at t = {s['time']:.3g} s, "
                     f"base radius {1e3 * s['base_radius']:.3f} mm")
        series.append((theta, np.asarray(res.diagnostics["time"], float),
                       np.asarray(res.diagnostics["contact_angle"], float)))
    c.measured = "; ".join(parts) + " (started as a hemisphere, 90 deg)"
    c.error = max(abs(e) for e in errs)
    c.passed = all(abs(e) < 10.0 for e in errs)

    def draw(ax):
        for theta, t, th in series:
            ax.plot(t, th, ".-", ms=3, label=f"shizuku, theta_e = {theta:.0f}")
            ax.axhline(theta, color="k", lw=0.8)
    c.plot = _plot(out / "sessile_contact_angle.png", "t [s]", "contact angle [deg]", draw)
    return c


# --quick runs the collision at dx = 0.13 mm (1904 particles per drop, whose lattice volume is the
# sphere's within 0.14 %) to 10 s, by when the drop has relaxed.  It is the coarsest spacing at
# which the drop keeps its volume: coarser drops settle into concentric shells and swell
# (docs/method.md, known limitations).  The full case is SPEC §2's 0.1 mm.
COLLISION_QUICK = {"numerics.dx": 1.3e-4, "case.output_interval": 0.05, "output.frames": False, "case.end_time": 10.0}


def check_collision(quick, out):
    c = Check("droplet-collision", "volume, final radius 1.26 mm, final aspect ratio", "within 1 %, 3 %, 5 %")
    from .errors import SimulationError

    try:
        res = _run_case("droplet-collision", COLLISION_QUICK if quick else {}, out / "droplet-collision")
    except SimulationError as exc:
        c.measured = f"the run failed: {exc}"
        return c
    s = res.summary
    c.measured = (f"dx = {1e3 * res.config.numerics.dx:g} mm ({s['n_particles']} particles), t = {s['time']:.3g} s: "
                  f"volume change {100 * s['volume_change']:+.2f} % (moment ellipsoid: "
                  f"{100 * s['volume_change_moments']:+.2f} %), final radius {1e3 * s['final_radius']:.4f} mm "
                  f"({100 * (s['final_radius'] / 1.26e-3 - 1):+.2f} %), aspect ratio {s['final_aspect_ratio']:.3f}")
    c.error = abs(s["final_radius"] / 1.26e-3 - 1)
    c.passed = abs(s["volume_change"]) < 0.01 and c.error < 0.03 and s["final_aspect_ratio"] < 1.05
    d = res.diagnostics
    t = np.asarray(d["time"], float)
    c.plot = _plot_series(out / "collision_aspect_ratio.png", t, np.asarray(d["aspect_ratio"], float), 1.05,
                          "t [s]", "aspect ratio (reference: the 1.05 target)")
    return c


def check_conduction(quick, out):
    c = Check("heat conduction", "semi-infinite slab, T = T_s + (T_i - T_s) erf(x / 2 sqrt(alpha t))", "< 2 %")
    res, s = _heat_case("conduction-slab", quick, out)
    c.measured = (f"max |T - T_ref| = {100 * s['temperature_max_error']:.2f} % of |T_i - T_s| (rms "
                  f"{100 * s['temperature_rms_error']:.2f} %) at t = {s['time']:.4g} s, diffusion length "
                  f"{1e3 * s['diffusion_length']:.2f} mm")
    c.error = s["temperature_max_error"]
    c.passed = s["temperature_max_error"] < 0.02
    x0, t_s, t_i = analysis._slab_setup(res.config)
    liq = res.state.phase == 0
    c.plot = _plot_xy(out / "conduction_slab.png", res.state.x[liq, 0] - x0, res.state.T[liq],
                      lambda x: analysis.slab_temperature(x, s["time"], t_s, t_i, s["thermal_diffusivity"]),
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
    ref = analysis.stefan_reference(res.config)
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


CHECKS = [
    check_kernel, check_neighbours, check_hydrostatic, check_poiseuille, check_curvature, check_static_drop,
    check_oscillating_drop, check_sessile,
    check_collision,
    check_conduction, check_stefan, check_energy,
]


def validate(out: Path, quick: bool = True, log=print) -> list[Check]:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    results = []
    for fn in CHECKS:
        t0 = time.perf_counter()
        c = fn(quick, out)
        c.seconds = time.perf_counter() - t0
        if c.status not in ("not implemented", "not run"):
            c.status = "pass" if c.passed else "fail"
        log(f"{c.status:>16}  {c.name}: {c.measured}")
        results.append(c)
    write_report(out, results, quick)
    return results


def write_report(out: Path, results: list[Check], quick: bool) -> None:
    mode = "--quick" if quick else "--full"
    n_pass = sum(c.status == "pass" for c in results)
    meta = provenance()
    total = sum(c.seconds for c in results)
    head = (f"# shizuku validation report ({mode})\n\n{n_pass} of {len(results)} checks pass (SPEC §4).\n\n"
            f"{metadata_line(meta)} Generated by `shizuku validate {mode} --out DIR` in {total / 60:.1f} min.\n\n")
    rows = ["| check | reference | target | measured | status |", "|---|---|---|---|---|"]
    for c in results:
        rows.append(f"| {c.name} | {c.reference} | {c.target} | {c.measured} | **{c.status}** |")
    imgs = "".join(f"\n![{c.name}]({Path(c.plot).name})\n" for c in results if c.plot)
    write_text(out / "report.md", head + "\n".join(rows) + "\n" + imgs)
    body = "".join(
        f"<tr><td>{html.escape(c.name)}</td><td>{html.escape(c.reference)}</td><td>{html.escape(c.target)}</td>"
        f"<td>{html.escape(c.measured)}</td><td class='{c.status.replace(' ', '-')}'>{c.status}</td></tr>"
        for c in results)
    pics = "".join(f"<figure><img src='{Path(c.plot).name}' width='480'><figcaption>{html.escape(c.name)}"
                   f"</figcaption></figure>" for c in results if c.plot)
    page = (f"<!doctype html><meta charset='utf-8'><title>shizuku validation</title><style>"
            f"body{{font-family:sans-serif}} td,th{{border:1px solid #ccc;padding:4px}} table{{border-collapse:collapse}}"
            f".pass{{color:green}} .fail,.not-implemented,.not-run{{color:#b00}}</style>"
            f"<h1>shizuku validation report ({mode})</h1><p>{n_pass} of {len(results)} checks pass (SPEC §4).</p>"
            f"<table><tr><th>check</th><th>reference</th><th>target</th><th>measured</th><th>status</th></tr>{body}"
            f"</table>{pics}")
    write_text(out / "report.html", page)
    write_text(out / "report.json", json.dumps([asdict(c) for c in results], indent=2, default=float) + "\n")


def _plot(path, xlabel, ylabel, draw):
    """A simulation-against-reference PNG: ``draw(ax)`` plots both; None without matplotlib."""
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    fig, ax = plt.subplots(figsize=(6, 4))
    draw(ax)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.legend()
    fig.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(fig)
    return str(path)


def _plot_xy(path, x, y, ref, xlabel, ylabel):
    """Particle values y(x) against the reference function ref."""
    def draw(ax):
        ax.plot(x, y, ".", ms=2, label="shizuku")
        xs = np.linspace(float(np.min(x)), float(np.max(x)), 200)
        ax.plot(xs, ref(xs), "k-", label="reference")
    return _plot(path, xlabel, ylabel, draw)


def _plot_series(path, t, y, ref, xlabel, ylabel):
    """A time series against a constant reference value."""
    def draw(ax):
        ax.plot(t, y, ".-", label="shizuku")
        ax.axhline(ref, color="k", label="reference")
    return _plot(path, xlabel, ylabel, draw)
