"""Whether a change of the code keeps every built-in case's behaviour: the state array by array.

    python benchmarks/same_state.py --save REF.npz    [--steps 50] [--cases a b ...]
    python benchmarks/same_state.py --compare REF.npz [--steps 50] [--cases a b ...]

Runs each built-in case from its set-up (relaxation included) for ``--steps`` steps of the run
loop, in memory, and stores every particle array (ordered by particle id) and the sweeps of each
step.  ``--compare`` runs the same with the code at hand and prints, per case and array, the
largest difference from the reference relative to the array's scale (max |a|, or 1 where that is
0), and beside it the round-off envelope: the same difference between two runs of the code at
hand, one of them with every liquid particle moved by one unit in the last place after the
set-up.  An iterative solve with a tolerance turns a last-place difference into another sweep
count, after which the states part, so over many steps a case may differ far above 1e-15 by
round-off alone; the envelope says how far.  A case passes where every array's difference is
within ``--rtol`` (default 1e-12) or within ten times its envelope; the exit status is 1 where
any case fails.  Run both sides with the same number of threads (NUMBA_NUM_THREADS).
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

import shizuku
from shizuku.run import Simulation
from shizuku.state import LIQUID

ARRAYS = ("x", "v", "rho", "p", "T", "enthalpy", "phase")


def run_case(name: str, steps: int, perturb: bool = False) -> dict[str, np.ndarray]:
    cfg = shizuku.load_case(name)
    sim = Simulation(cfg, None)
    sim.initialise()
    if perturb:
        liq = sim.state.phase == LIQUID
        sim.state.x[liq] = np.nextafter(sim.state.x[liq], np.inf)
    interval = cfg.case.output_interval
    sim.next_output = interval
    sweeps = []
    for _ in range(steps):
        sim.release_gates()
        sim.do_step(cfg.case.end_time)
        sweeps.append(sim.last_info.sweeps)
        if sim.t >= sim.next_output * (1 - 1e-12):
            while sim.next_output <= sim.t * (1 + 1e-12):
                sim.next_output += interval
            sim.write_output()
    s = sim.state
    order = np.argsort(s.id, kind="stable")
    out = {k: np.asarray(getattr(s, k))[order].astype(float) for k in ARRAYS}
    out["sweeps"] = np.asarray(sweeps, float)
    out["t"] = np.asarray([sim.t])
    return out


def difference(a: np.ndarray, ref: np.ndarray | None) -> float:
    """max |a - ref| / max |ref| (inf where the shapes differ)."""
    if ref is None or ref.shape != a.shape:
        return np.inf
    if not a.size:
        return 0.0
    scale = float(np.max(np.abs(ref))) or 1.0
    return float(np.max(np.abs(a - ref))) / scale


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    g = ap.add_mutually_exclusive_group(required=True)
    g.add_argument("--save", metavar="REF.npz")
    g.add_argument("--compare", metavar="REF.npz")
    ap.add_argument("--steps", type=int, default=50)
    ap.add_argument("--rtol", type=float, default=1e-12)
    ap.add_argument("--cases", nargs="*")
    a = ap.parse_args(argv)
    ref = dict(np.load(a.compare)) if a.compare else {}
    names = a.cases or sorted(shizuku.builtin_cases())
    saved, failed = {}, []
    for name in names:
        t0 = time.perf_counter()
        res = run_case(name, a.steps)
        line = [f"{name:20s} {time.perf_counter() - t0:6.1f} s"]
        if a.compare:
            env = run_case(name, a.steps, perturb=True)
            ok = True
            for k, arr in res.items():
                d, e = difference(arr, ref.get(f"{name}/{k}")), difference(env[k], arr)
                ok &= d <= max(a.rtol, 10.0 * e)
                line.append(f"{k} {d:.0e}/{e:.0e}")
            line.append("same" if ok else "DIFFERENT")
            if not ok:
                failed.append(name)
        for k, arr in res.items():
            saved[f"{name}/{k}"] = arr
        print("  ".join(line), flush=True)
    if a.save:
        np.savez_compressed(a.save, **saved)
        return 0
    print(f"{len(names) - len(failed)} of {len(names)} cases the same to round-off over {a.steps} steps"
          + (f"; different: {', '.join(failed)}" if failed else "") + " (difference/envelope per array)")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
