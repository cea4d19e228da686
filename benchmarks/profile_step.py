"""Per-stage wall time of shizuku's time step on a real case.

    python benchmarks/profile_step.py droplet-collision [--from-time 0.06] [--steps 30]

Runs the case (no output) to ``--from-time`` (or continues a run from its checkpoint with
``--resume DIR``), then times ``--steps`` steps with the run loop's own stage timer
(``Simulation.stage_times``: the stages of ``step.PIPELINE`` and the loop's time-step choice,
neighbour rebuild and checks).  Prints ms per step for each stage and the step's total; the
difference is what no stage holds (the loop's bookkeeping).  Wall times vary by ~10 % run to run
on a 2-core machine: compare runs made one after the other.
"""

from __future__ import annotations

import argparse
import time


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
    sim.stage_times = {}
    sw0 = sim.stats.sweeps_total
    t0 = time.perf_counter()
    for _ in range(args.steps):
        sim.do_step(end)
    total = time.perf_counter() - t0
    n = args.steps
    print(f"{cfg.case.name}: {n} steps from t = {sim.t:.4g} s, {sim.n_active} active particles, "
          f"{(sim.stats.sweeps_total - sw0) / n:.2f} sweeps per step")
    print(f"{'stage':34s} {'ms/step':>8s}")
    print(f"{'whole step':34s} {1e3 * total / n:8.2f}")
    for label, t in sim.stage_times.items():
        print(f"{label:34s} {1e3 * t / n:8.2f}")
    print(f"{'(not in a stage)':34s} {1e3 * (total - sum(sim.stage_times.values())) / n:8.2f}")
    cleanup()


if __name__ == "__main__":
    main()
