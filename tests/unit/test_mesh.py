"""Walls and bodies from triangle meshes (mesh.py) against the analytic shapes they approximate,
and the one-paragraph errors of bad mesh files."""

from __future__ import annotations

import numpy as np
import pytest

trimesh = pytest.importorskip("trimesh")
pytest.importorskip("igl")

from shizuku import geometry  # noqa: E402
from shizuku.config import config_from_tree  # noqa: E402

DX = 2e-4


@pytest.fixture(scope="module")
def meshes(tmp_path_factory):
    d = tmp_path_factory.mktemp("meshes")
    trimesh.creation.box(extents=(4.0, 4.0, 4.0)).apply_translation((2.0, 2.0, 2.0)).export(d / "cube_mm.stl")
    trimesh.creation.icosphere(subdivisions=5, radius=1.0).export(d / "sphere_mm.obj")
    trimesh.creation.icosphere(subdivisions=5, radius=1.0).export(d / "sphere_mm.ply")
    open_box = trimesh.creation.box(extents=(4.0, 4.0, 4.0))
    open_box.update_faces(np.arange(len(open_box.faces)) > 1)   # one face gone: not closed
    open_box.export(d / "open_mm.stl")
    (d / "garbage.stl").write_bytes(b"solid x\nfacet normal nonsense\n" + bytes(range(256)))
    return d


def _cfg(body=None, wall=None, **sections):
    tree = {"case": {"name": "m"}, "numerics": {"dx": DX},
            "body": body or [{"shape": "box", "lo": [0.0, 0.0, 0.0], "hi": [4e-3, 4e-3, 2e-3]}], **sections}
    if wall is not None:
        tree["wall"] = wall
    return config_from_tree(tree, "test")


def _keys(p, dx=DX):
    return {tuple(k) for k in np.round(p / dx * 2).astype(np.int64)}


def test_box_mesh_body_is_the_lattice_box(meshes):
    cfg = _cfg(body=[{"shape": "mesh", "file": str(meshes / "cube_mm.stl"), "scale": 1e-3}])
    p = geometry.body_points(cfg.body[0], DX)
    q = geometry.lattice_box((0, 0, 0), (4e-3, 4e-3, 4e-3), DX)
    assert p.shape == q.shape and _keys(p) == _keys(q)


@pytest.mark.parametrize("name", ["sphere_mm.obj", "sphere_mm.ply"])
def test_sphere_mesh_body_is_the_lattice_sphere(meshes, name):
    """OBJ and PLY alike: within 1 % of the analytic sphere's lattice count, the same points where
    the lattices agree (the same cell centres: the sphere is centred on a lattice corner)."""
    dx = 1e-4
    cfg = _cfg(body=[{"shape": "mesh", "file": str(meshes / name), "scale": 1e-3}], numerics={"dx": dx})
    p = geometry.body_points(cfg.body[0], dx)
    q = geometry.lattice_sphere((0, 0, 0), 1e-3, dx)
    assert abs(p.shape[0] / q.shape[0] - 1) < 0.01, (p.shape, q.shape)
    common = _keys(p, dx) & _keys(q, dx)
    assert len(common) > 0.99 * q.shape[0]


def test_transform_scale_rotate_translate(meshes):
    base = {"shape": "mesh", "file": str(meshes / "cube_mm.stl"), "scale": 1e-3}
    p0 = geometry.body_points(_cfg(body=[base]).body[0], DX)
    moved = dict(base, rotate_deg=[0.0, 0.0, 90.0], translate=[1e-3, 0.0, 0.0])
    p1 = geometry.body_points(_cfg(body=[moved]).body[0], DX)
    # 90 deg about z maps [0, 4] x [0, 4] onto [-4, 0] x [0, 4]; then +1 mm in x
    q = geometry.lattice_box((-3e-3, 0.0, 0.0), (1e-3, 4e-3, 4e-3), DX)
    assert p1.shape == p0.shape and _keys(p1) == _keys(q)


