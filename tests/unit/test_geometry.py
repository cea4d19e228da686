import numpy as np
import pytest

import shizuku
from shizuku import geometry
from shizuku.config import config_from_tree
from shizuku.state import WALL


def test_droplet_has_4224_particles():
    assert geometry.lattice_sphere((0, 0, 0), 1.0e-3, 1.0e-4).shape[0] == 4224


def test_box_lattice_is_cell_centred():
    p = geometry.lattice_box((0, 0, 0), (1.0, 0.5, 0.25), 0.25)
    assert p.shape == (4 * 2 * 1, 3)
    assert np.isclose(p.min(), 0.125) and np.isclose(p[:, 0].max(), 0.875)


def _tank(**wall):
    return config_from_tree({
        "numerics": {"dx": 1e-3},
        "body": [{"shape": "box", "lo": [0, 0, 0], "hi": [0.004, 0.004, 0.004]}],
        "wall": [{"shape": "box", "lo": [0, 0, 0], "hi": [0.004, 0.004, 0.006], **wall}],
    }, "t")


def test_wall_layers_fill_kernel_support():
    cfg = _tank(open=["+z"])
    s = geometry.build_state(cfg, geometry.build_walls(cfg))
    wall = s.x[s.phase == WALL]
    assert cfg.wall_layers == 3 and np.isclose(wall[:, 2].min(), -2.5e-3)
    assert wall[:, 2].max() < 0.006          # open top: no lid
    # wall lattice continues the liquid lattice: spacing is dx everywhere
    assert np.allclose(np.round(s.x / 5e-4) % 2, 1)


def test_gate_particles_are_released():
    cfg = _tank(open=["+z"], gate="+x", gate_open_time=0.1)
    s = geometry.build_state(cfg, geometry.build_walls(cfg))
    g = np.isfinite(s.release)
    assert g.any() and np.all(s.x[g, 0] > 0.004) and np.all(s.release[g] == 0.1)
    # floor beneath the gate stays
    assert np.any((s.x[:, 0] > 0.004) & (s.x[:, 2] < 0) & ~g & (s.phase == WALL))


def test_inclined_plane_surface_and_inside():
    cfg = config_from_tree({
        "numerics": {"dx": 1e-3},
        "body": [{"shape": "box", "lo": [0, -0.002, 0.001], "hi": [0.004, 0.002, 0.005]}],
        "wall": [{"shape": "plane", "origin": [0, 0, 0], "angle_deg": 19.5, "length": 0.02, "width": 0.01}],
    }, "t")
    walls = geometry.build_walls(cfg)
    pts, _ = walls[0].particles()
    n = (pts - walls[0].origin) @ walls[0].normal
    assert np.allclose(np.unique(np.round(n / 5e-4)), [-5, -3, -1])
    assert walls[0].inside(np.array([[0.01, 0, -0.01 * np.tan(np.radians(19.5)) - 1e-4]]), 0.0)[0]


def test_overlapping_wall_is_an_error():
    import pytest

    from shizuku.errors import CaseError

    cfg = config_from_tree({
        "numerics": {"dx": 1e-3},
        "body": [{"shape": "box", "lo": [-0.002, 0, 0], "hi": [0.004, 0.004, 0.004]}],
        "wall": [{"shape": "box", "lo": [0, 0, 0], "hi": [0.004, 0.004, 0.006], "open": ["+z"]}],
    }, "t")
    with pytest.raises(CaseError, match="overlaps the liquid"):
        geometry.build_state(cfg, geometry.build_walls(cfg))


