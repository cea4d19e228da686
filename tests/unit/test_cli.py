"""Bad input: one paragraph, non-zero exit, no traceback."""

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def shizuku(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "shizuku.cli", *args], capture_output=True, text=True, cwd=cwd)


def _case(tmp_path, text):
    p = tmp_path / "case.toml"
    p.write_text(text)
    return str(p)


BASE = """
[numerics]
dx = 1e-3
[[body]]
shape = "box"
lo = [0, 0, 0]
hi = [0.004, 0.004, 0.004]
"""


@pytest.mark.parametrize("text, needle", [
    (BASE + "\n[fluid]\nviscosityy = 1.0\n", "fluid.viscosityy"),
    (BASE + "\n[fluid]\nviscosity = -1.0\n", "fluid.viscosity"),
    (BASE.replace("dx = 1e-3", "dx = 0.01"), "larger than the body"),
    ("[case\nname=1", "not valid TOML"),
    (BASE + "\n[case]\nend_time = 0\n", "case.end_time"),
    (BASE + "\n[case]\nanalysis = \"hydrostatic\"\n[physics]\ngravity = [0, 0, 0]\n", "needs gravity"),
])
def test_bad_case_files(tmp_path, text, needle):
    r = shizuku("check", _case(tmp_path, text))
    assert r.returncode == 2, r.stderr
    assert needle in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    r = shizuku("run", _case(tmp_path, text), "--out", str(tmp_path / "out"))
    assert r.returncode == 2 and "Traceback" not in r.stderr


def test_toml_syntax_error_names_line_and_column(tmp_path):
    r = shizuku("check", _case(tmp_path, '[case]\nname = "x"\nend_time = 1.0 1\n'))
    assert r.returncode == 2 and "not valid TOML" in r.stderr and "(at line 3, column 16)" in r.stderr, r.stderr


def test_unknown_case_and_missing_file(tmp_path):
    r = shizuku("run", "no-such-case", "--out", str(tmp_path / "o"))
    assert r.returncode == 2 and "unknown case" in r.stderr and "Traceback" not in r.stderr
    r = shizuku("check", str(tmp_path / "missing.toml"))
    assert r.returncode == 2 and "does not exist" in r.stderr and "Traceback" not in r.stderr


def test_bad_override(tmp_path):
    r = shizuku("check", "hydrostatic", "--set", "fluid.viscosity=-3")
    assert r.returncode == 2 and "fluid.viscosity" in r.stderr and "Traceback" not in r.stderr


def test_cases_and_check_list_units():
    r = shizuku("cases")
    assert r.returncode == 0
    for name in ("hydrostatic", "poiseuille", "dam-break"):
        assert name in r.stdout
    r = shizuku("check", "poiseuille")
    assert r.returncode == 0 and "[Pa s]" in r.stdout and "# particles:" in r.stdout


def test_refuses_non_empty_out(tmp_path):
    (tmp_path / "x").write_text("keep me")
    r = shizuku("run", "hydrostatic", "--out", str(tmp_path))
    assert r.returncode == 2 and "not empty" in r.stderr
    assert (tmp_path / "x").read_text() == "keep me"


@pytest.mark.parametrize("args, needles", [
    (["check", "static-droplett"], ["unknown case 'static-droplett'", "did you mean 'static-droplet'?"]),
    (["check", "static-droplet", "--set", "fluid.viscosty=1e-3"],
     ["invalid override on the command line", "--set key 'fluid.viscosty'", "did you mean 'viscosity'?"]),
    (["check", "static-droplet", "--set", "fluids.viscosity=1e-3"], ["unknown section", "did you mean 'fluid'?"]),
    (["check", "static-droplet", "--set", "body.0.radiuss=1e-3"], ["body.0.radiuss", "did you mean 'radius'?"]),
    (["check", "static-droplet", "--set", "fluid.viscosity=-1"], ["on the command line", "fluid.viscosity"]),
])
def test_did_you_mean_and_the_command_line(args, needles):
    """In-process (the CLI prints the CaseError's text after 'shizuku: error:', exit 2; the
    subprocess tests above show that path)."""
    from shizuku.config import load_case
    from shizuku.errors import CaseError

    with pytest.raises(CaseError) as err:
        load_case(args[1], [a for a in args[3:4]])
    for n in needles:
        assert n in str(err.value), (n, str(err.value))


def test_a_key_in_the_file_is_blamed_on_the_file(tmp_path):
    r = shizuku("check", _case(tmp_path, BASE + "\n[fluid]\nviscosty = 1.0\n"))
    assert r.returncode == 2 and "invalid case file" in r.stderr and "on the command line" not in r.stderr
    assert "did you mean 'viscosity'?" in r.stderr