def test_box_mesh_container_is_the_box_wall(meshes):
    box = _cfg(wall=[{"shape": "box", "lo": [0, 0, 0], "hi": [4e-3, 4e-3, 4e-3]}])
    mesh = _cfg(wall=[{"shape": "mesh", "file": str(meshes / "cube_mm.stl"), "scale": 1e-3,
                       "liquid_side": "inside"}])
    wb, wm = geometry.build_walls(box)[0], geometry.build_walls(mesh)[0]
    pb, pm = wb.particles()[0], wm.particles()[0]
    assert pb.shape == pm.shape and _keys(pb) == _keys(pm)
    # the guard's queries agree with the box's in the inside and the face slabs of the shell,
    # away from the faces: the depth is interpolated from a grid at dx, which rounds a sharp edge
    # within a quarter dx (liquid particles keep half a dx from a wall); beyond the shell the
    # mesh still takes a point back in, the box lets it go
    rng = np.random.default_rng(3)
    x = rng.uniform(-1e-3, 5e-3, size=(20000, 3))
    lo, hi, th = 0.0, 4e-3, box.wall_layers * DX
    excess = np.maximum(lo - x, x - hi)   # per axis, how far beyond the inside box
    far = ((excess > 0).sum(axis=1) <= 1) & (excess.max(axis=1) < th - 0.3 * DX)
    far &= np.abs(excess).min(axis=1) > 0.3 * DX
    assert far.sum() > 5000
    assert np.array_equal(wb.inside(x, 0.0)[far], wm.inside(x, 0.0)[far])
    # exits: out of the wall to the liquid's side, as far as the box's exit into its inside
    ins = np.flatnonzero(wm.inside(x, 0.0) & far)
    cand, dist = wm.exits(x[ins])
    out = cand[0]
    assert not wm.inside(out, 0.0).any() and np.all((out > lo) & (out < hi))
    _, db = wb.exits(x[ins])
    worst = np.abs(dist[0] - db[0]) / DX
    # (exact on the faces; within a tenth of dx where the rounded edge bends the path)
    assert np.mean(worst < 1e-3) > 0.95 and worst.max() < 0.1, (np.sort(worst)[-10:], np.mean(worst < 1e-3))


def test_sphere_obstacle_wall(meshes):
    """Liquid outside a sphere: the wall is the sphere's skin, ``layers`` lattice steps deep,
    within 1 % of the analytic construction's count."""
    dx = 1e-4
    cfg = _cfg(body=[{"shape": "box", "lo": [1.5e-3, -1e-3, -1e-3], "hi": [2.5e-3, 1e-3, 1e-3]}],
               wall=[{"shape": "mesh", "file": str(meshes / "sphere_mm.obj"), "scale": 1e-3}], numerics={"dx": dx})
    w = geometry.build_walls(cfg)[0]
    p = w.particles()[0]
    r = np.linalg.norm(p, axis=1)
    layers = cfg.wall_layers
    assert r.max() < 1e-3 and r.min() > 1e-3 - (layers + 1) * np.sqrt(3) * dx
    # analytic: lattice points inside r < R with a point outside within `layers` steps per axis
    from shizuku.mesh import dilate, global_axes

    axes = global_axes((-1.5e-3,) * 3, (1.5e-3,) * 3, dx)
    X, Y, Z = np.meshgrid(*axes, indexing="ij")
    solid = X ** 2 + Y ** 2 + Z ** 2 < 1e-6
    ref = solid & dilate(~solid, layers)
    assert abs(p.shape[0] / ref.sum() - 1) < 0.01
    x = np.array([[0.0, 0.0, 0.99e-3], [0.0, 0.0, 1.05e-3], [0.0, 0.0, 0.0]])
    assert list(w.inside(x, 0.0)) == [True, False, True]
    out = w.exits(x[:1])[0][0]
    assert abs(np.linalg.norm(out) - 1e-3) < 0.01 * dx and not w.inside(out, 0.0).any()


def _check(tmp_path, body=None, wall=None, extra=""):
    import tomli_w

    tree = {"case": {"name": "bad"}, "numerics": {"dx": DX},
            "domain": {"lo": [-5e-3] * 3, "hi": [5e-3] * 3},
            "body": body or [{"shape": "box", "lo": [0.0, 0.0, 0.0], "hi": [1e-3, 1e-3, 1e-3]}]}
    if wall:
        tree["wall"] = wall
    case = tmp_path / "case.toml"
    case.write_text(tomli_w.dumps(tree) + extra)
    from click.testing import CliRunner

    from shizuku.cli import main

    r = CliRunner().invoke(main, ["check", str(case), "--no-time"])
    # (the shape of subprocess.run's result: the CLI's error paragraph is on stderr, the case on stdout)
    return type("Run", (), {"returncode": r.exit_code, "stderr": r.output if r.exit_code else "",
                            "stdout": r.output})()


