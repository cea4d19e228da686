"""Did any liquid end up inside a wall?  Checks a finished run's frames, not the run's own guard.

    shizuku run film-grooves --out RUN
    python benchmarks/walls_check.py RUN [--json OUT.json]

For every frame in RUN/particles.pvd, the liquid particles (``Phase`` 0) are tested against each
wall of the run's resolved case (RUN/config.toml): a box wall or plane by its own solid test
(``inside``, exact for those shapes), a mesh wall by libigl's signed distance to the mesh itself
(not the depth grid the run queries, so the check is independent of the guard's own geometry).
Prints per frame the particles inside each wall and the deepest of them [dx], then the run's
wall-guard figures from summary.json (moves in all, per step) and its mass change.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np


def _mesh_depth(wall, x: np.ndarray) -> np.ndarray:
    """Depth [m] of the points x into a MeshWall's solid (negative outside), from the mesh."""
    from shizuku import mesh

    local = (x - wall.shift) @ wall.R if wall.local else x
    return wall.sign * mesh.signed_distance(local, wall.v, wall.f)


def check(run: Path) -> dict:
    import meshio

    from shizuku import geometry, mesh
    from shizuku.config import load_case
    from shizuku.io.vtk import read_pvd

    cfg = load_case(run / "config.toml")
    walls = geometry.build_walls(cfg)
    dx = cfg.numerics.dx
    rows = []
    for t, name in read_pvd(run / "particles.pvd"):
        frame = meshio.read(run / name)
        liquid = np.asarray(frame.point_data["Phase"]).ravel() == 0
        x = np.asarray(frame.points, float)[liquid]
        row = {"time": t, "n_liquid": int(x.shape[0]), "walls": []}
        for k, w in enumerate(walls):
            if isinstance(w, mesh.MeshWall):
                d = _mesh_depth(w, x)
                inside = d > 0.0
                deepest = float(d[inside].max() / dx) if inside.any() else 0.0
            else:
                inside = w.inside(x, t)
                deepest = float("nan")
            row["walls"].append({"wall": k, "kind": type(w).__name__, "inside": int(inside.sum()),
                                 "deepest_dx": deepest})
        rows.append(row)
    summary = json.loads((run / "summary.json").read_text())
    steps = max(int(summary.get("steps", 0)), 1)
    return {"run": str(run), "frames": rows,
            "wall_guard_corrections": summary.get("wall_guard_corrections"),
            "guard_moves_per_step": summary.get("wall_guard_corrections", 0) / steps,
            "steps": summary.get("steps"), "mass_change": summary.get("mass_change"),
            "particles_removed": summary.get("particles_removed")}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--json", type=Path, help="also write the figures to this file")
    a = ap.parse_args(argv)
    r = check(a.run)
    print(f"{'time [s]':>9} {'liquid':>7}  inside each wall (deepest, in dx; box walls: their own test)")
    for row in r["frames"]:
        cells = "  ".join(f"#{w['wall']} {w['kind']}: {w['inside']}"
                          + (f" ({w['deepest_dx']:.3f})" if np.isfinite(w["deepest_dx"]) and w["inside"] else "")
                          for w in row["walls"])
        print(f"{row['time']:9.4g} {row['n_liquid']:7d}  {cells}")
    total = sum(w["inside"] for row in r["frames"] for w in row["walls"])
    print(f"liquid particles inside a wall over all frames: {total}")
    print(f"wall guard: {r['wall_guard_corrections']} moves in {r['steps']} steps "
          f"({r['guard_moves_per_step']:.1f} per step); particles removed {r['particles_removed']}, "
          f"mass change {r['mass_change']:.3g}")
    if a.json:
        a.json.write_text(json.dumps(r, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
