"""Every built-in case runs a few steps and writes the SPEC §3 files, readable by meshio."""

import json

import meshio
import numpy as np
import pytest

import shizuku
from shizuku import geometry
from shizuku.config import builtin_cases
from shizuku.io.diagnostics import SPEC_COLUMNS
from shizuku.io.vtk import read_pvd

POINT_ARRAYS = ["Velocity", "Pressure", "Density", "Temperature", "Phase", "Id", "Tag"]
COARSE = {"dam-break": {"numerics.dx": 0.01}, "film-solidification": {"numerics.dx": 1.0e-3},
          "film-grooves": {"numerics.dx": 1.0e-3}}


@pytest.mark.parametrize("name", sorted(builtin_cases()))
def test_case_runs_a_few_steps(name, tmp_path):
    cfg = shizuku.load_case(name, overrides=COARSE.get(name))
    dt = cfg.time.dt_max
    res = shizuku.run(cfg, out=tmp_path, end_time=3 * dt, overrides=None)
    assert res.summary["steps"] >= 3
    for f in ("config.toml", "particles.pvd", "diagnostics.csv", "summary.json", "checkpoint.h5"):
        assert (tmp_path / f).exists(), f
    entries = read_pvd(tmp_path / "particles.pvd")
    mesh = meshio.read(tmp_path / entries[-1][1])
    for a in POINT_ARRAYS:
        assert a in mesh.point_data, a
    n0 = res.summary["n_particles"] if cfg.output.include_walls else res.summary["n_liquid"] + res.summary["n_solid"]
    assert mesh.points.shape[0] == n0
    if not cfg.output.include_walls:
        walls = meshio.read(tmp_path / "frames" / "walls.vtu")
        assert walls.points.shape[0] == res.summary["n_wall"]
    cols = res.diagnostics
    for c in SPEC_COLUMNS:
        assert c in cols, c
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["mass_change"] == 0.0
    # invariants: no liquid outside the domain or inside a wall
    liq = mesh.point_data["Phase"] == 0
    assert np.all(np.isfinite(mesh.points))
    st = res.state
    xl = st.x[st.phase == 0]
    for w in geometry.build_walls(cfg):
        assert not w.inside(xl, res.summary["time"]).any()
    if cfg.domain.lo is not None:
        per = np.asarray(cfg.domain.periodic)
        outside = (xl < np.asarray(cfg.domain.lo)) | (xl > np.asarray(cfg.domain.hi))
        assert not outside[:, ~per].any()
    assert shizuku.load_case(tmp_path / "config.toml").case.name == cfg.case.name
    assert liq.sum() == s["n_liquid"]


def test_resume_continues(tmp_path):
    cfg = shizuku.load_case("poiseuille", overrides={"case.output_interval": 0.005})
    shizuku.run(cfg, out=tmp_path / "a", end_time=0.01)
    ref = shizuku.run(cfg, out=tmp_path / "b", end_time=0.02)
    res = shizuku.resume(tmp_path / "a", end_time=0.02)
    assert res.summary["time"] == pytest.approx(0.02)
    ia, ib = np.argsort(res.state.id), np.argsort(ref.state.id)
    assert np.allclose(res.state.v[ia], ref.state.v[ib], rtol=1e-9, atol=1e-15)
    assert len(read_pvd(tmp_path / "a" / "particles.pvd")) == len(read_pvd(tmp_path / "b" / "particles.pvd"))