@pytest.mark.parametrize("file,scale,needle", [
    ("missing.stl", 1e-3, "does not exist"),
    ("cube_mm.step", 1e-3, ".stl, .obj or .ply"),
    ("garbage.stl", 1e-3, ("cannot be read as a triangle mesh", "holds no triangles")),
    ("open_mm.stl", 1e-3, "is not a closed surface"),
    ("cube_mm.stl", 1.0, "scale = 1e-3"),          # a file in mm read as metres
    ("cube_mm.stl", 1e-6, "smaller than two particle spacings"),
])
def test_bad_mesh_files_are_one_paragraph(tmp_path, meshes, file, scale, needle):
    import shutil

    for f in meshes.iterdir():
        shutil.copy(f, tmp_path / f.name)
    (tmp_path / "cube_mm.step").write_text("not a mesh")
    for body, wall, key in ((None, [{"shape": "mesh", "file": file, "scale": scale}], "wall[0].file"),
                            ([{"shape": "mesh", "file": file, "scale": scale}], None, "body[0].file")):
        r = _check(tmp_path, body, wall)
        assert r.returncode == 2, r.stderr + r.stdout
        assert any(n in r.stderr for n in ((needle,) if isinstance(needle, str) else needle)), r.stderr
        assert key in r.stderr and "Traceback" not in r.stderr
        assert len(r.stderr.strip().splitlines()) == 1


def test_relative_mesh_path_is_from_the_case_file(tmp_path, meshes):
    import shutil

    shutil.copy(meshes / "cube_mm.stl", tmp_path / "cube_mm.stl")
    r = _check(tmp_path, body=[{"shape": "mesh", "file": "cube_mm.stl", "scale": 1e-3}])
    assert r.returncode == 0, r.stderr
    assert str(tmp_path / "cube_mm.stl") in r.stdout   # the resolved, absolute path


@pytest.mark.slow
def test_hydrostatic_tank_in_a_mesh_box(tmp_path):
    """A closed tank at rest whose walls are a box mesh: the same pressure error as the same tank
    with a box wall (the same wall particles; the order they are stored in differs)."""
    import shizuku

    trimesh.creation.box(extents=(10.0, 10.0, 25.0)).apply_translation((5.0, 5.0, 12.5)).export(tmp_path / "tank.stl")
    common = {"case.end_time": 0.05, "domain.periodic": [False, False, False],
              "domain.lo": [-0.005, -0.005, -0.005], "domain.hi": [0.015, 0.015, 0.030]}
    box = shizuku.load_case("hydrostatic", {**common, "wall.0.open": [], "wall.0.hi": [0.010, 0.010, 0.025]})
    res_box = shizuku.run(box)
    tree_mesh = shizuku.load_case("hydrostatic", {**common, "wall.0.open": [], "wall.0.hi": [0.010, 0.010, 0.025]})
    mesh_wall = {"shape": "mesh", "file": str(tmp_path / "tank.stl"), "scale": 1e-3, "liquid_side": "inside"}
    from shizuku.config import config_from_tree

    data = tree_mesh.model_dump(mode="json", exclude_none=True)
    data["wall"] = [mesh_wall]
    res_mesh = shizuku.run(config_from_tree(data, "mesh tank"))
    a, b = res_box.summary["pressure_rms_error"], res_mesh.summary["pressure_rms_error"]
    assert res_box.summary["n_wall"] == res_mesh.summary["n_wall"]
    assert abs(a - b) < 1e-4, (a, b)