def test_tilted_tank_and_liquid_rotate_together():
    """tilt_deg turns a box wall and a box body rigidly about y through the pivot: same counts,
    pairwise distances kept, no overlap, and the non-penetration guard works in the tilted frame."""
    import shizuku
    from shizuku import geometry

    base = ["numerics.dx=1e-3"]
    tilt = ["body.0.tilt_deg=12", "wall.0.tilt_deg=12", "body.0.pivot=[0.0, 0.0, 0.0]", "wall.0.pivot=[0.0, 0.0, 0.0]"]
    cfg0 = shizuku.load_case("film-solidification", base)
    cfg1 = shizuku.load_case("film-solidification", base + tilt)
    s0 = geometry.build_state(cfg0, geometry.build_walls(cfg0))
    w1 = geometry.build_walls(cfg1)
    s1 = geometry.build_state(cfg1, w1)
    l0, l1 = s0.x[s0.phase == 0], s1.x[s1.phase == 0]
    assert l0.shape == l1.shape
    assert np.allclose(np.linalg.norm(l1, axis=1), np.linalg.norm(l0, axis=1))   # rotation about the origin
    a = np.radians(12)
    assert np.allclose(l1[:, 0], l0[:, 0] * np.cos(a) + l0[:, 2] * np.sin(a))
    assert np.array_equal(np.unique(s1.tag[s1.phase == 0]), np.arange(8))      # stripes in the tank's frame
    tank0 = s0.x[s0.tag == -1]
    tank1 = s1.x[s1.tag == -1]
    assert tank0.shape == tank1.shape
    assert not w1[0].inside(l1, 0.0).any()
    x = l1 - np.array([0.0, 0.0, 1.5e-3])       # push the liquid down into the tilted floor
    moved = w1[0].push_out(x, 0.0)
    assert moved > 0 and not w1[0].inside(x, 0.0).any()


def test_push_out_takes_the_nearest_exit():
    """A point that slipped into the end of a side wall from beyond an open face leaves the way it
    came (past the open face's plane), not across the wall into the inside; a point that pressed
    into the floor from the inside goes back up onto the inner face; a point deep in the outer half
    of a wall goes out through the outer face."""
    cfg = _tank(open=["+z", "+x"])
    w = geometry.build_walls(cfg)[0]          # inside [0, 4] x [0, 4] x [0, 6] mm, 3 layers of 1 mm
    x = np.array([[0.004 - 1e-6, 0.0055, 0.002],     # end of the +y side wall, just inside its end face
                  [0.002, 0.002, -0.0004],           # 0.4 mm into the floor from above
                  [0.002, -0.0026, 0.003]])          # 2.6 mm into the -y wall: 0.4 mm from its outer face
    assert w.inside(x, 0.0).all()
    assert w.push_out(x, 0.0) == 3 and not w.inside(x, 0.0).any()
    assert x[0, 0] > 0.004 and np.isclose(x[0, 1], 0.0055) and np.isclose(x[0, 0], 0.004, atol=1e-8)
    assert np.isclose(x[1, 2], 0.0, atol=1e-8) and np.allclose(x[1, :2], 0.002)
    assert x[2, 1] < -0.003 and np.isclose(x[2, 1], -0.003, atol=1e-8)


def test_plane_push_out_takes_the_nearest_face():
    """A point that slipped into the film slope's slab through its uphill end face (liquid running
    round the tank beside the slope's top edge) leaves through that end face, not up through the
    surface; one just under the surface goes onto the surface; one near a side edge out past it."""
    cfg = shizuku.load_case("film-solidification")
    slope = geometry.build_walls(cfg)[1]
    th = cfg.wall_layers * cfg.numerics.dx
    # in the slab's frame (s along the slope, y across, n up from the surface)
    local = np.array([[2e-5, -0.018, -0.5e-3],        # 0.02 mm past the uphill end, 0.5 mm deep
                      [0.010, 0.0, -0.1e-3],           # 0.1 mm under the surface
                      [0.050, 0.06 - 3e-5, -0.4e-3]])  # 0.03 mm inside the +y side edge
    frame = np.stack([slope.down, slope.ey, slope.normal])
    x = slope.origin + local @ frame
    assert slope.inside(x, 0.0).all() and th > 1e-3
    assert slope.push_out(x, 0.0) == 3 and not slope.inside(x, 0.0).any()
    back = (x - slope.origin) @ frame.T
    assert np.isclose(back[0, 0], 0.0, atol=1e-8) and back[0, 0] < 0 and np.allclose(back[0, 1:], local[0, 1:])
    assert np.isclose(back[1, 2], 0.0, atol=1e-8) and back[1, 2] > 0 and np.allclose(back[1, :2], local[1, :2])
    assert np.isclose(back[2, 1], 0.06, atol=1e-8) and back[2, 1] > 0.06 and np.allclose(back[2, [0, 2]], local[2, [0, 2]])


