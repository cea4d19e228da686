"""Hydrostatic layer: P = rho g (H - z) within 2 % rms of rho g H; density error < 0.1 % (SPEC §4)."""

import shizuku


def test_hydrostatic_pressure(tmp_path):
    res = shizuku.run("hydrostatic", out=tmp_path)
    s = res.summary
    assert s["nonconverged_steps"] == 0
    assert s["density_error_max"] < 1e-3
    assert s["pressure_rms_error"] < 0.02
    assert abs(s["pressure_gradient_ratio"] - 1) < 0.01
    assert res.diagnostics["kinetic_energy"][-1] < 1e-12   # at rest


def test_tank_at_rest_pressure(tmp_path):
    """The closed tank (walls on every side, the projection's Neumann walls): rms pressure error
    below 1 % of rho g H at every output row to 0.2 s (the case runs to 1 s)."""
    res = shizuku.run("tank-at-rest", out=tmp_path, end_time=0.2)
    d = res.diagnostics
    assert res.summary["status"] == "completed"
    assert len(d["time"]) == 3
    assert max(d["pressure_rms_error"][1:]) < 0.01
    assert res.summary["particles_removed"] == 0
