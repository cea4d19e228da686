"""Property-based input robustness: malformed and random case files fed to
``shizuku check`` (its validation, ``--no-time``) and ``shizuku run`` give either a valid result
or one clean paragraph with exit status 2 — never a traceback, never a hang on an absurd particle count."""

from __future__ import annotations

import tomllib
from pathlib import Path

import tomli_w
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from shizuku.cli import main
from shizuku.config import builtin_cases

BASE = tomllib.loads(builtin_cases()["hydrostatic"].read_text())
BASE_TEXT = builtin_cases()["hydrostatic"].read_text()

scalars = st.one_of(
    st.integers(-10**6, 10**6), st.floats(allow_nan=True, allow_infinity=True), st.booleans(),
    st.text(max_size=8), st.sampled_from([0.0, -1.0, 1e-12, 1e-9, 1e-6, 1e-4, 1e12, 1e300, -1e300, 2**63, "1e-3"]),
    st.lists(st.floats(-1, 1, allow_nan=False), max_size=4))
SECTIONS = ["case", "numerics", "time", "solver", "physics", "fluid", "domain", "output", "shifting",
            "surface_tension", "relaxation", "bogus"]
KEYS = ["name", "end_time", "output_interval", "dx", "h_over_dx", "wall_layers", "skin", "cfl", "dt_max", "dt_min",
        "method", "density_tolerance", "max_iterations", "relaxation", "gravity", "density", "viscosity", "lo", "hi",
        "periodic", "frames", "coefficient", "fit_radius", "time", "analysis", "unknown_key"]


def _check_outcome(result):
    assert result.exception is None or isinstance(result.exception, SystemExit), result.output
    assert result.exit_code in (0, 2), (result.exit_code, result.output)
    out = result.output
    assert "Traceback" not in out
    if result.exit_code == 2:
        msg = out.strip()
        assert msg.startswith("shizuku: error:") or msg.startswith("Usage:") or "Error:" in msg, msg
        assert "\n\n" not in msg


def _run_cli(tmp: Path, text: str, *args):
    path = tmp / "case.toml"
    path.write_text(text)
    runner = CliRunner()
    return runner.invoke(main, [args[0], str(path), *args[1:]], catch_exceptions=True)


@settings(max_examples=250, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(st.tuples(st.integers(0, len(BASE_TEXT)), st.integers(0, 6), st.text(max_size=4)), max_size=4))
def test_mutated_toml_text(tmp_path, edits):
    """Character-level damage to a valid case file: syntax errors, broken values."""
    text = BASE_TEXT
    for pos, cut, ins in edits:
        pos = min(pos, len(text))
        text = text[:pos] + ins + text[pos + cut:]
    _check_outcome(_run_cli(tmp_path, text, "check", "--no-time"))


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(st.tuples(st.sampled_from(SECTIONS), st.sampled_from(KEYS), scalars), min_size=1, max_size=4))
def test_random_values_in_valid_case(tmp_path, changes):
    """Valid structure, random keys and values: unknown keys, wrong types, out-of-range and
    physically inconsistent settings."""
    tree = {k: (dict(v) if isinstance(v, dict) else v) for k, v in BASE.items()}
    for sec, key, val in changes:
        tree.setdefault(sec, {})
        if isinstance(tree[sec], dict):
            tree[sec][key] = val
    try:
        text = tomli_w.dumps(tree)
    except (TypeError, ValueError):   # NaN keys etc. that TOML cannot hold: not a case file
        return
    _check_outcome(_run_cli(tmp_path, text, "check", "--no-time"))


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(dx=st.sampled_from([2e-3, 2.5e-3, 1e-2, 5e-2, -1e-3, 0.0]),
       end=st.sampled_from([1e-3, 2e-3, 0.0, -1.0]),
       visc=st.sampled_from([1e-3, 0.0, -1e-3, 1e3]),
       tol=st.sampled_from([1e-3, 1e-2, 0.0, 0.6]))
