"""Throughput of a built-in case (the dam break by default) at a requested particle count.

    python benchmarks/throughput.py --particles 50000 [--case hydrostatic] [--steps 20] [--warmup 2] [--set KEY=VALUE]
    NUMBA_NUM_THREADS=1 python benchmarks/throughput.py ...   (thread scaling: run with 1 and 2)

Prints JSON: particles, steps, particle-steps/s, mean correction sweeps per step (the conjugate-
gradient iterations with solver.scheme = "projection"),
particle-sweeps/s (liquid particles x sweeps per second: the correction's cost per unit of work,
which is what must stay flat as N grows — these first steps of a column at rest are the
hydrostatic problem, whose sweeps grow with the column's height in particles, so
particle-steps/s alone falls with N), wall seconds per simulated second, the threads, and the
process's peak resident memory (the whole process, interpreter and compiled kernels included)
per particle, wall particles counted, and the case's own figures where its analysis gives them at
that time (the tank's pressure_rms_error).  The spacing divides into whole spacings the
extents of the body that span the domain (the tank's periods, the dam-break column's depth
across its tank).  The first call compiles the kernels (cached afterwards);
the warm-up steps are excluded from the timing.
"""

from __future__ import annotations

import argparse
import json
import resource
import time

import numba

import shizuku
from shizuku.run import Simulation


def spacing(base, particles: int) -> float:
    """The particle spacing that fills body[0] with about ``particles`` particles and divides
    into whole spacings each of its extents that spans the domain from side to side (a period
    of a periodic case, or the width of the walls' box, as the dam break's column spans its
    tank's depth): a lattice that does not fit there leaves a seam of wider spacing against the
    period or a gap against the wall, whose particles read a low density."""
    b = base.body[0]
    size = [b.hi[k] - b.lo[k] for k in range(3)]
    dx = (size[0] * size[1] * size[2] / particles) ** (1 / 3)
    if base.domain.lo is not None and base.domain.hi is not None:
        span = [base.domain.hi[k] - base.domain.lo[k] for k in range(3)]
    else:
        box = next((w for w in base.wall if getattr(w, "shape", None) == "box"), None)
        span = [box.hi[k] - box.lo[k] for k in range(3)] if box is not None else [None] * 3
    fitted = [size[k] for k in range(3) if span[k] is not None and abs(size[k] - span[k]) < 1e-12 * span[k]]
    if fitted:
        dx = fitted[0] / max(1, round(fitted[0] / dx))
        for L in fitted[1:]:
            if abs(L / dx - round(L / dx)) > 1e-6:
                raise SystemExit(f"throughput.py: no spacing near {dx:.4g} m divides both {fitted[0]} m and {L} m of "
                                 f"case {base.case.name!r}'s body[0] into whole spacings")
    return dx


def case_figures(cfg, sim) -> dict:
    """The case's own scalar figures at the end of the timed steps (its analysis, e.g. the
    hydrostatic tank's pressure_rms_error)."""
    from shizuku.analysis import analyse

    fig = analyse(cfg, sim.state, sim.t)
    return {k: v for k, v in fig.items() if isinstance(v, (int, float)) and not isinstance(v, bool)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--particles", type=int, default=50000, help="liquid particles (approximate)")
    ap.add_argument("--case", default="dam-break", help="a built-in case whose body[0] is a box (dam-break, hydrostatic)")
    ap.add_argument("--steps", type=int, default=20, help="timed steps")
    ap.add_argument("--warmup", type=int, default=2, help="untimed steps before them")
    ap.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE",
                    help="override a case key, as shizuku run --set (repeatable)")
    args = ap.parse_args()
    base = shizuku.load_case(args.case, list(args.overrides))
    dx = spacing(base, args.particles)
    cfg = shizuku.load_case(args.case, list(args.overrides) + [f"numerics.dx={dx!r}"])
    sim = Simulation(cfg, None)
    sim.initialise()
    sim.next_output = 1e9
    for _ in range(args.warmup):
        sim.do_step(1e9)
    t_sim0, sweeps0 = sim.t, sim.stats.sweeps_total
    t0 = time.perf_counter()
    for _ in range(args.steps):
        sim.do_step(1e9)
    wall = time.perf_counter() - t0
    n = int((sim.state.phase == 0).sum())
    sweeps = (sim.stats.sweeps_total - sweeps0) / args.steps
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024   # ru_maxrss is in KiB on Linux
    print(json.dumps({
        "case": args.case, "overrides": list(args.overrides), "scheme": cfg.solver.scheme,
        "preconditioner": cfg.solver.projection_preconditioner if cfg.solver.scheme in ("projection", "Asai2012") else None,
        "dx": dx, "particles": n, "wall_particles": int(sim.state.n - n), "steps": args.steps,
        "particle_steps_per_s": n * args.steps / wall,
        "iterations_mean": sweeps, "particle_sweeps_per_s": n * sweeps * args.steps / wall,
        "threads": numba.get_num_threads(),
        "wall_seconds_per_simulated_second": wall / (sim.t - t_sim0),
        "simulated_time": sim.t - t_sim0, "wall_time_s": wall,
        "peak_rss_mb": peak / 2**20, "peak_rss_bytes_per_particle": peak / sim.state.n,
        "case_figures": case_figures(cfg, sim),
    }, indent=2))


if __name__ == "__main__":
    main()
