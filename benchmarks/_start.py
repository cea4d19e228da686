"""The start of a benchmark run, shared by profile_step.py and replay_correction.py."""

from __future__ import annotations

import importlib
import shutil
import tempfile
from pathlib import Path


def start_simulation(case: str, resume: str | None, overrides: list[str]):
    """A Simulation of ``case`` (built-in name or TOML file, with ``overrides`` key=value) at
    t = 0, or, with ``resume`` (a run folder), restored from a copy of its checkpoint and
    config.toml, so that nothing is written into that folder. Returns (cfg, sim, cleanup)."""
    import shizuku
    from shizuku.config import load_case
    run = importlib.import_module("shizuku.run")
    work = None
    if resume:
        work = Path(tempfile.mkdtemp(prefix="shizuku-bench-"))
        for f in ("checkpoint.h5", "config.toml"):
            shutil.copy(Path(resume) / f, work / f)
        cfg = load_case(work / "config.toml", overrides=overrides)
        sim = run.Simulation(cfg, work)
        sim.restore()
    else:
        cfg = shizuku.load_case(case, overrides=overrides)
        sim = run.Simulation(cfg, None)
        sim.initialise()
    sim.next_output = 1e9

    def cleanup():
        if work is not None:
            shutil.rmtree(work, ignore_errors=True)

    return cfg, sim, cleanup
