"""Fault injection: full disks, read-only and vanished output directories, damaged checkpoints,
signals in the middle of a checkpoint write, a NaN in the state, a step that keeps failing.

Every fault ends in a completed run (healed, or resumed once the fault is gone) or a clean stop
with its exit status and one paragraph; no file written before the fault is lost or left
half-written, no temporary file stays behind, and a resumed run equals the uninterrupted one
bit for bit.
"""

from __future__ import annotations

import errno
import json
import math
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import meshio
import numpy as np
import pytest

import shizuku
from shizuku.errors import CheckpointError, OutputError, SimulationError
from shizuku.io import atomic, checkpoint
from shizuku.io import output as output_mod
from shizuku.io.diagnostics import read_csv
from shizuku.io.vtk import read_pvd
from shizuku.state import LIQUID

CASE = "static-droplet"
OVERRIDES = {"case.end_time": 0.03, "case.output_interval": 0.005, "numerics.dx": 2.0e-4}
ARGS = [f"--set={k}={v}" for k, v in OVERRIDES.items()]


def _cli(*args):
    return [sys.executable, "-m", "shizuku", *args]


def _intact(out: Path) -> int:
    """Every file of ``out`` reads completely; no temporary file is left.  Returns the frames."""
    assert not [p.name for p in out.rglob(".*")], f"temporary files left in {out}"
    read_csv(out / "diagnostics.csv")
    frames = read_pvd(out / "particles.pvd")
    for _, name in frames:
        meshio.read(out / name)
    for name in (checkpoint.CHECKPOINT, checkpoint.PREVIOUS):
        if (out / name).exists():
            checkpoint.read(out / name)
    if (out / "summary.json").exists():
        json.loads((out / "summary.json").read_text(), parse_constant=lambda c: pytest.fail(f"{c} in summary"))
    return len(frames)


def _final(out: Path):
    s, meta = checkpoint.read(out / checkpoint.CHECKPOINT)
    o = np.argsort(s.id)
    return meta["time"], {k: a[o] for k, a in s.arrays().items()}