def test_guard_exit_is_free_of_every_wall():
    """Where the tank's side wall stands on the slope's top edge, the slope's nearest exit (its
    uphill end face) leads into the tank's wall: the guard takes the next one, up through the
    slope's surface, and leaves the point in no wall."""
    cfg = shizuku.load_case("film-solidification")
    walls = geometry.build_walls(cfg)
    slope = walls[1]
    frame = np.stack([slope.down, slope.ey, slope.normal])
    local = np.array([[2e-5, 0.01749, -5e-5]])    # 0.02 mm into the slope's end, 0.05 mm deep
    x = slope.origin + local @ frame
    assert slope.inside(x, 0.0).all() and not walls[0].inside(x, 0.0).any()
    alone = x.copy()
    slope.push_out(alone, 0.0)
    assert walls[0].inside(alone, 0.0).all()       # the slope alone sends it into the tank's wall
    assert geometry.push_out_of_walls(walls, x, 0.0) == 1
    assert not any(w.inside(x, 0.0).any() for w in walls)
    back = (x - slope.origin) @ frame.T
    assert np.isclose(back[0, 2], 0.0, atol=1e-8) and np.allclose(back[0, :2], local[0, :2])


def test_guard_combines_the_exits_of_overlapping_walls():
    """A point in both the tank's wall and the slope's end (the measured film case, 5 µm uphill of
    the gate plane, 0.04 mm under the slope's surface line): the tank's own free exit is across its
    1.5 mm wall into the inside, the slope's surface is 0.04 mm away: the guard takes the latter."""
    cfg = shizuku.load_case("film-solidification")
    walls = geometry.build_walls(cfg)
    x = np.array([[-5.48e-6, 0.0174944, -3.558e-5]])
    assert walls[0].inside(x, 0.0).all() and walls[1].inside(x, 0.0).all()
    x0 = x.copy()
    assert geometry.push_out_of_walls(walls, x, 0.0) == 1
    assert not any(w.inside(x, 0.0).any() for w in walls)
    assert np.linalg.norm(x - x0) < 5e-5


def _shell_reference(w, x, t):
    """BoxContainer.inside written out with numpy masks (its form before it was compiled)."""
    p = w.tilt.local(x)
    th = w.layers * w.dx
    within = np.all((p > w.lo - th) & (p < w.hi + th), axis=1)
    faces = {f"{s}{a}": (p[:, k] < w.lo[k]) if s == "-" else (p[:, k] > w.hi[k])
             for k, a in enumerate("xyz") for s in "-+"}
    shell = np.any(np.column_stack(list(faces.values())), axis=1)
    for f in w.open:
        shell &= ~faces[f]
    if w.gate and t >= w.gate_open_time:
        g = faces[w.gate].copy()
        for j in (j for j in range(3) if j != "xyz".index(w.gate[1])):
            g &= (p[:, j] > w.lo[j]) & (p[:, j] < w.hi[j])
        shell &= ~g
    return within & shell