@pytest.mark.slow   # runs the solver in a subprocess
def test_summary_is_strict_json_with_status_and_reason(tmp_path):
    """summary.json parses with a strict parser (no NaN or Infinity) and says why the run ended; a
    resume past the end time warns."""
    import json

    out = tmp_path / "run"
    r = shizuku("run", "static-droplet", "--out", str(out), "--end-time", "0.004", "--quiet")
    assert r.returncode == 0, r.stderr
    text = (out / "summary.json").read_text()
    s = json.loads(text, parse_constant=lambda c: pytest.fail(f"summary.json holds {c}"))
    assert s["status"] == "completed" and "end time" in s["reason"]
    assert s["oscillation_period"] is None   # not defined for so short a run: null, not NaN
    r = shizuku("run", "--resume", str(out))
    assert r.returncode == 0 and "already at t = 0.004 s" in r.stderr


def test_check_prints_a_case_file_that_runs_unchanged():
    """describe (what `shizuku check` prints) is valid TOML that validates to the same configuration,
    for every built-in case."""
    import tomllib

    from shizuku.config import builtin_cases, config_from_tree, describe, load_case

    for name in builtin_cases():
        cfg = load_case(name)
        assert config_from_tree(tomllib.loads(describe(cfg)), name) == cfg, name


