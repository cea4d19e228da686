"""Inlets and outlets ([[inlet]], [[outlet]]): the emission pattern, the delivered mass against
rho U A t, closing, outlets, checkpoints of a growing state, and the errors of bad tables."""

import math

import numpy as np
import pytest

import shizuku
from shizuku import inflow
from shizuku.errors import CaseError
from shizuku.io.checkpoint import read_newest

JET = """
[case]
name = "jet"
end_time = {end}
output_interval = 0.005

[numerics]
dx = 1.0e-4

[fluid]
viscosity = 1.0e-3

[domain]
lo = [-3.0e-3, -3.0e-3, -0.5e-3]
hi = [3.0e-3, 3.0e-3, 4.0e-3]

[[wall]]
shape = "box"
lo = [-3.0e-3, -3.0e-3, 0.0]
hi = [3.0e-3, 3.0e-3, 4.0e-3]
open = ["-x", "+x", "-y", "+y", "+z"]

[[inlet]]
center = [0.0, 0.0, 3.0e-3]
normal = [0.0, 0.0, -1.0]
{opening}
speed = 0.1
tag = 1
{extra}
"""


def _jet(tmp_path, end=0.03, opening="radius = 0.5e-3", extra="", name="jet.toml"):
    p = tmp_path / name
    p.write_text(JET.format(end=end, opening=opening, extra=extra))
    return shizuku.load_case(p)


@pytest.mark.parametrize("radius_dx", [2.3, 5.0, 12.7])
def test_disc_pattern_holds_one_point_per_dx2(radius_dx):
    dx = 1.0
    p = inflow.disc_pattern(radius_dx, dx)
    assert p.shape[0] == round(math.pi * radius_dx ** 2)
    r = np.hypot(p[:, 0], p[:, 1])
    assert r.max() <= radius_dx and r.max() >= radius_dx - 0.5 * dx
    # nearly even: no two points closer than 0.7 dx (Vogel's spiral)
    d = np.linalg.norm(p[:, None, :] - p[None, :, :], axis=-1) + np.eye(p.shape[0]) * 9
    assert d.min() > 0.7 * dx


def test_rectangle_pattern_is_a_lattice_over_the_opening():
    p = inflow.rectangle_pattern(1.0e-3, 0.4e-3, 1.0e-4)
    assert p.shape == (40, 2)
    assert np.allclose(p.min(axis=0), [-0.45e-3, -0.15e-3]) and np.allclose(p.max(axis=0), [0.45e-3, 0.15e-3])


def test_in_plane_axes_are_orthonormal():
    for n in ([0, 0, -1.0], [1.0, 0, 0], [0.3, -0.4, 0.866]):
        n = np.asarray(n) / np.linalg.norm(n)
        u, w = inflow.in_plane_axes(n)
        m = np.array([u, w, n])
        assert np.allclose(m @ m.T, np.eye(3))


def test_delivered_mass_is_rho_u_a_t(tmp_path):
    """The jet: 0.03 s at 0.1 m/s through a 0.5 mm disc; the mass released within 1 % of
    rho U A t at every row, and the mass balance exact (mass_change ~ 0)."""
    cfg = _jet(tmp_path)
    res = shizuku.run(cfg, out=None, threads=1)
    d, s = res.diagnostics, res.summary
    rows = np.asarray(d["time"]) > 0.0
    nominal = np.asarray(d["inlet_mass_nominal"])[rows]
    assert np.all(np.abs(np.asarray(d["inlet_mass"])[rows] / nominal - 1.0) < 0.01)
    flow = np.asarray(d["inlet_mass_flow"])[rows]
    assert np.all(np.abs(flow / (1000.0 * 0.1 * math.pi * 0.5e-3 ** 2) - 1.0) < 0.01)
    assert abs(s["inlet_mass_error"]) < 0.01
    assert abs(s["mass_change"]) < 1e-12
    # the released liquid is whole layers of the pattern: floor(U t / dx + 1/2) of them
    n_layer = round(math.pi * 0.5e-3 ** 2 / 1e-8)
    assert s["inlet_mass"] == pytest.approx(math.floor(0.1 * 0.03 / 1e-4 + 0.5) * n_layer * 1000.0 * 1e-12, rel=1e-12)
    # it has fallen onto the floor and spread; none of it is behind the opening's plane or lost
    st = res.state
    liq = st.phase == 0
    assert st.x[liq, 2].min() > 0.0 and s["particles_removed"] == 0
    assert st.x[liq & (st.tag == 1), 2].min() < 0.5e-3


