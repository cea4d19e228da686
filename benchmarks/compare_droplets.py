"""Side-by-side droplet collision with surface tension: shizuku against SPlisHSPlasH and PySPH.

    python benchmarks/compare_droplets.py [--end-time 0.1] [--threads 1 2] [--repeats 2] [--pysph-steps 8]

The droplet-collision case (SPEC §2): two water drops of radius 1 mm, the cell-centred lattice
points inside each sphere at dx = 0.1 mm (4224 particles per drop, 8448 in all, identical in
every code: the lattice is written once by shizuku and read by the peers), moving towards each
other at 0.01 m/s, gap 1 mm, no gravity, rho = 1000 kg/m^3, mu = 1e-4 Pa s, gamma = 72.25e-6 N/m.

- ``shizuku``: the built-in case, its own time step (capillary limited) to ``--end-time``.
- ``splishsplash-akinci2013`` / ``splishsplash-zr2020`` (the latter with ``--zr2020`` only): SPlisHSPlasH's DFSPH with its surface
  tension of Akinci et al. 2013 (cohesion + curvature) or of Zorilla, Ritter et al. 2020 (the
  method of its own SurfaceTension_DoubleDroplet scene, with that scene's parameters), the drops
  read as two particle files (partio PDA), velocity set per drop, CFL time step capped at shizuku's
  initial capillary step, to ``--end-time``.  Its coefficients are those of its methods, not N/m
  in the sense of the Young-Laplace law: the physical gamma is passed as they are.
- ``pysph-morris``: PySPH's surface-tension scheme (``get_surface_tension_equations``: Morris
  2000 CSF with a colour function, transport-velocity integrator, quintic spline; its examples are
  2D, the same equations run here in 3D), which models a drop inside a second fluid: the drops
  are the coloured particles of a periodic box filled at the same spacing (the box's other
  particles are the surrounding fluid, of the same density). Weakly compressible (c0 = 10 x the
  larger of the impact and capillary speeds), so it takes many more steps: only
  ``--pysph-steps`` steps are timed and its wall seconds per simulated second are extrapolated
  from them (its particle-steps/s count every particle of the box, and separately the drops').

Runs are interleaved (A B C D A B C D ...).  Each reports particles, steps, wall seconds of the
time stepping (set-up and compilation excluded: the first step is not timed), particle-steps/s,
wall seconds per simulated second, the merged drop's shape at the end (length along the
collision axis and the width across it, m) and its compression then (max and mean over the drop
particles of max(rho/rho0 - 1, 0), as in compare.py; not measured in PySPH, whose weakly
compressible drops sit in a second fluid), so that the physics can be compared too.  Results:
``benchmarks/results/compare_droplets.json``, laid out in docs/performance.md (benchmarks/report.py).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from compare import (COMPRESSION, PRELOAD, SHIZUKU_RUN, SPLISH_RUN, best_runs, common_arguments,  # noqa: E402
                     ensure_peers, interleave, render_table)
import report  # noqa: E402

from shizuku.io.provenance import provenance  # noqa: E402

CASE = "droplet-collision"


def case_lattice(work: Path) -> dict:
    """The case's two drops (positions, velocities, tags) from shizuku, saved for the peers."""
    import shizuku
    from shizuku import geometry, timestep
    from shizuku.state import LIQUID
    from shizuku.run import make_params

    cfg = shizuku.load_case(CASE)
    s = geometry.build_state(cfg, geometry.build_walls(cfg))
    liq = s.phase == LIQUID
    par = make_params(cfg)
    gamma = cfg.surface_tension.coefficient
    rho = cfg.fluid.density
    # the case's capillary limit at its initial state (timestep.limits, as the run computes it)
    _, _, nu, rho_min = timestep.liquid_extremes(s.v, s.mu, s.rho, s.phase, np.zeros(1, np.int64))
    dt_cap = timestep.limits(cfg, par.h, 0.0, nu, rho_min, 0.0, gamma)["capillary"]
    np.savez(work / "drops.npz", x=s.x[liq], v=s.v[liq], tag=s.tag[liq])
    return {"dx": cfg.numerics.dx, "h": par.h, "gamma": gamma, "rho": rho, "mu": cfg.fluid.viscosity,
            "dt_capillary": dt_cap, "n": int(liq.sum()), "radius": cfg.body[0].radius,
            "speed": float(abs(cfg.body[0].velocity[0]))}


