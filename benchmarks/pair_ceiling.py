"""How close the position correction's pair loops come to a tuned pair loop, in the same run.

    python benchmarks/pair_ceiling.py [--dx 0.05] [--repeats 20] [--rounds 5]

Builds the dam-break state of ``compare.py`` (8000 liquid particles at dx = 0.05 m), then times
on the same neighbour lists:

* ``ceiling`` — the leanest useful pair loop: rho_a = sum_b m_b W(r_ab) over the CSR lists of
  the liquid particles (numba, parallel over an index list as the passes, fastmath), nothing else;
* ``density pass`` — the correction's fused density + convergence + pressure-increment pass, as
  in every sweep after the first of a step (the Jacobi diagonal kept), and ``with diagonal`` as in
  the first sweep (the diagonal formed in the same loop; timed with the step's marking of the
  liquid beside walls it reads, walls.liquid_beside_walls, from the lists' wall rows);
* ``shift pass`` — the correction's pressure-gradient displacement pass.

Prints list entries per second for each and the ratio to the ceiling,
for 1 and 2 threads.
"""

from __future__ import annotations

import argparse
import json
import time

import numba
import numpy as np
from numba import njit, prange

import shizuku
from compare import BOX, COLUMN
from shizuku.kernels import pair_vector, w
from shizuku.physics import pressure_correction as pc
from shizuku.physics import walls
from shizuku.records import fields, pairs
from shizuku.run import Simulation


@njit(parallel=True, fastmath=True, cache=True)
def ceiling_density(x, m, start, nbr, idx, h, sigma, box, out):
    # (no test of the distance: kernels.w is 0 beyond the support without a branch)
    for i in prange(idx.shape[0]):
        a = idx[i]
        s = 0.0
        for k in range(start[a], start[a + 1]):
            b = nbr[k]
            dx, dy, dz = pair_vector(x, x, a, b, box)
            s += m[b] * w(np.sqrt(dx * dx + dy * dy + dz * dz), h, sigma)
        out[a] = s


def fresh_pass(s, nl, par, ws, p) -> None:
    """The density pass that forms the Jacobi diagonal, with the step's marking of the liquid
    beside walls (walls.liquid_beside_walls, whose rows skip the liquid/wall split) counted in:
    that marking serves this pass alone."""
    walls.liquid_beside_walls(s.phase, nl.start, nl.nbr, ws.near_walls, ws.beside_walls, nl.wall_rows)
    pc.density_and_increment(fields(s)._replace(p=p), pairs(nl), ws.sets(), par.kernel, par.solver, ws.correction(),
                             1e-6, 0.5, True)


def timed_interleaved(fns: dict, repeats: int, rounds: int) -> dict:
    """Seconds per call of each function: the best over ``rounds`` blocks of ``repeats`` calls,
    the functions' blocks interleaved (A B C A B C ...), so that a slow spell of this shared
    machine hits all of them alike (single blocks of 20 calls, one function after the other,
    gave 2-thread ratios that differed by up to 0.16 between two runs of the same code)."""
    for fn in fns.values():
        fn()
    best = {k: np.inf for k in fns}
    for _ in range(rounds):
        for k, fn in fns.items():
            t0 = time.perf_counter()
            for _ in range(repeats):
                fn()
            best[k] = min(best[k], (time.perf_counter() - t0) / repeats)
    return best


def dam_state(dx: float):
    """compare.py's dam break at spacing ``dx`` after three steps: (state, params, lists, workspace)."""
    cfg = shizuku.load_case("dam-break", overrides={"numerics.dx": dx, "body.0.hi": list(COLUMN),
                                                    "wall.0.hi": list(BOX)})
    sim = Simulation(cfg, None)
    sim.initialise()
    sim.next_output = 1e9
    for _ in range(3):
        sim.do_step(1.0)
    return sim.state, sim.par, sim.nl, sim.ws


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dx", type=float, default=0.05)
    ap.add_argument("--repeats", type=int, default=20, help="calls per timed block")
    ap.add_argument("--rounds", type=int, default=5, help="interleaved blocks per loop; the best block counts")
    args = ap.parse_args()
    s, par, nl, ws = dam_state(args.dx)
    entries = int(nl.nbr.size)
    liq = ws.liquid
    liquid_entries = int((nl.start[liq + 1] - nl.start[liq]).sum())   # the lists all three loops walk
    out = np.zeros(s.n)
    p = s.p.copy()
    res = {"particles": int((s.phase == 0).sum()), "list_entries": entries, "liquid_list_entries": liquid_entries,
           "threads": {}}
    K = par.kernel
    for th in (1, 2):
        numba.set_num_threads(th)
        p_shift = p.copy()
        P, S, corr = pairs(nl), ws.sets(), ws.correction()
        F, F_shift = fields(s)._replace(p=p), fields(s)._replace(p=p_shift)
        best = timed_interleaved({
            "ceiling": lambda: ceiling_density(s.x, s.m, nl.start, nl.nbr, liq, K.h, K.sigma, K.box, out),
            "density": lambda: pc.density_and_increment(F, P, S, K, par.solver, corr, 1e-6, 0.5, False),
            "fresh": lambda: fresh_pass(s, nl, par, ws, p),
            "shift": lambda: pc.shift(F_shift, P, S, K, par.rho0, 1e-6, corr),
        }, args.repeats, args.rounds)
        t_ceil, t_dens, t_fresh, t_shift = best["ceiling"], best["density"], best["fresh"], best["shift"]
        res["threads"][th] = {
            "ceiling_entries_per_s": liquid_entries / t_ceil, "density_pass_entries_per_s": liquid_entries / t_dens,
            "shift_pass_entries_per_s": liquid_entries / t_shift,
            "density_pass_with_diagonal_entries_per_s": liquid_entries / t_fresh,
            "density_pass_vs_ceiling": t_ceil / t_dens, "shift_pass_vs_ceiling": t_ceil / t_shift,
            "density_pass_with_diagonal_vs_ceiling": t_ceil / t_fresh,
            "ms": {"ceiling": 1e3 * t_ceil, "density": 1e3 * t_dens, "density_with_diagonal": 1e3 * t_fresh,
                   "shift": 1e3 * t_shift}}
    print(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()
