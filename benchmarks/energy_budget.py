"""Kinetic-energy budget of the time step, stage by stage, continued from a run's checkpoint.

    python benchmarks/energy_budget.py RUN_DIR [--steps N]

RUN_DIR holds ``config.toml`` and ``checkpoint.h5`` (any finished or interrupted run); it is
copied to a scratch folder first, so the run itself is left untouched.  For N steps the script
records the change of the liquid's kinetic energy made by each velocity-changing stage of
``step.PIPELINE``: the warm-start pressure predictor (the previous step's pressure gradient), the
surface-tension force, the viscous term, and the velocity update from the position correction.
Each change is split into the part carried by the best-fitting linear velocity field
v = v_cm + L (r - r_cm) (mass-weighted least squares; for a free drop this is its l = 2 shape
oscillation and any rigid rotation) and the residual (particle-scale motion, the spurious
currents): the two parts of the kinetic energy are orthogonal, so they add up exactly.
With ``--area`` it also prints every 50 steps the linear part of the kinetic energy and the
surface energy gamma A (A: area of the colour function's level 1/2), whose sum is the energy of
the shape oscillation.

It prints plain text; nothing here is timed.
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
from pathlib import Path

import numpy as np

from shizuku import step as step_module
from shizuku.analysis import colour_grid, level_set_area
from shizuku.config import load_case
from shizuku.run import Simulation
from shizuku.state import LIQUID


def kinetic_parts(s) -> np.ndarray:
    """(linear, residual) kinetic energy [J] of the liquid about its centre of mass."""
    liq = s.phase == LIQUID
    m = s.m[liq][:, None]
    mt = float(m.sum())
    r = s.x[liq] - (m * s.x[liq]).sum(axis=0) / mt
    u = s.v[liq] - (m * s.v[liq]).sum(axis=0) / mt
    L = ((m * u).T @ r) @ np.linalg.inv((m * r).T @ r)
    lin = r @ L.T
    return np.array([0.5 * float((m * lin ** 2).sum()), 0.5 * float((m * (u - lin) ** 2).sum())])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--steps", type=int, default=600)
    ap.add_argument("--area", action="store_true", help="also print the shape-oscillation energy every 50 steps")
    a = ap.parse_args()
    scratch = Path(tempfile.mkdtemp(prefix="shizuku-budget-")) / "run"
    shutil.copytree(a.run_dir, scratch, ignore=shutil.ignore_patterns("frames"))
    cfg = load_case(scratch / "config.toml")
    sim = Simulation(cfg, scratch)
    sim.restore()
    sim.next_output = np.inf
    changes: dict[str, list] = {}

    def recorded(name, stage):
        def wrapper(st):
            before = kinetic_parts(sim.state)
            stage(st)
            changes.setdefault(name, []).append(kinetic_parts(sim.state) - before)
        return wrapper

    # the velocity-changing stages of the step's pipeline (step.PIPELINE, read by step.advance at
    # each call), each wrapped to record the kinetic energy it adds
    changing = ("pressure predictor", "surface tension", "viscous term", "velocity update")
    step_module.PIPELINE = tuple((name, recorded(name, stage) if name in changing else stage)
                                 for name, stage in step_module.PIPELINE)

    t0 = sim.t
    ke0 = kinetic_parts(sim.state)
    sweeps = []
    surface0 = None
    if a.area:
        print("t [s]   KE linear [J]   gamma (A - A_first) [J]")
    for i in range(a.steps):
        if a.area and i % 50 == 0:
            c, g = colour_grid(sim.state.x[sim.state.phase == LIQUID], cfg.numerics.dx, cfg.numerics.h_over_dx)
            surface = cfg.surface_tension.coefficient * level_set_area(c, g)
            surface0 = surface if surface0 is None else surface0
            print(f"{sim.t:.4f}  {kinetic_parts(sim.state)[0]:.4e}  {surface - surface0:+.4e}")
        sim.do_step(np.inf)
        sweeps.append(sim.last_info.sweeps)
    ke1 = kinetic_parts(sim.state)
    print(f"{a.run_dir}: t = {t0:.4f} -> {sim.t:.4f} s, {a.steps} steps, {np.mean(sweeps):.1f} sweeps per step")
    print(f"kinetic energy [J]: linear {ke0[0]:.3e} -> {ke1[0]:.3e}, residual {ke0[1]:.3e} -> {ke1[1]:.3e}")
    print(f"{'stage':22s} {'linear [J]':>12s} {'residual [J]':>13s}")
    total = np.zeros(2)
    for key, vals in changes.items():
        d = np.sum(vals[: a.steps], axis=0)
        total += d
        print(f"{key:22s} {d[0]:+12.3e} {d[1]:+13.3e}")
    print(f"{'sum of the stages':22s} {total[0]:+12.3e} {total[1]:+13.3e}")
    print(f"{'change':22s} {ke1[0] - ke0[0]:+12.3e} {ke1[1] - ke0[1]:+13.3e}   (shifting moves particles: the split moves a little)")
    shutil.rmtree(scratch.parent, ignore_errors=True)


if __name__ == "__main__":
    main()
