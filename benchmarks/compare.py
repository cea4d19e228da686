"""Side-by-side 3D dam break: shizuku against PySPH (WCSPH, SISPH) and SPlisHSPlasH (DFSPH).

    python benchmarks/compare.py [--dx 0.005] [--end-time 0.15] [--threads 1 2] [--repeats 2]

Same column (0.1 x 0.05 x 0.1 m) in the same closed box (0.4 x 0.05 x 0.2 m), same spacing, end
time, gravity and viscosity (water, nu = 1e-6 m^2/s) in every code.  The peers are installed
from PyPI into their own virtual environment (``benchmarks/.peers``, created on first use; never
a dependency of shizuku).  Runs are interleaved (A B C D A B C D ...) so that machine noise hits
every code alike.  Each run reports particles, steps, wall seconds of the time stepping (set-up,
compilation and boundary-map generation excluded), particle-steps/s, wall seconds per simulated
second, the density error at the end (max and mean over the fluid of the compression
max(rho/rho0 - 1, 0); a free surface's kernel deficit is not counted) and the
front position (largest x of the fluid, m).  shizuku runs twice: with the case's defaults
(``shizuku``) and at DFSPH's time-step cap with a looser tolerance whose density error is still
below the peers' (``shizuku-matched``, SHIZUKU_SETTINGS below); the table gives each code's ratio
to both.  Results: ``benchmarks/results/compare.json``, laid out in docs/performance.md (benchmarks/report.py).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import report  # noqa: E402

from shizuku.io.provenance import provenance  # noqa: E402

PEERS = HERE / ".peers"
PRELOAD = "/lib/x86_64-linux-gnu/libGLdispatch.so.0"   # pysplishsplash's GL dispatch, needed on headless Debian
# SPlisHSPlasH's own DamBreakModel scene (its data/Scenes): the scene behind the peer figures in
# the peer comparison (6,859 particles at its spacing); 1 m column, 4 x 1.5 x 3 m box (x, depth y, height z)
BOX = (4.0, 1.5, 3.0)           # inside of the closed box [m]
COLUMN = (1.0, 1.0, 1.0)        # water column in the corner x = 0, y = 0, z = 0 [m]
NU = 1.0e-6
RHO0 = 1000.0
G = 9.81


def ensure_peers() -> Path:
    """The peers' virtual environment with pysph and pysplishsplash (built/installed once)."""
    py = PEERS / "bin" / "python"
    if not py.exists():
        subprocess.run([sys.executable, "-m", "venv", str(PEERS)], check=True)
    probe = "import pysph, pysplishsplash"
    env = dict(os.environ, LD_PRELOAD=PRELOAD) if os.path.exists(PRELOAD) else dict(os.environ)
    if subprocess.run([str(py), "-c", probe], env=env, capture_output=True).returncode != 0:
        print("installing the peers (pysph builds from source, ~5 min) ...", flush=True)
        subprocess.run([str(py), "-m", "pip", "install", "-q", "cython", "mako", "numpy", "pysph", "pysplishsplash"],
                       check=True)
    return py


# -- the three programs, each printing one JSON line -----------------------------------------------

SHIZUKU_RUN = r'''
import json, sys, time
import numpy as np
import shizuku
from shizuku.run import Simulation
%(setup)s
sim = Simulation(cfg, None)
sim.initialise()
sim.next_output = 1e9
sim.do_step(T)                     # compile / warm the caches: not timed
t0, s0, sw0 = sim.t, sim.step, sim.stats.sweeps_total
w0 = time.perf_counter()
while sim.t < T * (1 - 1e-12):
    sim.do_step(T)
wall = time.perf_counter() - w0
s = sim.state
liq = s.phase == 0
%(helpers)s
print(json.dumps({"particles": int(liq.sum()), "steps": sim.step - s0, "wall": wall, "sim_time": sim.t - t0,
                  **measure(s, liq, cfg),
                  "sweeps_mean": (sim.stats.sweeps_total - sw0) / max(sim.step - s0, 1)}))
'''
"""shizuku driver: ``setup`` defines T and cfg, ``helpers`` measure(state, liquid mask, cfg) -> dict."""

