"""The heat balance of a run with heat transfer: the heat each wall gives the material
(diagnostics ``heat_from_wall_<i>``) against the semi-infinite slab's analytic flux, and the
enthalpy of the liquid and solid against the heat from the walls and what left the run
(``enthalpy_balance``), to round-off."""

import math

import numpy as np

import shizuku


def test_wall_heat_of_the_conduction_slab_is_the_analytic_flux():
    """The bar's face held at T_s from t = 0: the heat it has taken in by time t is
    Q = 2 K (T_s - T_i) A sqrt(t / (pi alpha)) while the bar is semi-infinite (its 20 mm against a
    diffusion length of 2 mm at 50 s)."""
    cfg = shizuku.load_case("conduction-slab", overrides={"case.end_time": 50.0})
    res = shizuku.run(cfg, out=None, threads=1)
    d, s = res.diagnostics, res.summary
    f = cfg.fluid
    alpha = f.conductivity / (f.density * f.specific_heat)
    area = 0.005 * 0.005
    t = np.asarray(d["time"], float)
    q = np.asarray(d["heat_from_wall_0"], float)
    assert np.array_equal(q, np.asarray(d["heat_from_walls"], float))   # the one wall
    exact = 2.0 * f.conductivity * (cfg.wall[0].temperature_C - f.temperature_C) * area * np.sqrt(t / (math.pi * alpha))
    late = t >= 20.0
    assert np.all(np.abs(q[late] / exact[late] - 1.0) < 0.01), q[late] / exact[late]
    # the enthalpy of the bar changed by what the wall gave it, to round-off
    e0 = s["total_enthalpy_initial"]
    assert np.all(np.abs(np.asarray(d["enthalpy_balance"], float)) < 1e-12 * abs(e0))
    assert abs(s["enthalpy_balance_error"]) < 1e-12
    assert s["heat_from_walls"] == q[-1] and s["enthalpy_out"] == 0.0


def _sliding_block(exit_by: str):
    """A warm block of stearic acid sliding at 0.5 m/s along a cold plate that ends 1 mm ahead
    of it: it leaves through the domain's +x face (removed) or through an outlet there."""
    from shizuku.config import config_from_tree

    tree = {
        "case": {"name": "sliding-block", "end_time": 0.012, "output_interval": 0.004},
        "numerics": {"dx": 0.5e-3},
        "fluid": {"density": 847.0, "viscosity": 0.01, "conductivity": 0.173, "specific_heat": 2300.0,
                  "temperature_C": 80.0},
        "heat": {"enabled": True},
        "domain": {"lo": [-6e-3, -4e-3, -3e-3], "hi": [4e-3, 4e-3, 6e-3], "on_exit": "remove"},
        "wall": [{"shape": "plane", "origin": [-6e-3, 0.0, 0.0], "length": 10e-3, "width": 8e-3,
                  "temperature_C": 10.0}],
        "body": [{"shape": "box", "lo": [-3e-3, -2e-3, 0.0], "hi": [3e-3, 2e-3, 2e-3], "velocity": [0.5, 0.0, 0.0]}],
    }
    if exit_by == "outlet":
        tree["outlet"] = [{"lo": [3e-3, -4e-3, -3e-3], "hi": [4e-3, 4e-3, 6e-3]}]
    return config_from_tree(tree, "test")


def test_enthalpy_balance_with_liquid_leaving():
    for exit_by in ("domain", "outlet"):
        res = shizuku.run(_sliding_block(exit_by), out=None, threads=1)
        d, s = res.diagnostics, res.summary
        gone = s["particles_removed"] if exit_by == "domain" else s["particles_outlet"]
        assert gone > 0 and s["enthalpy_out"] > 0.0, (exit_by, s)
        assert s["heat_from_walls"] < 0.0          # the cold plate took heat from the block
        assert abs(s["enthalpy_balance_error"]) < 1e-12, (exit_by, s["enthalpy_balance_error"])
        assert np.all(np.abs(np.asarray(d["enthalpy_balance"], float)) < 1e-12 * abs(s["total_enthalpy_initial"]))


def test_the_wall_heat_is_carried_over_a_resume(tmp_path):
    """The heat from the walls is a running total: a run stopped at 20 s and resumed to 30 s has
    the uninterrupted run's total and a balance at round-off."""
    ref = shizuku.run(shizuku.load_case("conduction-slab", overrides={"case.end_time": 30.0}), out=None, threads=1)
    out = tmp_path / "slab"
    shizuku.run(shizuku.load_case("conduction-slab", overrides={"case.end_time": 20.0}), out=out, threads=1)
    res = shizuku.resume(out, end_time=30.0, threads=1)
    s, s0 = res.summary, ref.summary
    assert s["time"] == s0["time"] and s["heat_from_walls"] < 0.0
    assert abs(s["heat_from_walls"] / s0["heat_from_walls"] - 1.0) < 1e-12
    assert abs(s["enthalpy_balance_error"]) < 1e-12
