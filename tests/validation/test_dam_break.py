"""Coarse dam break: nobody leaves the box or enters a wall; density within tolerance every step."""

import numpy as np

import shizuku


def test_dam_break_coarse(tmp_path):
    cfg = shizuku.load_case("dam-break", overrides={"numerics.dx": 0.01, "case.output_interval": 0.02})
    res = shizuku.run(cfg, out=tmp_path, end_time=0.1)
    s = res.summary
    assert s["status"] == "completed"
    assert s["nonconverged_steps"] == 0
    assert s["density_error_max"] <= cfg.solver.density_tolerance
    assert s["front_position"] > 0.1            # the column has started to spread
    x = res.state.x[res.state.phase == 0]
    assert np.all((x >= 0) & (x <= [0.4, 0.05, 0.2]))   # on the wall surface at most