SHIZUKU_DAM_SETUP = r'''
dx, T = float(sys.argv[1]), float(sys.argv[2])
cfg = shizuku.load_case("dam-break", overrides={"numerics.dx": dx, "fluid.viscosity": %(mu)r,
                                               "body.0.hi": list(%(column)r), "wall.0.hi": list(%(box)r),
                                               **%(settings)r})
'''
# shizuku's settings in the comparison: its defaults (Delta t <= 1 ms, every step converged to a
# max compression of 0.1 %), and "shizuku-matched": DFSPH's time-step cap (cflMaxTimeStepSize, 5 ms)
# and a max-compression tolerance of 0.5 %, which leaves the end state's compression below DFSPH's
# in max and mean: a comparison at equal or better density error.  Both rows' errors are in the
# table, beside DFSPH's.
SHIZUKU_SETTINGS = {
    "shizuku": {},
    "shizuku-matched": {"time.dt_max": 5.0e-3, "solver.density_tolerance": 5.0e-3},
}

SHIZUKU_DAM = r'''
%(front)s
%(compression)s

def measure(s, liq, cfg):
    return {**compression(s.rho[liq], 1000.0), **front(s.x[liq])}
'''

PYSPH = r'''
import json, sys, time
import numpy as np
from pysph.base.kernels import CubicSpline
from pysph.base.utils import get_particle_array
from pysph.solver.application import Application
from pysph.sph.scheme import WCSPHScheme, SchemeChooser
from pysph.sph.isph.sisph import SISPHScheme

dx, T, scheme = float(sys.argv[1]), float(sys.argv[2]), sys.argv[3]
L, W, H = %(box)r
cw, cd, ch = %(column)r
rho0, nu, g = %(rho0)r, %(nu)r, %(g)r
hdx = 1.2
h = hdx * dx
vref = (2 * g * ch) ** 0.5
c0 = 10 * vref
layers = 3

def lattice(lo, hi):
    ax = [np.arange(l + dx / 2, u, dx) for l, u in zip(lo, hi)]
    X, Y, Z = np.meshgrid(*ax, indexing="ij")
    return X.ravel(), Y.ravel(), Z.ravel()

class DamBreak(Application):
    def create_particles(self):
        x, y, z = lattice((0, 0, 0), (cw, cd, ch))
        m = rho0 * dx ** 3
        fluid = get_particle_array(name="fluid", x=x, y=y, z=z, m=m, h=h, rho=rho0)
        t = layers * dx
        bx, by, bz = lattice((-t, -t, -t), (L + t, W + t, H + t))
        inside = (bx > 0) & (bx < L) & (by > 0) & (by < W) & (bz > 0) & (bz < H)
        wall = get_particle_array(name="boundary", x=bx[~inside], y=by[~inside], z=bz[~inside], m=m, h=h, rho=rho0)
        self.scheme.setup_properties([fluid, wall])
        return [fluid, wall]

    def create_scheme(self):
        wcsph = WCSPHScheme(["fluid"], ["boundary"], dim=3, rho0=rho0, c0=c0, h0=h, hdx=hdx, gz=-g, alpha=0.1,
                            beta=0.0, nu=nu)
        sisph = SISPHScheme(fluids=["fluid"], solids=["boundary"], dim=3, nu=nu, c0=c0, rho0=rho0, alpha=0.0, gz=-g,
                            tolerance=1e-3, internal_flow=False, hg_correction=True, gtvf=False, symmetric=True)
        return SchemeChooser(default="wcsph", wcsph=wcsph, sisph=sisph)

    def configure_scheme(self):
        if self.options.scheme == "wcsph":
            self.scheme.configure_solver(kernel=CubicSpline(dim=3), dt=0.25 * h / c0, tf=T, adaptive_timestep=False,
                                         pfreq=10 ** 9)
        else:
            self.scheme.configure_solver(kernel=CubicSpline(dim=3), dt=0.25 * h / vref, tf=T, adaptive_timestep=False,
                                         pfreq=10 ** 9)

    def pre_step(self, solver):
        if solver.count == 1:
            self._t0 = time.perf_counter()
            self._c0 = solver.count
            self._s0 = solver.t

app = DamBreak(fname="db")
app.run(["--scheme", scheme, "--disable-output", "--openmp"] if %(openmp)r else ["--scheme", scheme, "--disable-output"])
wall = time.perf_counter() - app._t0
f = app.particles[0]
%(front)s%(compression)s
print(json.dumps({"particles": int(f.get_number_of_particles()), "steps": int(app.solver.count - app._c0),
                  "wall": wall, "sim_time": float(app.solver.t - app._s0), **compression(f.rho, rho0),
                  **front(np.column_stack([f.x, f.y, f.z]))}))
'''