def _same(a: Path, b: Path) -> None:
    ta, sa = _final(a)
    tb, sb = _final(b)
    assert ta == tb
    for k in sa:
        assert np.array_equal(sa[k], sb[k]), k
    assert read_csv(a / "diagnostics.csv")["kinetic_energy"] == read_csv(b / "diagnostics.csv")["kinetic_energy"]


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The uninterrupted run, in this process (the in-process runs below compare with it)."""
    out = tmp_path_factory.mktemp("ref") / "run"
    shizuku.run(CASE, out=out, overrides=OVERRIDES)
    return out


# -- full disk, no permission: a patched writer ---------------------------------------------------

class _Failing:
    """builtins.open for io.atomic whose ``nth`` write of a file named ``*target*`` fails with
    ``code`` after writing half of its data (a disk that fills in the middle of a file)."""

    def __init__(self, target: str, nth: int, code: int):
        self.target, self.nth, self.code, self.seen = target, nth, code, 0

    def __call__(self, path, mode="r", *a, **kw):
        f = open(path, mode, *a, **kw)
        if "w" not in mode or self.target not in Path(path).name:
            return f
        self.seen += 1
        if self.seen != self.nth:
            return f
        code = self.code

        class Half:
            def __enter__(self):
                return self

            def __exit__(self, *exc):
                f.close()

            def write(self, data):
                f.write(data[: len(data) // 2])
                raise OSError(code, os.strerror(code))

            def __getattr__(self, name):
                return getattr(f, name)

        return Half()


# the writes of a run: a frame, the pvd index, the diagnostics table, the checkpoint, the summary
TARGETS = [("frame_", 3), ("particles.pvd", 2), ("diagnostics.csv", 4), ("checkpoint.h5", 3), ("summary.json", 1)]


@pytest.mark.slow
@pytest.mark.parametrize("code", [errno.ENOSPC, errno.EACCES])
@pytest.mark.parametrize("target,nth", TARGETS)
def test_a_failed_write_stops_cleanly_and_resumes(tmp_path, monkeypatch, reference, target, nth, code):
    out = tmp_path / "run"
    monkeypatch.setattr(atomic, "open", _Failing(target, nth, code), raising=False)
    with pytest.raises(OutputError) as err:
        shizuku.run(CASE, out=out, overrides=OVERRIDES)
    msg = str(err.value)
    assert err.value.exit_code == 4 and "\n" not in msg and "The run stopped at t =" in msg
    assert os.strerror(code) in msg and ("needed" in msg if code == errno.ENOSPC else "writable" in msg)
    monkeypatch.undo()
    _intact(out)
    if checkpoint.has_checkpoint(out):
        assert "resume" in msg
        shizuku.resume(out)
    else:
        assert "no checkpoint was written yet" in msg
        shizuku.run(CASE, out=out, overrides=OVERRIDES, force=True)
    _intact(out)
    _same(out, reference)


def test_the_output_directory_vanishes(tmp_path):
    out = tmp_path / "run"

    def remove(sim):
        if sim.step == 7:
            shutil.rmtree(out)

    with pytest.raises(OutputError) as err:
        shizuku.run(CASE, out=out, overrides=OVERRIDES, progress=remove)
    assert "restore the directory" in str(err.value) and err.value.exit_code == 4


def test_low_space_is_checked_before_each_output(tmp_path, monkeypatch, reference):
    """The free space is compared with what the last output row wrote: a warning when it runs
    low, a clean stop before writing when it would not hold another row."""
    out = tmp_path / "run"
    free = iter([10 ** 12, 10 ** 12, 10 ** 12, 500_000, 1])   # (a row here is ~0.15 MB)
    monkeypatch.setattr(output_mod, "free_bytes", lambda path: next(free))
    logs = []
    with pytest.raises(OutputError) as err:
        shizuku.run(CASE, out=out, overrides=OVERRIDES, log=logs.append)
    assert any(m.startswith("warning: the disk holding") and "more output rows" in m for m in logs), logs
    assert "nothing more was written" in str(err.value)
    monkeypatch.undo()
    n = _intact(out)
    s, meta = checkpoint.read(out / checkpoint.CHECKPOINT)
    assert meta["frame"] == n     # the checkpoint is the last row's
    shizuku.resume(out)
    _same(out, reference)


def _can_mount() -> bool:
    if sys.platform != "linux" or os.geteuid() != 0 or shutil.which("mount") is None:
        return False
    probe = Path("/tmp") / f"shizuku-mount-probe-{os.getpid()}"
    probe.mkdir(exist_ok=True)
    ok = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(probe)], capture_output=True).returncode == 0
    if ok:
        subprocess.run(["umount", str(probe)], capture_output=True)
    probe.rmdir()
    return ok


@pytest.mark.slow
@pytest.mark.skipif(not _can_mount(), reason="needs to mount a small tmpfs (root on Linux)")
def test_a_real_full_disk_then_resume(tmp_path):
    """The CLI on a 2.2 MB file system: exit 4 and one paragraph, the earlier frames and the last
    checkpoint intact; with more room, --resume finishes it bit for bit."""
    mnt = tmp_path / "small"
    mnt.mkdir()
    subprocess.run(["mount", "-t", "tmpfs", "-o", "size=2200k", "tmpfs", str(mnt)], check=True)
    try:
        ref = tmp_path / "ref"
        args = ["--set", "case.end_time=0.1", "--threads", "1", "--quiet"]
        subprocess.run(_cli("run", "hydrostatic", "--out", str(ref), *args), check=True)
        r = subprocess.run(_cli("run", "hydrostatic", "--out", str(mnt / "r"), *args), capture_output=True, text=True)
        assert r.returncode == 4, r.stderr
        err = [line for line in r.stderr.splitlines() if not line.startswith("warning")]
        assert len(err) == 1 and err[0].startswith("shizuku: error:") and "Traceback" not in r.stderr
        assert "MB free" in err[0] or "No space left" in err[0]
        _intact(mnt / "r")
        # read-only: the resumed run stops at its first write, exit 4, nothing changed
        before = {p: p.stat().st_mtime_ns for p in (mnt / "r").rglob("*")}
        subprocess.run(["mount", "-o", "remount,ro", str(mnt)], check=True)
        r = subprocess.run(_cli("run", "--resume", str(mnt / "r"), "--threads", "1", "--quiet"), capture_output=True,
                           text=True)
        assert r.returncode == 4 and "Read-only file system" in r.stderr and "Traceback" not in r.stderr, r.stderr
        assert {p: p.stat().st_mtime_ns for p in (mnt / "r").rglob("*")} == before
        subprocess.run(["mount", "-o", "remount,rw,size=16m", str(mnt)], check=True)
        r = subprocess.run(_cli("run", "--resume", str(mnt / "r"), "--threads", "1", "--quiet"), capture_output=True,
                           text=True)
        assert r.returncode == 0, r.stderr
        _intact(mnt / "r")
        _same(mnt / "r", ref)
    finally:
        subprocess.run(["umount", str(mnt)], capture_output=True)


# -- damaged checkpoints -------------------------------------------------------------------------

def _truncate(p: Path):
    os.truncate(p, p.stat().st_size // 2)


def _flip(p: Path):
    """One bit flipped in the middle of the stored positions (the file itself still reads)."""
    import h5py

    with h5py.File(p, "r") as f:
        d = f["particles/x"]
        at = d.id.get_offset() + d.id.get_storage_size() // 2
    b = bytearray(p.read_bytes())
    b[at] ^= 0x10
    p.write_bytes(bytes(b))


@pytest.mark.slow
@pytest.mark.parametrize("damage", [_truncate, _flip, os.remove])
def test_a_damaged_newest_checkpoint_falls_back(tmp_path, reference, damage):
    out = tmp_path / "run"
    shutil.copytree(reference, out)
    # back to the middle of the run: a checkpoint that is not the last
    shizuku.run(CASE, out=out, overrides={**OVERRIDES, "case.end_time": 0.02}, force=True)
    damage(out / checkpoint.CHECKPOINT)
    logs = []
    res = shizuku.resume(out, end_time=0.03, log=logs.append)
    assert res.summary["status"] == "completed"
    if damage is not os.remove:
        assert any("damaged" in m and "previous checkpoint" in m for m in logs), logs
    _intact(out)
    _same(out, reference)


def test_both_checkpoints_damaged_is_a_clear_error(tmp_path, reference):
    out = tmp_path / "run"
    shutil.copytree(reference, out)
    _truncate(out / checkpoint.CHECKPOINT)
    _flip(out / checkpoint.PREVIOUS)
    r = subprocess.run(_cli("run", "--resume", str(out)), capture_output=True, text=True)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert checkpoint.CHECKPOINT in r.stderr and checkpoint.PREVIOUS in r.stderr
    assert "cannot be read as HDF5" in r.stderr and "checksum" in r.stderr
    with pytest.raises(CheckpointError):
        checkpoint.read(out / checkpoint.PREVIOUS)


def test_a_changed_case_needs_force_to_resume(tmp_path, reference):
    out = tmp_path / "run"
    shutil.copytree(reference, out)
    cfg = out / "config.toml"
    text = cfg.read_text()
    assert "\nviscosity = 0.0001\n" in text
    cfg.write_text(text.replace("\nviscosity = 0.0001\n", "\nviscosity = 0.0002\n"))
    r = subprocess.run(_cli("run", "--resume", str(out), "--end-time", "0.035"), capture_output=True, text=True)
    assert r.returncode == 2 and "fluid.viscosity" in r.stderr and "--force" in r.stderr
    r = subprocess.run(_cli("run", "--resume", str(out), "--end-time", "0.035", "--force", "--quiet"),
                       capture_output=True, text=True)
    assert r.returncode == 0 and "warning: resuming with changed case.end_time, fluid.viscosity" in r.stderr


# -- signals in the middle of a checkpoint write ----------------------------------------------------

DRIVER = textwrap.dedent("""
    import os, signal, sys
    import shizuku
    from shizuku.io import checkpoint
    sig, nth, where = getattr(signal, sys.argv[1]), int(sys.argv[2]), sys.argv[3]
    calls = {"n": 0}
    real_rename, real_stage = checkpoint.rename, checkpoint.write_staged
    def stage(path, data):
        calls["n"] += 1
        if where == "staging" and calls["n"] == nth:
            os.kill(os.getpid(), sig)
        return real_stage(path, data)
    def rename(src, dst):
        if where == "between" and calls["n"] == nth and dst.name == checkpoint.PREVIOUS:
            real_rename(src, dst)
            os.kill(os.getpid(), sig)
            return
        real_rename(src, dst)
    checkpoint.write_staged, checkpoint.rename = stage, rename
    from shizuku.cli import main
    sys.argv = ["shizuku"] + sys.argv[4:]
    main()
