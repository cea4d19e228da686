"""Sweeps per step of position-correction settings replayed on the same states.

    python benchmarks/replay_correction.py droplet-collision --warm 300 --steps 150 \\
        --variant none:0.5 --variant none:0.45 --variant chebyshev:0.45:0.8

Runs the case (its own settings, or ``--set`` overrides) for ``--warm`` steps (or continues a run
from its checkpoint with ``--resume DIR``, on a copy: nothing is written there), then for each of
the next ``--steps`` steps hands the correction's inputs, copied, to every ``--variant``
(``acceleration:relaxation[:spectral_radius]``, e.g. ``chebyshev:0.45:0.8``) before the step's own
correction runs. Every variant starts from the same positions, pressures and lists, so the sweep
counts compare the settings on identical problems; the trajectory is the case's own. Prints the
mean sweeps per step and the steps at the cap for each variant and for the case's own setting.
"""

from __future__ import annotations

import argparse

import numpy as np

def parse_variant(text: str) -> dict:
    parts = text.split(":")
    if len(parts) not in (2, 3):
        raise SystemExit(f"--variant {text!r}: expected acceleration:relaxation[:spectral_radius]")
    from shizuku.config import SolverSection
    v = {"acceleration": parts[0], "omega": float(parts[1])}
    v["spectral_radius"] = float(parts[2]) if len(parts) == 3 else SolverSection.model_fields["spectral_radius"].default
    return v


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("case", help="built-in case name or TOML file (ignored with --resume)")
    ap.add_argument("--resume", default=None, help="a run folder: start from its checkpoint (copied) instead")
    ap.add_argument("--warm", type=int, default=0, help="steps run before the replayed ones")
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--variant", action="append", default=[], help="acceleration:relaxation[:spectral_radius]")
    ap.add_argument("--set", action="append", default=[], help="config override key=value (repeatable)")
    args = ap.parse_args()
    variants = [parse_variant(v) for v in args.variant]

    from shizuku.physics import pressure_correction as pc
    from _start import start_simulation
    cfg, sim, cleanup = start_simulation(args.case, args.resume, args.set)
    for _ in range(args.warm):
        sim.do_step(1e9)

    own = pc.correct_positions
    sweeps = np.zeros(len(variants) + 1)
    capped = np.zeros(len(variants) + 1, int)

    def replay(F, full, S, K, sv, ws, dt, omega, cut=None, drift=np.inf):
        for j, v in enumerate(variants):
            radius = v["spectral_radius"] if pc.ACCELERATIONS[v["acceleration"]] else 0.0
            Fc = F._replace(x=F.x.copy(), rho=F.rho.copy(), p=F.p.copy())
            wc = pc.Scratch(*(a.copy() for a in ws))._replace(prev=np.zeros_like(ws.prev))
            r = own(Fc, full, S, K, sv._replace(radius=radius), wc, dt, v["omega"], cut=cut, drift=drift)
            sweeps[j] += r[0]
            capped[j] += not r[2]
        r = own(F, full, S, K, sv, ws, dt, omega, cut=cut, drift=drift)
        sweeps[-1] += r[0]
        capped[-1] += not r[2]
        return r

    t0 = sim.t
    pc.correct_positions = replay
    try:
        for _ in range(args.steps):
            sim.do_step(1e9)
    finally:
        pc.correct_positions = own
        cleanup()
    s = cfg.solver
    labels = [f"{v['acceleration']} omega {v['omega']:g}" + (f" radius {v['spectral_radius']:g}"
              if v["acceleration"] != "none" else "") for v in variants]
    labels.append(f"case's own: {s.acceleration} omega {s.relaxation:g}"
                  + (f" radius {s.spectral_radius:g}" if s.acceleration != "none" else ""))
    print(f"{cfg.case.name}: {args.steps} steps replayed from t = {t0:.4g} s "
          f"(after {args.warm} warm-up steps)")
    for lab, sw, c in zip(labels, sweeps, capped):
        print(f"  {lab:48s} {sw / args.steps:7.2f} sweeps per step, {c} at the cap")


if __name__ == "__main__":
    main()
