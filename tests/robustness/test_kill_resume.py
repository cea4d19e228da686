"""kill -9 and SIGTERM at random moments, resume, and compare with an uninterrupted run: every
file stays readable, and the final state is bit-for-bit the uninterrupted one (the Poiseuille
flow, and a drop whose correction lowers its relaxation on the way: state carried from step to
step that the checkpoint must hold)."""

from __future__ import annotations

import json
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import meshio
import pytest
import numpy as np

from shizuku.io import checkpoint
from shizuku.io.diagnostics import read_csv
from shizuku.io.vtk import read_pvd

ARGS = ["--set", "case.end_time=0.25", "--set", "case.output_interval=0.0125"]


def _cli(*args):
    return [sys.executable, "-m", "shizuku", *args]


def _files_readable(out: Path):
    read_csv(out / "diagnostics.csv")
    for _, name in read_pvd(out / "particles.pvd"):
        meshio.read(out / name)
    if (out / "checkpoint.h5").exists():
        checkpoint.read(out / "checkpoint.h5")
    if (out / "summary.json").exists():
        json.loads((out / "summary.json").read_text())


def _final(out: Path):
    s, meta = checkpoint.read(out / "checkpoint.h5")
    o = np.argsort(s.id)
    return s.x[o], s.v[o], s.p[o], meta["time"]


CASES = {"poiseuille": ARGS,
         "static-droplet": ["--set", "case.end_time=0.2", "--set", "case.output_interval=0.01"]}


# the warm-up run: one output interval of the case
WARM_UP = {"poiseuille": ["--set", "case.end_time=0.0125"], "static-droplet": ["--set", "case.end_time=0.01"]}


# the signals sent, in turn, to the run and to each of its resumptions: the drop gets both, so
# that one reference serves a resume from a SIGKILL (the last output row's checkpoint) and from a
# SIGTERM (a checkpoint written mid-interval)
SIGNALS = {"poiseuille": [signal.SIGKILL], "static-droplet": [signal.SIGTERM, signal.SIGKILL, signal.SIGTERM]}


@pytest.mark.parametrize("case", ["poiseuille", pytest.param("static-droplet", marks=[pytest.mark.slow, pytest.mark.heavy])])
def test_a_signal_and_resume_equals_uninterrupted(tmp_path, case):
    rng = random.Random(7)
    args = CASES[case]
    # a first run of the same case compiles and caches every kernel it reaches, so that the
    # reference and the killed runs all load the same machine code (a kernel compiled in the
    # running process is optimised differently from the cached one and differs in the last
    # bits: numba #10617, tests/robustness/test_thread_determinism.py); its first output interval
    # reaches them all (a step, a row, a frame and a checkpoint)
    subprocess.run(_cli("run", case, "--out", str(tmp_path / "warm-up"), "--quiet", *args, *WARM_UP[case]), check=True)
    ref = tmp_path / "ref"
    subprocess.run(_cli("run", case, "--out", str(ref), "--quiet", *args), check=True)
    out = tmp_path / "killed"
    kills = 0
    started = False
    for attempt in range(12):
        if not started or not checkpoint.has_checkpoint(out):
            cmd = _cli("run", case, "--out", str(out), "--quiet", "--force", *args)
        else:
            cmd = _cli("run", "--resume", str(out), "--quiet")
        started = True
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        if kills < 3:
            time.sleep(rng.uniform(1.5, 5.0))
            sig = SIGNALS[case][kills % len(SIGNALS[case])]
            if proc.poll() is None:
                proc.send_signal(sig)
                rc = proc.wait()
                assert rc == (130 if sig == signal.SIGTERM else -9), proc.stderr.read().decode()
                kills += 1
                if out.exists() and (out / "particles.pvd").exists():
                    _files_readable(out)
                continue
        rc = proc.wait()
        assert rc == 0, (cmd, proc.stderr.read().decode())
        break
    assert kills >= 1
    _files_readable(out)
    x1, v1, p1, t1 = _final(out)
    x0, v0, p0, t0 = _final(ref)
    assert t1 == t0
    assert np.array_equal(x1, x0) and np.array_equal(v1, v0) and np.array_equal(p1, p0)
    d0, d1 = read_csv(ref / "diagnostics.csv"), read_csv(out / "diagnostics.csv")
    assert d0["time"] == d1["time"]
    assert d0["kinetic_energy"] == d1["kinetic_energy"]


def test_sigint_writes_checkpoint_and_interim_summary(tmp_path):
    """Ctrl-C (SIGINT) stops a run with exit status 130, a checkpoint and a summary marked
    'interrupted' holding the figures so far; resuming finishes it and marks it 'completed'."""
    out = tmp_path / "run"
    proc = subprocess.Popen(_cli("run", "poiseuille", "--out", str(out), "--quiet", *ARGS),
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.time() + 120
    while not (out / "checkpoint.h5").exists() and time.time() < deadline and proc.poll() is None:
        time.sleep(0.2)
    time.sleep(0.5)
    assert proc.poll() is None, "the run ended before it could be interrupted"
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=120) == 130
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted" and 0 < summary["time"] < 0.25 and summary["steps"] > 0
    _files_readable(out)
    subprocess.run(_cli("run", "--resume", str(out), "--quiet"), check=True)
    done = json.loads((out / "summary.json").read_text())
    assert done["status"] == "completed" and np.isclose(done["time"], 0.25)


def test_resume_from_the_first_checkpoint(tmp_path, monkeypatch):
    """A run killed before its first step leaves the checkpoint of its first output row (t = 0);
    resumed from it, the run goes on to its end (the checkpoint records the next output time)."""
    import shizuku
    from shizuku.run import Simulation

    own = Simulation.do_step

    def killed(self, end_time):
        raise SystemExit("killed")   # not caught by the run loop: nothing more is written

    monkeypatch.setattr(Simulation, "do_step", killed)
    cfg = shizuku.load_case("poiseuille", overrides={"case.end_time": 0.025, "case.output_interval": 0.0125})
    with pytest.raises(SystemExit):
        shizuku.run(cfg, out=tmp_path / "r")
    assert (tmp_path / "r" / "checkpoint.h5").exists()
    monkeypatch.setattr(Simulation, "do_step", own)
    res = shizuku.resume(tmp_path / "r")
    assert res.summary["status"] == "completed"
    assert res.summary["time"] == pytest.approx(0.025)
    assert res.summary["steps"] > 0
