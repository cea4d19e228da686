"""Per-phase wall time of shizuku's time step on a real case.

    python benchmarks/profile_step.py droplet-collision [--from-time 0.06] [--steps 30]

Runs the case (no output) to ``--from-time`` (or continues a run from its checkpoint with
``--resume DIR``), then times ``--steps`` steps with every phase of the pipeline wrapped in a
timer: the functions that ``step.advance`` and ``Simulation.do_step`` call, found by name in their
modules.  Prints ms per step for each phase (nested rows are part of the row above) and the
step's total; the sum of the top-level rows against the total shows what is not attributed.
Wall times vary by ~10 % run to run on a 2-core machine: compare runs made one after the other.
"""

from __future__ import annotations

import argparse
import importlib
import time
from collections import defaultdict

# (label, module, attribute, parent label or None): the phases of the pipeline, in its order
PHASES = [
    ("neighbour rebuild", "shizuku.run", "Simulation.rebuild", None),
    ("  pair search and lists", "shizuku.neighbors", "build_material_and_wall_lists", "neighbour rebuild"),
    ("  cell sort", "shizuku.neighbors", "sort_order", "neighbour rebuild"),
    ("lists cut to the support", "shizuku.neighbors", "NeighborList.cut", None),
    ("free-surface detection", "shizuku.physics.surface", "detect", None),
    ("surface band", "shizuku.physics.surface", "surface_band", None),
    ("pressure predictor", "shizuku.physics.pressure_correction", "pressure_predictor", None),
    # (where the detection runs, its pass forms the predictor's sum: then only these two rows)
    ("predictor coefficients", "shizuku.physics.pressure_correction", "predictor_coefficients", None),
    ("predictor velocity", "shizuku.physics.pressure_correction", "add_pressure_velocity", None),
    ("surface tension", "shizuku.physics.surface_tension", "SurfaceTension.accelerate", None),
    ("  curvature fits and smoothing", "shizuku.physics.surface_tension", "SurfaceTension.curvatures",
     "surface tension"),
    ("    surface lists (fit radius)", "shizuku.physics.surface_tension", "subset_lists",
     "  curvature fits and smoothing"),
    ("    curvature fits", "shizuku.physics.curvature", "fit_curvatures", "  curvature fits and smoothing"),
    ("    smoothing on the surface", "shizuku.physics.surface_tension", "smooth_on_surface",
     "  curvature fits and smoothing"),
    ("  CSF force", "shizuku.physics.surface_tension", "csf_acceleration", "surface tension"),
    ("  cluster roots", "shizuku.neighbors", "ClusterRoots.roots", "surface tension"),
    ("  net-force removal", "shizuku.physics.surface_tension", "remove_net_force", "surface tension"),
    ("inertial move", "shizuku.physics.body_forces", "inertial_move", None),
    ("wall ghost velocity", "shizuku.physics.viscosity", "wall_ghost_velocity", None),
    ("viscous term", "shizuku.physics.viscosity", "apply_viscosity", None),
    ("walls next to the liquid", "shizuku.physics.walls", "near_walls", None),
    ("liquid beside walls", "shizuku.physics.walls", "liquid_beside_walls", None),
    ("position correction", "shizuku.physics.pressure_correction", "correct_positions", None),
    ("shifting", "shizuku.physics.shifting", "apply", None),
    ("heat", "shizuku.physics.heat", "HeatTransfer.advance", None),
    ("time-step choice", "shizuku.run", "Simulation.choose_dt", None),
    ("checks", "shizuku.run", "Simulation.check", None),
    ("wall guard", "shizuku.run", "Simulation._guard", None),
]

# modules that imported a phase function by name hold their own reference: patched too
ALIASES = ["shizuku.step", "shizuku.run", "shizuku.physics.surface_tension", "shizuku.physics.shifting"]


def install(times: dict, counts: dict) -> None:
    """Wrap every phase in a timer (in its module and wherever it was imported by name)."""
    for label, modname, attr, _ in PHASES:
        mod = importlib.import_module(modname)
        owner, name = (getattr(mod, attr.split(".")[0]), attr.split(".")[1]) if "." in attr else (mod, attr)
        if not hasattr(owner, name):
            continue
        fn = getattr(owner, name)

        def timed(*a, _fn=fn, _label=label, **k):
            t0 = time.perf_counter()
            try:
                return _fn(*a, **k)
            finally:
                times[_label] += time.perf_counter() - t0
                counts[_label] += 1

        setattr(owner, name, timed)
        if owner is mod:
            for alias in ALIASES:
                m = importlib.import_module(alias)
                if getattr(m, name, None) is fn:
                    setattr(m, name, timed)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("case", help="built-in case name or TOML file")
    ap.add_argument("--from-time", type=float, default=0.0, help="simulated time to run to before timing [s]")
    ap.add_argument("--resume", default=None, help="a run folder: start from (a copy of) its checkpoint instead")
    ap.add_argument("--steps", type=int, default=30)
    ap.add_argument("--set", nargs="+", action="extend", default=[],
                    help="config overrides key=value (several after one --set, or --set repeated)")
    args = ap.parse_args()

    from _start import start_simulation
    cfg, sim, cleanup = start_simulation(args.case, args.resume, args.set)
    end = 1e9
    sim.do_step(end)                               # compile / load the kernels
    while sim.t < args.from_time:
        sim.do_step(end)
    times: dict = defaultdict(float)
    counts: dict = defaultdict(int)
    install(times, counts)
    sw0 = sim.stats["sweeps_total"]
    t0 = time.perf_counter()
    for _ in range(args.steps):
        sim.do_step(end)
    total = time.perf_counter() - t0
    n = args.steps
    print(f"{cfg.case.name}: {n} steps from t = {sim.t:.4g} s, {sim.n_active} active particles, "
          f"{(sim.stats['sweeps_total'] - sw0) / n:.2f} sweeps per step")
    print(f"{'phase':34s} {'ms/step':>8s} {'calls/step':>10s}")
    print(f"{'whole step':34s} {1e3 * total / n:8.2f}")
    top = 0.0
    for label, _, _, parent in PHASES:
        if counts[label]:
            print(f"{label:34s} {1e3 * times[label] / n:8.2f} {counts[label] / n:10.2f}")
            if parent is None:
                top += times[label]
    print(f"{'(not attributed)':34s} {1e3 * (total - top) / n:8.2f}")
    cleanup()


if __name__ == "__main__":
    main()
