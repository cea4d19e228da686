"""Write the triangle meshes that built-in cases read (src/shizuku/cases/*.stl), in millimetres.

    python docs/make_meshes.py

dome.stl: a spherical cap of radius 3 mm and height 1 mm, its top at the origin, closed by a flat
base at z = -1 mm (drop-on-dome).  Built from rings of vertices in numpy and written with trimesh
(the mesh extra), which also checks that it is closed.

grooved-slope.stl: the film case's slope, 400 mm long (x) and 120 mm wide (y), its top at z = 0,
cut by 30 grooves along x, 2 mm wide and 1 mm deep at a 4 mm pitch, on a 3 mm slab
(film-grooves; the case tilts it by 19.5 deg).  The cross-section, a comb, is extruded along x:
the side faces are quads between its two ends, each end cap is the comb cut into its ridges and
the slab beneath them.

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


def grooved_slab(length: float, width: float, thickness: float, pitch: float, groove: float, depth: float):
    """(vertices, faces) of a slab [0, length] x [-width/2, width/2] x [-thickness, 0] whose top is
    cut by grooves along x, ``groove`` wide and ``depth`` deep, one centred in each ``pitch`` of
    the width; closed, by extruding its comb-shaped cross-section along x."""
    n = int(round(width / pitch))
    y0, w2 = -width / 2, width / 2
    top = [(w2, 0.0)]
    for k in range(n - 1, -1, -1):             # from +y to -y
        a = y0 + k * pitch
        gl, gh = a + (pitch - groove) / 2, a + (pitch + groove) / 2
        top += [(gh, 0.0), (gh, -depth), (gl, -depth), (gl, 0.0)]
    top += [(y0, 0.0)]
    profile = [(y0, -thickness), (w2, -thickness), (w2, -depth)] + top + [(y0, -depth)]
    at = {q: i for i, q in enumerate(profile)}
    m = len(profile)
    verts = [(0.0, y, z) for y, z in profile] + [(length, y, z) for y, z in profile]
    faces = []
    for i in range(m):                          # the sides: a quad per edge of the cross-section
        j = (i + 1) % m
        faces += [(i, j, m + j), (i, m + j, m + i)]
    # an end cap: the slab under the ridges, a fan from its bottom corner over the points of
    # z = -depth (+y to -y), and each ridge a rectangle above that line
    line = sorted((q for q in profile if q[1] == -depth), key=lambda q: -q[0])
    cap = [(at[profile[0]], at[profile[1]], at[line[0]])]
    cap += [(at[profile[0]], at[line[k]], at[line[k + 1]]) for k in range(len(line) - 1)]
    ridge_tops = [(top[k], top[k + 1]) for k in range(len(top) - 1) if top[k][1] == 0.0 == top[k + 1][1]]
    for (ya, _), (yb, _) in ridge_tops:
        a0, b0, ad, bd = at[(ya, 0.0)], at[(yb, 0.0)], at[(ya, -depth)], at[(yb, -depth)]
        cap += [(ad, a0, b0), (ad, b0, bd)]
    faces += cap + [(m + a, m + c, m + b) for a, b, c in cap]
    return np.array(verts), np.array(faces)


def main() -> None:
    import trimesh

    v, f = spherical_cap(3.0, 1.0)
    m = trimesh.Trimesh(v, f, process=True)
    assert m.is_watertight and m.volume > 0, "the dome is not a closed, outward-facing surface"
    m.export(CASES / "dome.stl")
    print(CASES / "dome.stl", len(m.faces), "triangles, volume", round(m.volume, 4), "mm^3")
    v, f = grooved_slab(400.0, 120.0, 3.0, 4.0, 2.0, 1.0)
    slope = trimesh.Trimesh(v, f, process=True)
    slope.fix_normals()
    assert slope.is_watertight and slope.volume > 0, "the grooved slope is not a closed surface"
    assert abs(slope.volume - 400.0 * (120.0 * 3.0 - 30 * 2.0 * 1.0)) < 1e-6, slope.volume
    slope.export(CASES / "grooved-slope.stl")
    print(CASES / "grooved-slope.stl", len(slope.faces), "triangles, volume", round(slope.volume, 4), "mm^3")
    tube = trimesh.creation.annulus(r_min=0.35, r_max=0.65, height=1.0, sections=64)
    assert tube.is_watertight and tube.volume > 0, "the nozzle is not a closed, outward-facing surface"
    tube.export(CASES / "nozzle.stl")
    print(CASES / "nozzle.stl", len(tube.faces), "triangles, volume", round(tube.volume, 4), "mm^3")


if __name__ == "__main__":
    main()