def test_new_writes_a_commented_case_from_another(tmp_path):
    from shizuku.config import load_case

    r = shizuku("new", "mine", "--from", "static-droplet", "--set", "fluid.viscosity=1e-3", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    text = (tmp_path / "mine.toml").read_text()
    assert "# [Pa s] default 0.001: dynamic viscosity mu" in text
    cfg, ref = load_case(tmp_path / "mine.toml"), load_case("static-droplet", {"fluid.viscosity": 1e-3})
    assert cfg.case.name == "mine" and cfg.model_copy(update={"case": ref.case}) == ref
    r = shizuku("new", "mine", "--from", "static-droplet", cwd=tmp_path)
    assert r.returncode == 2 and "exists" in r.stderr
    r = shizuku("new", "other", "--from", "static-droplett", cwd=tmp_path)
    assert r.returncode == 2 and "did you mean 'static-droplet'?" in r.stderr and not (tmp_path / "other.toml").exists()


@pytest.mark.slow   # runs the solver in a subprocess
def test_threads_option(tmp_path):
    r = shizuku("run", "static-droplet", "--out", str(tmp_path / "a"), "--end-time", "0.002", "--threads", "0")
    assert r.returncode == 2 and "threads = 0 is outside 1 .." in r.stderr and not (tmp_path / "a").exists()
    r = shizuku("run", "static-droplet", "--out", str(tmp_path / "b"), "--end-time", "0.002", "--threads", "1",
                "--quiet")
    assert r.returncode == 0, r.stderr


def test_compile_notice_knows_the_cache(tmp_path, monkeypatch):
    """run.kernels_cached finds numba's index of the correction's kernels in a package tree."""
    import numba

    from shizuku.run import kernels_cached

    monkeypatch.setattr(numba.config, "CACHE_DIR", "", raising=False)

    assert not kernels_cached(tmp_path)
    (tmp_path / "physics" / "__pycache__").mkdir(parents=True)
    (tmp_path / "physics" / "__pycache__" / "pressure_correction.correct_positions-480.py311.nbi").write_bytes(b"")
    assert kernels_cached(tmp_path)


def test_plain_progress_lines_carry_elapsed_time_and_eta(capsys):
    """Not a terminal: each line has the simulated time, the percentage, elapsed time and ETA,
    counted from the first step seen (a resumed run starts its clock at its checkpoint)."""
    import time
    from types import SimpleNamespace

    from shizuku.cli import _Progress

    prog = _Progress(1.0, tty=False, every=0.0)
    info = SimpleNamespace(sweeps=3, density_error=1e-4)
    prog(SimpleNamespace(t=0.5, dt_last=0.01, step=1, lim_name="cfl", last_info=info))   # resumed at t = 0.49
    time.sleep(0.2)
    prog(SimpleNamespace(t=0.75, dt_last=0.01, step=2, lim_name="cfl", last_info=info))
    lines = capsys.readouterr().err.strip().splitlines()
    assert "t = 0.75 / 1 s (75.0 %)" in lines[-1] and "elapsed 0:00:00" in lines[-1]
    assert "ETA 0:00:00" in lines[-1] and "step 2" in lines[-1]
    assert len(lines[-1].split("  step")[0]) <= 80


def test_run_estimate_of_steps_time_and_disk(tmp_path, monkeypatch):
    """The estimate printed after the first steps: steps from the last dt, time from their cost,
    frames from the last frame's size; a warning when the disk has less room than that."""
    import shutil
    from types import SimpleNamespace

    from shizuku.cli import run_estimate

    (tmp_path / "frames").mkdir()
    (tmp_path / "frames" / "frame_00000.vtu").write_bytes(b"x" * 500_000)
    sim = SimpleNamespace(t=0.1, dt_last=1e-3, out=tmp_path, cfg=SimpleNamespace(case=SimpleNamespace(output_interval=0.1)))
    line = run_estimate(sim, 1.1, wall=2.0, steps=20)
    assert "~1e+03 steps more" in line and "~0:01:40 of stepping" in line and "~5 MB more of frames" in line
    assert "warning" not in line
    monkeypatch.setattr(shutil, "disk_usage", lambda p: SimpleNamespace(total=1, used=0, free=1_000_000))
    assert "the disk will fill before the end" in run_estimate(sim, 1.1, wall=2.0, steps=20)


@pytest.mark.slow   # runs the solver in a subprocess
def test_resume_may_change_the_end_time_and_the_output_interval(tmp_path):
    import csv

    out = tmp_path / "r"
    assert shizuku("run", "static-droplet", "--out", str(out), "--end-time", "0.02", "--quiet").returncode == 0
    r = shizuku("run", "--resume", str(out), "--set", "case.end_time=0.04", "--set", "case.output_interval=0.005",
                "--quiet")
    assert r.returncode == 0, r.stderr
    times = [float(row["time"]) for row in csv.DictReader(open(out / "diagnostics.csv"))]
    assert times == pytest.approx([0.0, 0.01, 0.02, 0.03, 0.035, 0.04])
    r = shizuku("run", "--resume", str(out), "--set", "fluid.viscosity=1")
    assert r.returncode == 2 and "case.output_interval" in r.stderr


@pytest.mark.slow   # runs the solver in a subprocess
def test_check_estimates_steps_and_disk(tmp_path):
    """`shizuku check` ends with an estimate; its frame size is the run's to within 2 % and its
    step count a lower bound."""
    import json
    import re

    r = shizuku("check", "static-droplet", "--set", "case.end_time=0.02")
    assert r.returncode == 0, r.stderr
    m = re.search(r"at least ([0-9.e+]+) steps .* writes ~([0-9.]+) MB of frames", r.stdout)
    assert m, r.stdout[-400:]
    out = tmp_path / "r"
    assert shizuku("run", "static-droplet", "--out", str(out), "--end-time", "0.02", "--quiet").returncode == 0
    frames = sum(f.stat().st_size for f in (out / "frames").glob("frame_*.vtu"))
    assert abs(float(m.group(2)) * 1e6 / frames - 1) < 0.02
    summary = json.loads((out / "summary.json").read_text())
    assert float(m.group(1)) <= summary["steps"]
    # the run time from the timed first steps: within a factor of three of the run's own stepping
    m = re.search(r"# run time: ~(\d+):(\d\d):(\d\d) of stepping here on (\d+) thread.*\(~([0-9.e+]+) steps of "
                  r"([0-9.e+-]+) ms", r.stdout)
    assert m, r.stdout[-400:]
    est = float(m.group(5)) * float(m.group(6)) * 1e-3
    assert 1 / 3 < est / summary["wall_time_s"] < 3, (est, summary["wall_time_s"])
    r = shizuku("check", "static-droplet", "--no-time")
    assert r.returncode == 0 and "# run time" not in r.stdout and "# estimate" in r.stdout


def test_the_shared_cores_warning_counts_the_threads_that_will_run(monkeypatch):
    """The load-average warning counts the threads the run will use (--threads, else numba's
    NUMBA_NUM_THREADS), not every core."""
    import os

    import numba

    from shizuku.cli import _warn_if_shared

    monkeypatch.setattr(os, "getloadavg", lambda: (1.5, 1.5, 1.5))
    monkeypatch.setattr(os, "cpu_count", lambda: 2)
    monkeypatch.setattr(numba.config, "NUMBA_NUM_THREADS", 1)
    said = []
    _warn_if_shared(said.append, None)
    assert said == []   # 1.5 + 1 thread on 2 cores: not shared
    _warn_if_shared(said.append, 2)
    assert len(said) == 1 and "with 2 thread(s) more" in said[0]
    monkeypatch.setattr(numba.config, "NUMBA_NUM_THREADS", 2)
    _warn_if_shared(said.append, None)
    assert len(said) == 2
