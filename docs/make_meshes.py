"""Write the triangle meshes that built-in cases read (src/shizuku/cases/*.stl), in millimetres.

    python docs/make_meshes.py

dome.stl: a spherical cap of radius 3 mm and height 1 mm, its top at the origin, closed by a flat
base at z = -1 mm (drop-on-dome).  Built from rings of vertices in numpy and written with trimesh
(the mesh extra), which also checks that it is closed.

nozzle.stl: a tube 1 mm long, bore radius 0.35 mm, outer radius 0.65 mm, its axis along z through
the origin, centred on z = 0 (nozzle-bead: the inlet's buffer runs inside its bore).  trimesh's
``creation.annulus``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

CASES = Path(__file__).resolve().parents[1] / "src" / "shizuku" / "cases"


def spherical_cap(radius: float, height: float, rings: int = 20, sectors: int = 96):
    """(vertices, faces) of a closed cap: the sphere's surface above z = -height (the top at 0)
    and the disc that closes it, outward-facing triangles."""
    theta_max = math.acos((radius - height) / radius)
    verts = [(0.0, 0.0, 0.0)]
    for i in range(1, rings + 1):
        th = theta_max * i / rings
        for j in range(sectors):
            ph = 2 * math.pi * j / sectors
            verts.append((radius * math.sin(th) * math.cos(ph), radius * math.sin(th) * math.sin(ph),
                          radius * math.cos(th) - radius))
    verts.append((0.0, 0.0, -height))   # the base's centre
    ring = lambda i, j: 1 + (i - 1) * sectors + j % sectors   # noqa: E731
    faces = [(0, ring(1, j), ring(1, j + 1)) for j in range(sectors)]
    for i in range(1, rings):
        for j in range(sectors):
            a, b, c, d = ring(i, j), ring(i + 1, j), ring(i + 1, j + 1), ring(i, j + 1)
            faces += [(a, b, c), (a, c, d)]
    base = len(verts) - 1
    faces += [(base, ring(rings, j + 1), ring(rings, j)) for j in range(sectors)]
    return np.array(verts), np.array(faces)


def main() -> None:
    import trimesh

    v, f = spherical_cap(3.0, 1.0)
    m = trimesh.Trimesh(v, f, process=True)
    assert m.is_watertight and m.volume > 0, "the dome is not a closed, outward-facing surface"
    m.export(CASES / "dome.stl")
    print(CASES / "dome.stl", len(m.faces), "triangles, volume", round(m.volume, 4), "mm^3")
    tube = trimesh.creation.annulus(r_min=0.35, r_max=0.65, height=1.0, sections=64)
    assert tube.is_watertight and tube.volume > 0, "the nozzle is not a closed, outward-facing surface"
    tube.export(CASES / "nozzle.stl")
    print(CASES / "nozzle.stl", len(tube.faces), "triangles, volume", round(tube.volume, 4), "mm^3")


if __name__ == "__main__":
    main()