def test_box_inside_equals_the_masks():
    # points around the tank, on its lattice (so on faces and edges exactly) and at random
    rng = np.random.default_rng(7)
    lat = np.stack(np.meshgrid(*[np.arange(-0.004, 0.0101, 5e-4)] * 3, indexing="ij"), -1).reshape(-1, 3)
    x = np.concatenate([lat, rng.uniform(-0.005, 0.011, (20000, 3))])
    for wall in ({"open": ["+z"]}, {"open": ["+z", "+x"]}, {"open": ["+z"], "gate": "+x", "gate_open_time": 0.1},
                 {"open": ["-y", "+z"], "gate": "-x", "gate_open_time": 0.0}, {"open": ["+z"], "tilt_deg": 12.0}):
        w = geometry.build_walls(_tank(**wall))[0]
        for t in (0.0, 0.2):
            ref = _shell_reference(w, x, t)
            assert ref.any() and not ref.all()
            assert np.array_equal(w.inside(x, t), ref), (wall, t)
            rows = rng.random(x.shape[0]) < 0.5
            assert np.array_equal(w.inside(x, t, rows=rows), ref & rows), (wall, t)
    with pytest.raises(ValueError, match="one flag per point"):
        w.inside(x, 0.0, rows=rows[:-1])


def test_guard_stops_the_motion_into_the_wall_only():
    """stop_into_walls: a moved point loses the velocity component opposite to its move (back
    into the wall) and keeps its tangential part; a point moving away and an unmoved point keep
    their velocity; the kinetic energy never grows."""
    rng = np.random.default_rng(3)
    v = rng.normal(size=(200, 3))
    moved = rng.normal(size=(200, 3)) * 1e-5
    moved[::4] = 0.0                                   # not moved
    before = v.copy()
    out = geometry.stop_into_walls(v.copy(), moved)
    d = np.linalg.norm(moved, axis=1)
    n = np.where(d[:, None] > 0, moved / np.maximum(d, 1e-300)[:, None], 0.0)
    vn_before = np.einsum("ij,ij->i", before, n)
    vn_after = np.einsum("ij,ij->i", out, n)
    into = (d > 0) & (vn_before < 0)
    assert np.allclose(vn_after[into], 0.0, atol=1e-12)
    tangential = lambda w: w - np.einsum("ij,ij->i", w, n)[:, None] * n   # noqa: E731
    assert np.allclose(tangential(out), tangential(before))
    assert np.array_equal(out[~into], before[~into])
    assert np.all((out ** 2).sum(1) <= (before ** 2).sum(1) + 1e-12)


def test_guard_moves_are_counted_per_accepted_step():
    """A liquid particle put 0.2 dx into the tank's floor is moved out by the guard within the
    step, keeps no velocity into the floor, and the move is counted in the run's total and the
    diagnostics row (wall_guard_per_step)."""
    import importlib

    run = importlib.import_module("shizuku.run")
    cfg = _tank(open=["+z"])
    sim = run.Simulation(cfg, None, log=lambda *a: None)
    sim.initialise()
    sim.next_output = 1.0
    s = sim.state
    liq = np.flatnonzero(s.phase == 0)
    a = liq[np.argmin(np.linalg.norm(s.x[liq] - [1.5e-3, 1.5e-3, 0.5e-3], axis=1))]   # mid-floor
    pid = s.id[a]
    s.x[a, 2] = -2e-4
    s.v[a] = [0.01, 0.0, -0.05]
    assert sim.walls[0].inside(s.x[a:a + 1], 0.0)[0]
    sim.do_step(1.0)
    s = sim.state
    b = np.flatnonzero(s.id == pid)[0]
    assert not sim.walls[0].inside(s.x[b:b + 1], sim.t)[0]
    assert s.v[b, 2] >= 0.0                        # nothing left of its motion into the floor
    moved = sim.stats.wall_guard_corrections
    assert moved >= 1 and sim._interval.guard_moves == moved
    assert sim.diag_row()["wall_guard_per_step"] == moved / 1


def test_guard_rows_keep_solids_that_may_melt():
    """The rows the guard tests are found at each rebuild; a solid beside a wall there can melt
    before the next one, so solid rows with a wall neighbour are kept (the guard itself moves only
    what is liquid when it runs), wall rows and rows without a wall neighbour are not."""
    from shizuku.physics import walls
    from shizuku.state import LIQUID, SOLID

    phase = np.array([LIQUID, SOLID, WALL, LIQUID, SOLID], np.int8)
    wall_rows = np.array([True, True, False, False, False])
    assert walls.liquid_next_to_walls(phase, wall_rows).tolist() == [0, 1]
