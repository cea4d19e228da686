"""domain.on_exit: a particle leaving the domain stops the run ('stop') or is removed ('remove');
and the drop analysis measures the largest connected cluster only."""

import numpy as np
import pytest

import shizuku
from shizuku.analysis import drop_monitor
from shizuku.config import load_case
from shizuku.errors import SimulationError
from shizuku.geometry import build_state, build_walls
from shizuku.neighbors import connected_components

CASE = """
[case]
name = "exit"
end_time = 0.01
output_interval = 0.01
[numerics]
dx = 1e-3
[physics]
gravity = [0.0, 0.0, 0.0]
[domain]
lo = [-0.002, -0.002, -0.002]
hi = [0.014, 0.006, 0.006]
on_exit = "{mode}"
[[body]]
shape = "box"
lo = [0, 0, 0]
hi = [0.004, 0.004, 0.004]
[[body]]
shape = "box"
lo = [0.009, 0.001, 0.001]
hi = [0.011, 0.003, 0.003]
velocity = [1.0, 0.0, 0.0]
tag = 1
"""


def _write(tmp_path, mode):
    p = tmp_path / "case.toml"
    p.write_text(CASE.format(mode=mode))
    return p


def test_stop_on_exit(tmp_path):
    with pytest.raises(SimulationError, match="left the domain"):
        shizuku.run(_write(tmp_path, "stop"))


def test_remove_on_exit(tmp_path):
    r = shizuku.run(_write(tmp_path, "remove"), out=tmp_path / "out")
    assert r.summary["status"] == "completed"
    assert r.summary["particles_removed"] == 8
    assert r.summary["n_liquid"] == 64
    assert r.summary["mass_change"] == pytest.approx(-8.0 / 72.0)


def test_components_against_brute_force():
    rng = np.random.default_rng(1)
    x = rng.random((400, 3))
    lab = connected_components(x, 0.12)
    d = np.linalg.norm(x[:, None] - x[None], axis=2) < 0.12
    # brute-force closure of the adjacency
    reach = d.copy()
    for _ in range(400):
        nxt = (reach.astype(np.int32) @ d.astype(np.int32)) > 0
        if (nxt == reach).all():
            break
        reach = nxt
    same = lab[:, None] == lab[None]
    assert (same == reach).all()
    sizes = np.bincount(lab)
    assert (np.diff(sizes) <= 0).all()     # label 0 is the largest cluster


def test_drop_monitor_ignores_detached():
    cfg = load_case("static-droplet")
    s = build_state(cfg, build_walls(cfg))
    ref = drop_monitor(cfg, s)
    s.x[0] = s.x.mean(axis=0) + np.array([5e-3, 0.0, 0.0])   # one particle flung far away
    m = drop_monitor(cfg, s)
    assert m["detached"] == 1 and ref["detached"] == 0
    assert m["aspect_ratio"] == pytest.approx(ref["aspect_ratio"], abs=2e-3)
    assert m["equivalent_radius"] == pytest.approx(ref["equivalent_radius"], rel=1e-3)


def test_free_drop_keeps_zero_momentum():
    """The capillary force on a closed surface sums to zero: a free drop must not drift
    (physics.surface_tension.remove_net_force)."""
    r = shizuku.run("static-droplet", end_time=0.01, overrides={"numerics.dx": 2.0e-4, "output.frames": False})
    s = r.state
    p = (s.m[:, None] * s.v).sum(axis=0)
    scale = (s.m[:, None] * np.abs(s.v)).sum()
    assert scale > 0.0
    assert np.all(np.abs(p) < 1e-9 * scale)


@pytest.mark.parametrize("field", ["x", "v", "p"])
def test_non_finite_liquid_value_stops(field):
    """A NaN in any liquid particle's state is caught by the step check (outside fastmath
    kernels), with a message naming the field; the check skips only the fixed wall rows."""
    from shizuku.run import Simulation
    from shizuku.state import LIQUID
    sim = Simulation(load_case("hydrostatic"), None)
    sim.initialise()
    sim.check()   # a good state passes
    a = int(np.flatnonzero(sim.state.phase == LIQUID)[-1])
    getattr(sim.state, field)[a] = np.nan
    with pytest.raises(SimulationError, match=f"non-finite {field}"):
        sim.check()


@pytest.mark.parametrize("isolated", [True, False])
def test_isolated_particles_have_the_ballistic_limit(tmp_path, isolated):
    """A particle with no neighbour (free flight) is held to time.ballistic_number h / |v|, not to
    the Courant limit, which applies to particles that interact (timestep.py); the largest speed
    returned for the neighbour-list skin is still that of every particle."""
    import importlib
    run = importlib.import_module("shizuku.run")
    cfg = load_case(_write(tmp_path, "stop"))
    sim = run.Simulation(cfg, None)
    sim.initialise()
    s = sim.state
    fast = np.flatnonzero(np.linalg.norm(s.v, axis=1) > 0)
    assert fast.size == 8
    if isolated:                 # one of the 2x2x2 block alone near the domain's far corner, the rest at rest
        s.x[fast[0]] = [0.0135, 0.0055, 0.0055]
        s.v[fast[1:]] = 0.0
        sim.rebuild()
    dt, vmax = sim.choose_dt()
    h = cfg.h
    assert vmax == pytest.approx(1.0)
    if isolated:
        assert sim.lims["ballistic"] == pytest.approx(cfg.time.ballistic_number * h / 1.0)
        assert sim.lims["cfl"] == np.inf
    else:
        assert sim.lims["cfl"] == pytest.approx(cfg.time.cfl * h / 1.0)
        assert sim.lims["ballistic"] == np.inf
