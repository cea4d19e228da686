"""Start-up Poiseuille flow against the series solution of Morris et al. 1997 (SPEC §4: L2 < 2 %)."""

import numpy as np

import shizuku
from shizuku.analysis import poiseuille_velocity


def test_series_solution_limits():
    z = np.linspace(0, 1e-3, 11)
    assert np.allclose(poiseuille_velocity(z, 0.0, 1e-3, 1e-4, 1e-6), 0, atol=1e-9)
    steady = 1e-4 / (2e-6) * z * (1e-3 - z)
    assert np.allclose(poiseuille_velocity(z, 50.0, 1e-3, 1e-4, 1e-6), steady, rtol=1e-6)


def test_poiseuille_profile(tmp_path):
    res = shizuku.run("poiseuille", out=tmp_path)
    assert res.summary["velocity_l2_error"] < 0.02
    assert res.summary["transverse_velocity_max"] < 1e-3 * res.summary["velocity_max"]