def test_an_inlet_that_stops_holds_its_buffer_at_rest(tmp_path):
    cfg = _jet(tmp_path, end=0.02, extra="stop_time = 0.01")
    res = shizuku.run(cfg, out=None, threads=1)
    s, st = res.summary, res.state
    n_layer = round(math.pi * 0.5e-3 ** 2 / 1e-8)
    assert s["inlet_mass"] == pytest.approx(math.floor(0.1 * 0.01 / 1e-4 + 0.5) * n_layer * 1e-9, rel=1e-12)
    assert abs(s["mass_change"]) < 1e-12
    # the closed valve: its whole layers at rest behind the opening (3 or 4 of the 4: the back one
    # is made only once the buffer has moved on by dx), none made after the stop
    buffer = st.held == 0
    assert buffer.sum() % n_layer == 0 and 3 <= buffer.sum() // n_layer <= 4 and np.all(st.v[buffer] == 0.0)
    assert np.all(st.x[buffer, 2] > 3.0e-3)


def test_an_outlet_takes_out_what_enters_it(tmp_path):
    cfg = _jet(tmp_path, end=0.03, opening='shape = "rectangle"\nsize = [0.6e-3, 0.6e-3]',
               extra="\n[[outlet]]\nlo = [-3.0e-3, -3.0e-3, -0.5e-3]\nhi = [3.0e-3, 3.0e-3, 1.0e-3]\n")
    res = shizuku.run(cfg, out=None, threads=1)
    s = res.summary
    assert s["particles_outlet"] > 0 and s["outlet_mass"] == pytest.approx(s["particles_outlet"] * 1e-9)
    st = res.state
    assert st.x[st.phase == 0, 2].min() > 1.0e-3    # nothing left inside the outlet
    assert abs(s["mass_change"]) < 1e-12 and abs(s["inlet_mass_error"]) < 0.01


@pytest.mark.slow
def test_a_resumed_inlet_run_equals_the_uninterrupted_one(tmp_path):
    cfg = _jet(tmp_path, end=0.02)
    ref = shizuku.run(cfg, out=tmp_path / "ref", threads=1)
    shizuku.run(cfg, out=tmp_path / "a", end_time=0.01, threads=1)
    res = shizuku.resume(tmp_path / "a", end_time=0.02, threads=1)
    a, _, _ = read_newest(tmp_path / "ref")
    b, _, _ = read_newest(tmp_path / "a")
    assert a.n == b.n > ref.summary["n_wall"]
    for k, arr in a.arrays().items():
        assert np.array_equal(arr, getattr(b, k)), k
    assert res.summary["inlet_mass"] == ref.summary["inlet_mass"]


@pytest.mark.parametrize("edit,words", [
    ("radius = 0.5e-3", None),
    ("", "a disc inlet needs `radius`"),
    ('shape = "rectangle"\nradius = 0.5e-3', "a rectangle inlet needs `size`"),
    ("radius = 0.5e-3\nnormal_typo = 1", "normal_typo"),
    ("radius = 0.5e-3\nstart_time = 0.02\nstop_time = 0.01", "stop_time must be after start_time"),
])
def test_bad_inlet_tables(tmp_path, edit, words):
    if words is None:
        _jet(tmp_path, opening=edit)
        return
    with pytest.raises(CaseError) as e:
        _jet(tmp_path, opening=edit)
    assert words in str(e.value) and "inlet" in str(e.value)


def test_an_inlet_needs_a_domain_that_holds_its_buffer(tmp_path):
    text = JET.format(end=0.01, opening="radius = 0.5e-3", extra="")
    p = tmp_path / "high.toml"
    p.write_text(text.replace("center = [0.0, 0.0, 3.0e-3]", "center = [0.0, 0.0, 3.9e-3]"))
    with pytest.raises(CaseError) as e:
        shizuku.load_case(p)
    assert "inlet[0]'s buffer" in str(e.value) and "z axis" in str(e.value)
    p.write_text(text.replace("[domain]", "[unused]").replace("lo = [-3.0e-3, -3.0e-3, -0.5e-3]\nhi = [3.0e-3, 3.0e-3, 4.0e-3]\n", "", 1)
                 .replace("[unused]\n", ""))
    with pytest.raises(CaseError) as e:
        shizuku.load_case(p)
    assert "inlet[0] needs domain.lo and domain.hi" in str(e.value)