SHAPE = r'''
def shape(x, dx):
    """Length of the liquid along x (the collision axis) and its mean width across (y, z), m."""
    ext = x.max(axis=0) - x.min(axis=0) + dx
    return {"length_x": float(ext[0]), "width_yz": float(0.5 * (ext[1] + ext[2]))}
'''

SHIZUKU_DROPS = r'''
%(shape)s
%(compression)s

def measure(s, liq, cfg):
    return {"drop_particles": int(liq.sum()), **shape(s.x[liq], cfg.numerics.dx),
            **compression(s.rho[liq], cfg.fluid.density)}
'''
"""The shizuku driver's figures (compare.SHIZUKU_RUN) for the drops."""

SPLISH_DROPS = r'''
%(shape)s
%(compression)s

def measure(fm, n, pos):
    return {"drop_particles": int(n), **shape(pos, dx),
            **compression(np.array([fm.getDensity(i) for i in range(n)]), fm.getDensity0())}
'''
"""The SPlisHSPlasH driver's figures (compare.SPLISH_RUN) for the drops."""

PYSPH = r'''
import json, sys, time
import numpy as np
from pysph.base.kernels import QuinticSpline
from pysph.base.nnps import DomainManager
from pysph.base.utils import get_particle_array
from pysph.solver.application import Application
from pysph.solver.solver import Solver
from pysph.sph.integrator import PECIntegrator
from pysph.sph.integrator_step import TransportVelocityStep
from pysph.sph.surface_tension import get_surface_tension_equations

T, drops, nsteps = float(sys.argv[1]), sys.argv[2], int(sys.argv[3])
dx, rho0, mu, sigma, R, U = %(dx)r, %(rho)r, %(mu)r, %(gamma)r, %(radius)r, %(speed)r
nu = mu / rho0
hdx = 1.3
h0 = hdx * dx
c0 = 10 * max(U, (sigma / (rho0 * R)) ** 0.5)   # 10 x the larger of the impact and capillary speeds
p0 = c0 * c0 * rho0
dt = 0.9 * min(0.25 * h0 / (1.1 * c0), 0.125 * h0 ** 2 / nu, 0.25 * (rho0 * h0 ** 3 / (2 * np.pi * sigma)) ** 0.5)
d = np.load(drops)
lo = d["x"].min(axis=0) - 4 * dx - dx / 2    # the box: the drops' lattice extended by 4 spacings
hi = d["x"].max(axis=0) + 4 * dx + dx / 2
props = ["V", "alpha", "color", "scolor", "cx", "cy", "cz", "cx2", "cy2", "cz2", "nx", "ny", "nz", "ddelta",
         "kappa", "uhat", "vhat", "what", "auhat", "avhat", "awhat", "ax", "ay", "az", "wij", "vmag2", "N",
         "wij_sum", "pi00", "pi01", "pi02", "pi10", "pi11", "pi12", "pi20", "pi21", "pi22", "nu"]

class Drops(Application):
    def create_particles(self):
        ax = [np.arange(l + dx / 2, u, dx) for l, u in zip(lo, hi)]
        X, Y, Z = np.meshgrid(*ax, indexing="ij")
        x = np.column_stack([X.ravel(), Y.ravel(), Z.ravel()])
        # the drops' own lattice points are the box's points inside them (same lattice, same count)
        key = lambda p: np.round((p - lo) / dx - 0.5).astype(np.int64) @ np.array([1, 1 << 20, 1 << 40])
        inside = np.isin(key(x), key(d["x"]))
        u = np.zeros(len(x))
        k = {kk: i for i, kk in enumerate(key(d["x"]))}
        idx = np.array([k[kk] for kk in key(x[inside])])
        u[inside] = d["v"][idx, 0]
        f = get_particle_array(name="fluid", x=x[:, 0], y=x[:, 1], z=x[:, 2], u=u, h=h0, m=rho0 * dx ** 3,
                               rho=rho0, cs=c0, additional_props=props)
        f.color[inside] = 1.0
        f.V[:] = 1.0 / dx ** 3
        f.nu[:] = nu
        f.alpha[:] = sigma
        self.n_drop = int(inside.sum())
        return [f]

    def create_domain(self):
        return DomainManager(xmin=lo[0], xmax=hi[0], ymin=lo[1], ymax=hi[1], zmin=lo[2], zmax=hi[2],
                             periodic_in_x=True, periodic_in_y=True, periodic_in_z=True)

    def create_solver(self):
        return Solver(kernel=QuinticSpline(dim=3), dim=3, integrator=PECIntegrator(fluid=TransportVelocityStep()),
                      dt=dt, tf=dt * (nsteps + 1.5), adaptive_timestep=False, pfreq=10 ** 9)

    def create_equations(self):
        return get_surface_tension_equations(["fluid"], [], "morris", rho0, p0, c0, 0, 0.8, 1 / 0.8, nu, sigma, 3,
                                             0.01 / h0, 1, real=False)

    def pre_step(self, solver):
        if solver.count == 1:
            self._t0, self._c0, self._s0 = time.perf_counter(), solver.count, solver.t

app = Drops(fname="drops")
app.run(["--disable-output", "--openmp"] if %(openmp)r else ["--disable-output"])
wall = time.perf_counter() - app._t0
f = app.particles[0]
n = f.get_number_of_particles(real=True)      # the periodic ghosts are not counted
c = f.color[:n] > 0.5
%(shape)s
x = np.column_stack([f.x[:n], f.y[:n], f.z[:n]])[c]
print(json.dumps({"particles": int(n), "drop_particles": int(c.sum()),
                  "steps": int(app.solver.count - app._c0), "wall": wall, "sim_time": float(app.solver.t - app._s0),
                  **shape(x, dx)}))
'''