SPLISH_RUN = r'''
import json, os, sys, time
import numpy as np
import pysplishsplash as sph
dx, T, scene = float(sys.argv[1]), float(sys.argv[2]), sys.argv[3]
st = {"n": 0, "w0": None, "s0": 0.0}
base = sph.Exec.SimulatorBase()
base.init(useGui=False, outputDir=os.path.dirname(scene), sceneFile=scene)

%(helpers)s

def cb():
    """After every step: the first one (boundary set-up) is not timed; the last one is measured."""
    tm = sph.TimeManager.getCurrent()
    if st["w0"] is None:
        st["w0"], st["s0"] = time.perf_counter(), tm.getTime()
        return
    st["n"] += 1
    if tm.getTime() >= T * (1 - 1e-9):
        wall = time.perf_counter() - st["w0"]
        fm = sph.Simulation.getCurrent().getFluidModel(0)
        n = fm.numActiveParticles()
        pos = np.array([fm.getPosition(i) for i in range(n)])[:, [0, 2, 1]]   # its y is up: our z
        print(json.dumps({"particles": int(n), "steps": st["n"], "wall": wall, "sim_time": float(tm.getTime() - st["s0"]),
                          **measure(fm, n, pos)}), flush=True)

base.setTimeStepCB(cb)
base.run()
'''
"""SPlisHSPlasH driver: ``helpers`` defines measure(fm, n, pos) -> dict of the case's figures."""

SPLISH_DAM = r'''
%(front)s
%(compression)s

def measure(fm, n, pos):
    return {**compression(np.array([fm.getDensity(i) for i in range(n)]), fm.getDensity0()), **front(pos)}
'''


COMPRESSION = r'''
def compression(rho, rho0):
    """The density error: max and mean over the fluid of the compression max(rho / rho0 - 1, 0)
    (a free surface's kernel deficit is no error)."""
    err = np.maximum(rho / rho0 - 1.0, 0.0)
    return {"density_error_max": float(err.max()), "density_error_mean": float(err.mean())}
'''
"""Every driver's density error (compare.py and compare_droplets.py), defined in its program."""

FRONT = f'''
def front(x):
    """Front = largest x of the fluid inside the box; particles more than dx/2 outside it (through
    a wall) are counted as escaped."""
    tol = 0.5 * dx
    inside = np.all((x >= -tol) & (x <= np.array({BOX!r}) + tol), axis=1)
    return {{"front": float(x[inside, 0].max()), "escaped": int((~inside).sum())}}
'''


def splish_scene(dx: float, end_time: float, where: Path, grow: float = 0.5) -> Path:
    """A DFSPH scene of the same dam break (y up in SPlisHSPlasH: our z is its y)."""
    L, W, H = BOX
    cw, cd, ch = COLUMN
    scene = {
        "Configuration": {
            "particleRadius": dx / 2, "simulationMethod": 4, "gravitation": [0, -G, 0], "timeStepSize": 1e-3,
            "cflMethod": 1, "cflFactor": 1, "cflMaxTimeStepSize": 5e-3,
            "boundaryHandlingMethod": 2,   # volume maps (Bender et al. 2019), as in its DamBreakModel scene
            "stopAt": end_time, "numberOfStepsPerRenderUpdate": 1,
            "DFSPH": {"minIterations": 2, "maxIterations": 100, "maxError": 0.1, "maxIterationsV": 100,
                      "maxErrorV": 0.1, "enableDivergenceSolver": True},
        },
        "Materials": [{"id": "Fluid", "density0": RHO0, "viscosityMethod": 1, "Standard viscosity": {"viscosity": NU}}],
        "RigidBodies": [{
            "geometryFile": str(PEERS / "bin" / "data" / "models" / "UnitBox.obj"),
            "translation": [L / 2, H / 2, W / 2], "rotationAxis": [1, 0, 0], "rotationAngle": 0,
            "scale": [L, H, W], "mapInvert": True, "mapThickness": 0.0,
            "mapResolution": [int(4 * L / dx / 5) + 1, int(4 * H / dx / 5) + 1, int(4 * W / dx / 5) + 1],
            "isDynamic": False, "isWall": True}],
        # as in its own scene the block keeps a full spacing from the walls (touching them, the volume
        # maps see it compressed and the column blows apart); same count and spacing as the others
        "FluidBlocks": [{"denseMode": 0, "start": [grow * dx] * 3, "end": [cw + 2 * grow * dx, ch + 2 * grow * dx,
                                                                           cd + 2 * grow * dx]}],
    }
    path = where / "dambreak_dfsph.json"
    path.write_text(json.dumps(scene, indent=1))
    return path