""")


@pytest.mark.slow
@pytest.mark.parametrize("sig", ["SIGKILL", "SIGTERM"])
@pytest.mark.parametrize("where", ["staging", "between"])
def test_a_signal_during_a_checkpoint_write(tmp_path, sig, where):
    """Killed while the checkpoint is being staged, or between its two renames: the run dir
    keeps an intact checkpoint (the newest or the previous one), and --resume equals the
    uninterrupted run bit for bit."""
    driver = tmp_path / "driver.py"
    driver.write_text(DRIVER)
    ref = tmp_path / "ref"
    subprocess.run(_cli("run", CASE, "--out", str(ref), "--quiet", *ARGS), check=True)
    out = tmp_path / "run"
    r = subprocess.run([sys.executable, str(driver), sig, "4", where, "run", CASE, "--out", str(out), "--quiet",
                        *ARGS], capture_output=True, text=True)
    assert r.returncode == (-9 if sig == "SIGKILL" else 130), r.stderr
    assert checkpoint.has_checkpoint(out)
    r = subprocess.run(_cli("run", "--resume", str(out), "--quiet"), capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    _intact(out)
    _same(out, ref)


# -- steps that fail -----------------------------------------------------------------------------

def test_a_nan_in_the_state_heals(tmp_path):
    """A NaN put into one particle's velocity mid-run: the step fails, the run goes back to the
    last output row and takes it again with a smaller step, and completes; the retry is
    counted in diagnostics.csv and summary.json."""
    hit = {"done": False}

    def inject(sim):
        if not hit["done"] and sim.t > 0.012:
            sim.state.v[int(np.flatnonzero(sim.state.phase == LIQUID)[5]), 0] = math.nan
            hit["done"] = True

    logs = []
    res = shizuku.run(CASE, out=tmp_path / "run", overrides=OVERRIDES, progress=inject, log=logs.append)
    assert hit["done"] and res.summary["status"] == "completed" and res.summary["retries"] >= 1
    assert sum(read_csv(tmp_path / "run" / "diagnostics.csv")["retries"]) == res.summary["retries"]
    assert any("retry 1 of 3 from the last output row's state" in m for m in logs), logs
    assert np.isfinite(res.state.v).all()
    _intact(tmp_path / "run")


def test_a_step_that_keeps_failing_stops_after_the_retries(tmp_path):
    """A particle thrown out of the domain fails every retry: exit 3 after time.retries."""
    cfg = shizuku.load_case(CASE, {**OVERRIDES, "domain.lo": [-1.3e-3] * 3, "domain.hi": [1.3e-3] * 3,
                                   "body.0.velocity": [0.5, 0.0, 0.0]})
    with pytest.raises(SimulationError) as err:
        shizuku.run(cfg, out=tmp_path / "run")
    assert "after 3 retries" in str(err.value)
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["status"] == "failed" and summary["retries"] == 3
    _intact(tmp_path / "run")
    cfg = shizuku.load_case(CASE, {**OVERRIDES, "domain.lo": [-1.3e-3] * 3, "domain.hi": [1.3e-3] * 3,
                                   "body.0.velocity": [0.5, 0.0, 0.0], "time.retries": 0})
    with pytest.raises(SimulationError) as err:
        shizuku.run(cfg, out=tmp_path / "run0")
    assert "retries" not in str(err.value)
