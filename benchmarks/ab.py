"""Two versions of shizuku on the same case, interleaved: stepping time and its ratio.

    python benchmarks/ab.py --a OLD/src --b src droplet-collision --end-time 2 [--repeats 2] [--set k=v ...]

Runs the case in memory (no output) to ``--end-time`` with the package found at ``--a`` and at
``--b`` (each a folder holding the ``shizuku`` package, put first on PYTHONPATH), alternately
A B A B ..., each in a fresh process with a warm numba cache (one short run of each first
compiles its kernels), and prints the wall seconds of the stepping (summary.json
``wall_time_s``), the steps and sweeps, and the ratio B / A of each pair of runs and of the best
of each.  A check out of an earlier commit makes --a: ``git worktree add /tmp/old COMMIT``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

RUN = """
import json, sys
import shizuku
cfg = shizuku.load_case(sys.argv[1], overrides=json.loads(sys.argv[2]))
res = shizuku.run(cfg, end_time=float(sys.argv[3]))
s = res.summary
print(json.dumps({"wall": s["wall_time_s"], "steps": s["steps"], "sweeps": s["iterations_mean"],
                  "file": shizuku.__file__}))
"""


def run(src: str, case: str, overrides: list[str], end_time: float, threads: int) -> dict:
    env = dict(os.environ, PYTHONPATH=str(Path(src).resolve()), NUMBA_NUM_THREADS=str(threads))
    p = subprocess.run([sys.executable, "-c", RUN, case, json.dumps(overrides), str(end_time)], env=env,
                       capture_output=True, text=True)
    lines = [line for line in p.stdout.splitlines() if line.startswith("{")]
    if p.returncode != 0 or not lines:
        raise SystemExit(f"run with {src} failed:\n{p.stderr[-2000:]}")
    return json.loads(lines[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("case")
    ap.add_argument("--a", required=True, help="folder holding the reference version's shizuku package")
    ap.add_argument("--b", required=True, help="folder holding the version measured against it")
    ap.add_argument("--end-time", type=float, required=True, help="simulated time of each run [s]")
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--set", nargs="+", action="extend", default=[], help="config overrides key=value")
    args = ap.parse_args()
    for src in (args.a, args.b):   # compile (or load) each version's kernels
        run(src, args.case, args.set, min(args.end_time, 1e-4), args.threads)
    best = {"a": None, "b": None}
    for rep in range(args.repeats):
        pair = {}
        for key in ("a", "b"):
            r = run(getattr(args, key), args.case, args.set, args.end_time, args.threads)
            pair[key] = r
            if best[key] is None or r["wall"] < best[key]["wall"]:
                best[key] = r
            print(f"run {rep + 1} {key.upper()}: {r['wall']:8.2f} s stepping, {r['steps']} steps, "
                  f"{r['sweeps']:.2f} sweeps per step  ({r['file']})", flush=True)
        print(f"run {rep + 1} B / A: {pair['b']['wall'] / pair['a']['wall']:.3f}", flush=True)
    print(f"best B / A: {best['b']['wall'] / best['a']['wall']:.3f} ({args.case}, {args.end_time:g} s, "
          f"{args.threads} threads, {args.repeats} interleaved pairs)")


if __name__ == "__main__":
    main()