def run_one(code: str, py: str, args: list[str], threads: int, env_extra: dict, cwd: Path) -> dict:
    """One run in ``cwd`` (a scratch folder: PySPH writes its db_output there)."""
    env = dict(os.environ, OMP_NUM_THREADS=str(threads), NUMBA_NUM_THREADS=str(threads), **env_extra)
    t0 = time.perf_counter()
    p = subprocess.run([py, "-c", code, *args], env=env, capture_output=True, text=True, cwd=cwd)
    total = time.perf_counter() - t0
    lines = [l for l in p.stdout.splitlines() if l.startswith("{")]
    if p.returncode != 0 or not lines:
        return {"error": (p.stderr or p.stdout)[-800:], "total_wall": total}
    r = json.loads(lines[-1])
    r["total_wall"] = total
    r["particle_steps_per_s"] = r["particles"] * r["steps"] / r["wall"] if r["wall"] > 0 else 0.0
    r["wall_per_simulated_s"] = r["wall"] / r["sim_time"] if r["sim_time"] > 0 else float("nan")
    return r


def interleave(codes: dict, threads: list[int], repeats: int, cwd: Path, post=None) -> list[dict]:
    """Run every code at every thread count, repeats times, interleaved (A B C A B C ...).

    ``codes``: name -> (program text, or a function of the thread count giving it; python; its
    arguments; extra environment).  ``post(r)`` adds derived figures to a successful run."""
    results = []
    for rep in range(repeats):
        for th in threads:
            for name, (code, py, argv, env) in codes.items():
                r = run_one(code(th) if callable(code) else code, py, argv, th, env, cwd)
                if post is not None and "error" not in r:
                    post(r)
                r.update(code=name, threads=th, repeat=rep)
                print(json.dumps(r), flush=True)
                results.append(r)
    return results


def best_runs(runs: list[dict], per_step: bool = False) -> dict:
    """The fastest successful run per (code, threads): least wall time (per step with per_step)."""
    best: dict = {}
    for r in runs:
        if "error" in r:
            continue
        k = (r["code"], r["threads"])
        cost = r["wall"] / r["steps"] if per_step else r["wall"]
        if k not in best or cost < best[k][0]:
            best[k] = (cost, r)
    return {k: r for k, (_, r) in best.items()}