def test_random_small_runs(tmp_path, dx, end, visc, tol):
    """Tiny real runs with random settings: a valid run or a clean error, never a traceback."""
    tree = {k: (dict(v) if isinstance(v, dict) else v) for k, v in BASE.items()}
    tree["numerics"]["dx"] = dx
    tree["case"]["end_time"] = end
    tree["case"]["output_interval"] = 1e-3
    tree["fluid"]["viscosity"] = visc
    tree.setdefault("solver", {})["density_tolerance"] = tol
    out = tmp_path / "out"
    result = _run_cli(tmp_path, tomli_w.dumps(tree), "run", "--out", str(out), "--force", "--quiet")
    assert result.exit_code in (0, 2, 3), result.output
    assert result.exception is None or isinstance(result.exception, SystemExit), result.output
    assert "Traceback" not in result.output


STRUCTURE_CASES = ["hydrostatic", "dam-break", "sessile-droplet", "film-solidification"]
TREES = {c: tomllib.loads(builtin_cases()[c].read_text()) for c in STRUCTURE_CASES}
OPS = ["drop", "empty", "scalar", "list", "no_bodies", "empty_body", "extra_body", "body_no_key", "body_bad_shape",
       "no_walls", "empty_wall", "wall_elsewhere", "body_outside"]


def _mutate(tree: dict, op: str, section: str, k: int) -> dict:
    import copy

    t = copy.deepcopy(tree)
    bodies, walls = t.get("body", []), t.get("wall", [])
    if op == "drop":
        t.pop(section, None)
    elif op == "empty":
        t[section] = {}
    elif op == "scalar":
        t[section] = 3
    elif op == "list":
        t[section] = [1, 2]
    elif op == "no_bodies":
        t["body"] = []
    elif op == "empty_body":
        t["body"] = bodies + [{}]
    elif op == "extra_body" and bodies:
        t["body"] = bodies + [copy.deepcopy(bodies[k % len(bodies)])]
    elif op == "body_no_key" and bodies:
        b = bodies[k % len(bodies)]
        if b:   # (an empty body from "empty_body" has no key left to remove)
            b.pop(sorted(b)[k % len(b)])
    elif op == "body_bad_shape" and bodies:
        bodies[k % len(bodies)]["shape"] = "cube"
    elif op == "no_walls":
        t["wall"] = []
    elif op == "empty_wall":
        t["wall"] = walls + [{}]
    elif op == "wall_elsewhere" and walls:
        w = walls[k % len(walls)]
        if w.get("shape") == "box":
            w["lo"], w["hi"] = [10.0, 10.0, 10.0], [11.0, 11.0, 11.0]
    elif op == "body_outside" and bodies:
        b = bodies[k % len(bodies)]
        for key in ("center", "lo", "hi"):
            if key in b:
                b[key] = [v + 100.0 for v in b[key]]
    return t


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(case=st.sampled_from(STRUCTURE_CASES), ops=st.lists(st.tuples(st.sampled_from(OPS), st.sampled_from(SECTIONS),
                                                                      st.integers(0, 7)), min_size=1, max_size=3))
def test_structural_mutations(tmp_path, case, ops):
    """Missing, empty, mistyped and repeated sections and array-of-table entries: a clean
    paragraph and exit 2 (or a valid case), and no output directory from a case that is refused."""
    tree = TREES[case]
    for op, section, k in ops:
        tree = _mutate(tree, op, section, k)
    text = tomli_w.dumps(tree)
    checked = _run_cli(tmp_path, text, "check", "--no-time")
    _check_outcome(checked)
    if checked.exit_code == 0:
        return   # (a valid case: the runs of valid cases are tested elsewhere)
    import tempfile

    out = Path(tempfile.mkdtemp(dir=tmp_path)) / "out"   # (one per example: tmp_path is shared by them)
    result = _run_cli(tmp_path, text, "run", "--out", str(out), "--quiet")
    assert result.exit_code == 2, result.output
    assert not out.exists(), f"a refused case made its output directory:\n{result.output}"
    assert "Traceback" not in result.output and "\n\n" not in result.output.strip()


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(case=st.sampled_from(STRUCTURE_CASES), k=st.integers(0, 50))
def test_repeated_sections(tmp_path, case, k):
    """A section header written twice (TOML forbids it): the error names the line."""
    lines = builtin_cases()[case].read_text().splitlines()
    headers = [i for i, s in enumerate(lines) if s.startswith("[") and not s.startswith("[[")]
    i = headers[k % len(headers)]
    text = "\n".join(lines + ["", lines[i], "# repeated"]) + "\n"
    result = _run_cli(tmp_path, text, "check", "--no-time")
    _check_outcome(result)
    assert result.exit_code == 2 and "twice" in result.output and "line" in result.output