def write_pda(path: Path, x: np.ndarray) -> None:
    """A partio ASCII particle file (positions only; SPlisHSPlasH's y is up: our z)."""
    rows = "\n".join(f"{p[0]:.10g} {p[2]:.10g} {p[1]:.10g}" for p in x)
    path.write_text(f"ATTRIBUTES\nposition\nTYPES\nV\nNUMBER_OF_PARTICLES: {len(x)}\nBEGIN DATA\n{rows}\n")


# the parameters of SPlisHSPlasH's own SurfaceTension_DoubleDroplet_ZR2020 scene (its data/Scenes)
ZR2020 = {"surfTZRversion": 0, "surfTZRCsd": 10000, "surfTZRr-ratio": 0.8, "surfTZRtau": 0.5, "surfTZRd": 28,
          "surfTZRsampling": 0, "surfTZRnormal-mode": 2, "surfTZRd-offset": 3, "surfTZRPcaMixNrm": 0.4,
          "surfTZRPcaMixCur": 0.4, "surfTZRMCSamples": 60, "surfTZRNeighLimit": 16, "surfTZRtemporalSmooth": True}


def splish_scene(case: dict, end_time: float, where: Path, method: str) -> Path:
    """A DFSPH scene of the two drops with the named surface-tension method."""
    d = np.load(where / "drops.npz")
    models = []
    for tag in (0, 1):
        sel = d["tag"] == tag
        write_pda(where / f"drop{tag}.pda", d["x"][sel])
        v = d["v"][sel][0]
        models.append({"particleFile": str(where / f"drop{tag}.pda"), "id": "Fluid",
                       "initialVelocity": [float(v[0]), float(v[2]), float(v[1])]})
    st = ({"surfaceTensionMethod": 2, "Akinci et al. 2013": {"surfaceTension": case["gamma"]}} if method == "akinci2013"
          else {"surfaceTensionMethod": 5, "Zorilla, Ritter, et al. 2020": {"surfaceTension": case["gamma"], **ZR2020}})
    scene = {
        "Configuration": {
            "particleRadius": case["dx"] / 2, "simulationMethod": 4, "gravitation": [0, 0, 0],
            "timeStepSize": case["dt_capillary"], "cflMethod": 1, "cflFactor": 1,
            "cflMaxTimeStepSize": case["dt_capillary"], "stopAt": end_time, "numberOfStepsPerRenderUpdate": 1,
            "enablePartioExport": False, "enableVTKExport": False,
            "DFSPH": {"minIterations": 2, "maxIterations": 100, "maxError": 0.1, "maxIterationsV": 100,
                      "maxErrorV": 0.1, "enableDivergenceSolver": True},
        },
        "Materials": [{"id": "Fluid", "density0": case["rho"], "viscosityMethod": 1,
                       "Standard viscosity": {"viscosity": case["mu"] / case["rho"]}, **st}],
        "FluidModels": models,
    }
    path = where / f"drops_{method}.json"
    path.write_text(json.dumps(scene, indent=1))
    return path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--end-time", type=float, default=0.1, help="simulated time [s] (the drops touch at 0.05 s)")
    common_arguments(ap, "compare_droplets.json")
    ap.add_argument("--pysph-steps", type=int, default=8, help="steps timed in PySPH (weakly compressible: small dt)")
    ap.add_argument("--zr2020", action="store_true",
                    help="also run SPlisHSPlasH with Zorilla-Ritter 2020 (~6 min a run here; its drops blew up)")
    args = ap.parse_args()
    if args.table_only:
        write_results(json.loads(args.out.read_text()))
        return
    py_peer = str(ensure_peers())
    tmp = Path(tempfile.mkdtemp(prefix="shizuku-drops-"))
    case = case_lattice(tmp)
    preload = {"LD_PRELOAD": PRELOAD} if Path(PRELOAD).exists() else {}
    T = str(args.end_time)
    splish = SPLISH_RUN % dict(helpers=SPLISH_DROPS % dict(shape=SHAPE, compression=COMPRESSION))
    dx = str(case["dx"])
    codes = {
        "shizuku": (SHIZUKU_RUN % dict(setup=f"T = float(sys.argv[1])\ncfg = shizuku.load_case({CASE!r})",
                                       helpers=SHIZUKU_DROPS % dict(shape=SHAPE, compression=COMPRESSION)), sys.executable, [T], {}),
        "splishsplash-akinci2013": (splish, py_peer, [dx, T, str(splish_scene(case, args.end_time, tmp, "akinci2013"))],
                                    preload),
        "splishsplash-zr2020": (splish, py_peer, [dx, T, str(splish_scene(case, args.end_time, tmp, "zr2020"))], preload),
        "pysph-morris": (lambda threads: PYSPH % dict(case, openmp=threads > 1, shape=SHAPE), py_peer,
                         [T, str(tmp / "drops.npz"), str(args.pysph_steps)], {}),
    }
    if args.only:
        codes = {k: v for k, v in codes.items() if k in args.only}
    elif not args.zr2020:
        del codes["splishsplash-zr2020"]

    def post(r):
        r["drop_particle_steps_per_s"] = r["drop_particles"] * r["steps"] / r["wall"]

    results = interleave(codes, args.threads, args.repeats, tmp, post)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    summary = {**provenance(), "end_time": args.end_time, "case": case, "runs": results}
    args.out.write_text(json.dumps(summary, indent=1) + "\n")
    write_results(summary)