def common_arguments(ap: argparse.ArgumentParser, out_name: str) -> None:
    """The options every comparison takes: threads, repeats, a subset of codes, the JSON file."""
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--only", nargs="+", default=None, help="subset of codes to run")
    ap.add_argument("--out", type=Path, default=HERE / "results" / out_name)
    ap.add_argument("--table-only", action="store_true", help="regenerate docs/performance.md from an existing --out JSON")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dx", type=float, default=0.05, help="particle spacing [m] (0.05: 8000 fluid particles)")
    ap.add_argument("--end-time", type=float, default=0.4, help="simulated time [s] (before the far-wall impact)")
    common_arguments(ap, "compare.json")
    args = ap.parse_args()
    if args.table_only:
        write_results(json.loads(args.out.read_text()))
        return
    py_peer = str(ensure_peers())
    preload = {"LD_PRELOAD": PRELOAD} if os.path.exists(PRELOAD) else {}
    tmp = Path(tempfile.mkdtemp(prefix="shizuku-compare-"))
    scene = splish_scene(args.dx, args.end_time, tmp)
    fmt = dict(box=BOX, column=COLUMN, rho0=RHO0, nu=NU, g=G)
    pysph = lambda threads: PYSPH % dict(fmt, openmp=threads > 1, front=FRONT, compression=COMPRESSION)   # noqa: E731
    common = [str(args.dx), str(args.end_time)]      # every program's first two arguments
    codes = {
        name: (SHIZUKU_RUN % dict(setup=SHIZUKU_DAM_SETUP % dict(fmt, mu=NU * RHO0, settings=settings),
                                  helpers=SHIZUKU_DAM % dict(front=FRONT, compression=COMPRESSION)), sys.executable, common, {})
        for name, settings in SHIZUKU_SETTINGS.items()
    }
    codes.update({
        "pysph-wcsph": (pysph, py_peer, [*common, "wcsph"], {}),
        "pysph-sisph": (pysph, py_peer, [*common, "sisph"], {}),
        "splishsplash-dfsph": (SPLISH_RUN % dict(helpers=SPLISH_DAM % dict(front=FRONT, compression=COMPRESSION)), py_peer,
                               [*common, str(scene)], preload),
    })
    if args.only:
        codes = {k: v for k, v in codes.items() if k in args.only}
    results = interleave(codes, args.threads, args.repeats, tmp)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    summary = {**provenance(), "dx": args.dx, "end_time": args.end_time,
               "runs": results}
    args.out.write_text(json.dumps(summary, indent=1) + "\n")
    write_results(summary)


def write_results(summary: dict) -> None:
    """Print the table and regenerate docs/performance.md from the result files (report.py)."""
    print(table(summary))
    print(f"wrote {report.write()}")


def render_table(summary: dict, best: dict, title: str, columns: list[str], ratio_key: str, row,
                 refs: tuple[str, ...] = ("shizuku",)) -> str:
    """A Markdown table of the best runs, by thread count then code: ``title`` above it, the columns
    code, threads, then ``columns``; ``row(r, ratios)`` gives a run's cells after those two,
    ``ratios`` holding, for each code of ``refs``, its ``ratio_key`` divided by the run's (at the
    same thread count; "-" where that code has no run).  Failed runs are listed below the table."""
    lines = [title, "", "| " + " | ".join(["code", "threads", *columns]) + " |",
             "|" + "---|" * (len(columns) + 2)]
    for (code, th), r in sorted(best.items(), key=lambda kv: (kv[0][1], kv[0][0])):
        ratios = []
        for name in refs:
            ref = best.get((name, th))
            ratios.append(f"{ref[ratio_key] / r[ratio_key]:.2f}" if ref else "-")
        lines.append(f"| {code} | {th} | " + " | ".join(row(r, ratios)) + " |")
    for r in summary["runs"]:
        if "error" in r:
            lines.append(f"\n{r['code']} (threads {r['threads']}) failed: `{r['error'][-300:].strip()}`")
    return "\n".join(lines)


def table(summary: dict) -> str:
    """Markdown table: best of the repeats per code and thread count, with ratios to both shizuku rows."""
    return render_table(
        summary, best_runs(summary["runs"]),
        f"Dam break, dx = {summary['dx']} m, end time {summary['end_time']} s; "
        "best of the repeats; wall = time stepping only.",
        ["particles", "steps", "wall [s]", "particle-steps/s", "wall s per simulated s", "shizuku's wall/sim-s ÷ this",
         "shizuku-matched's ÷ this", "compression max / mean", "front [m]", "escaped"], "wall_per_simulated_s",
        lambda r, ratios: [f"{r['particles']}", f"{r['steps']}", f"{r['wall']:.2f}", f"{r['particle_steps_per_s']:.3g}",
                           f"{r['wall_per_simulated_s']:.3g}", *ratios,
                           f"{100 * r['density_error_max']:.2f} % / {100 * r['density_error_mean']:.3f} %",
                           f"{r['front']:.4f}", f"{r.get('escaped', 0)}"], refs=tuple(SHIZUKU_SETTINGS))


if __name__ == "__main__":
    main()