def test_a_rotated_slab_mesh_is_the_tilted_plane_wall(tmp_path):
    """A flat slab read from a file and rotated by 19.5 deg about y: its wall particles are the
    tilted plane wall's (the lattice of the slab's own frame), and its guard finds the same
    points inside, on a grid of the slab's size rather than of its tilted bounding box."""
    L, W, dx = 12.0, 6.0, 0.5
    slab = trimesh.creation.box(extents=(L, W, 1.5)).apply_translation((L / 2, 0.0, -0.75))   # 3 layers thick
    slab.export(tmp_path / "slab_mm.stl")
    mesh = _cfg(wall=[{"shape": "mesh", "file": str(tmp_path / "slab_mm.stl"), "scale": 1e-3,
                       "rotate_deg": [0.0, 19.5, 0.0]}], numerics={"dx": dx * 1e-3, "wall_layers": 3},
                body=[{"shape": "box", "lo": [2e-3, -1e-3, 1e-3], "hi": [4e-3, 1e-3, 2e-3]}])
    plane = _cfg(wall=[{"shape": "plane", "origin": [0.0, 0.0, 0.0], "angle_deg": 19.5, "length": L * 1e-3,
                        "width": W * 1e-3}], numerics={"dx": dx * 1e-3, "wall_layers": 3},
                 body=[{"shape": "box", "lo": [2e-3, -1e-3, 1e-3], "hi": [4e-3, 1e-3, 2e-3]}])
    wm, wp = geometry.build_walls(mesh)[0], geometry.build_walls(plane)[0]
    world = np.prod(np.ptp(wm.v @ wm.R.T, axis=0) / (dx * 1e-3) + 2 * (3 + 4) + 1)   # its tilted bounding box
    assert wm.local and wm.depth.size < world
    pm, pp = wm.particles()[0], wp.particles()[0]
    assert pm.shape == pp.shape and _keys(pm, dx * 1e-4) == _keys(pp, dx * 1e-4)
    rng = np.random.default_rng(3)
    x = rng.uniform([1e-3, -2e-3, -5e-3], [11e-3, 2e-3, 2e-3], (4000, 3))
    d = (x @ np.array([np.sin(np.radians(19.5)), 0.0, np.cos(np.radians(19.5))]))   # height above the plane
    clear = np.abs(d) > 0.3 * dx * 1e-3        # away from the surface, where the grid is exact
    clear &= d > -1.2e-3                       # within the plane wall's three layers (1.5 mm)
    assert clear.sum() > 1000
    assert np.array_equal(wm.inside(x, 0.0)[clear], wp.inside(x, 0.0)[clear])


def test_inside_is_the_exact_side_near_grooves(tmp_path):
    """MeshWall.inside answers from the depth grid where its exact node values fix the sign (the
    depth is 1-Lipschitz) and asks the mesh elsewhere: on a grooved slab (docs/make_meshes.py's,
    small), tilted, it agrees with libigl's own signed distance at points crowded round the
    grooves' edges and corners, as the plain query does.  The slab is written as grooved_slab
    makes it, its triangles not all facing out: the reader orients them (trimesh.fix_normals)."""
    import importlib.util
    from pathlib import Path

    from shizuku import mesh

    spec = importlib.util.spec_from_file_location("make_meshes", Path(__file__).parents[2] / "docs" / "make_meshes.py")
    make = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(make)
    v, f = make.grooved_slab(12.0, 8.0, 3.0, 4.0, 2.0, 1.0)
    trimesh.Trimesh(v, f, process=True).export(tmp_path / "grooves_mm.stl")
    cfg = _cfg(wall=[{"shape": "mesh", "file": str(tmp_path / "grooves_mm.stl"), "scale": 1e-3,
                      "rotate_deg": [0.0, 19.5, 0.0]}], numerics={"dx": 0.5e-3},
               body=[{"shape": "box", "lo": [4e-3, -1e-3, 2e-3], "hi": [6e-3, 1e-3, 3e-3]}])
    w = geometry.build_walls(cfg)[0]
    rng = np.random.default_rng(5)
    local = rng.uniform([0.5e-3, -4e-3, -1.6e-3], [11.5e-3, 4e-3, 0.6e-3], (20000, 3))
    x = local @ w.R.T + w.shift
    exact = w.sign * mesh.signed_distance(local, w.v, w.f) > 0.0
    assert 0.2 < exact.mean() < 0.8
    assert np.array_equal(w.inside(x, 0.0), exact)
    assert np.array_equal(w.depth_at(x)[0] > 0.0, exact)