def table(summary: dict) -> str:
    """Markdown table: best of the repeats per code and thread count, with ratios to shizuku."""
    c = summary["case"]
    return render_table(
        summary, best_runs(summary["runs"], per_step=True),
        f"Droplet collision ({c['n']} drop particles, dx = {c['dx']} m), "
        f"simulated to {summary['end_time']} s (PySPH: its first timed steps); best of the repeats; "
        "wall = time stepping only.",
        ["particles (drops)", "steps", "wall [s]", "particle-steps/s", "drop particle-steps/s",
         "shizuku's ÷ this (drop p-steps/s)", "wall s per simulated s", "length x / width [mm]",
         "compression max / mean"],
        "drop_particle_steps_per_s",
        lambda r, ratios: [f"{r['particles']} ({r['drop_particles']})", f"{r['steps']}", f"{r['wall']:.2f}",
                           f"{r['particle_steps_per_s']:.3g}", f"{r['drop_particle_steps_per_s']:.3g}", *ratios,
                           f"{r['wall_per_simulated_s']:.3g}",
                           f"{1e3 * r['length_x']:.3f} / {1e3 * r['width_yz']:.3f}",
                           (f"{100 * r['density_error_max']:.3f} % / {100 * r['density_error_mean']:.4f} %"
                            if "density_error_max" in r else "-")])


def write_results(summary: dict) -> None:
    """Print the table and regenerate docs/performance.md from the result files (report.py)."""
    print(table(summary))
    print(f"wrote {report.write()}")


if __name__ == "__main__":
    main()
