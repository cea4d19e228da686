"""``shizuku validate --quick``: every row of the SPEC §4 table is measured and passes, and the
command reports the rows it ran.

Each row is its own test (they run side by side under pytest-xdist; the droplet collision's row
alone takes minutes), and the command itself is tested on the operator rows it can run in
seconds, with ``--only``."""

import json
import math
from dataclasses import asdict
from pathlib import Path

import pytest
from click.testing import CliRunner

from shizuku.cli import main
from shizuku.run import strict_json
from shizuku.validation import CHECKS, check_key, run_check, select_checks


def test_the_table_has_its_twelve_rows():
    assert len(CHECKS) == 12
    assert len({check_key(fn) for fn in CHECKS}) == 12


# the droplet collision's row first: it takes longest, and the others fill the other workers
ROWS = sorted(CHECKS, key=lambda fn: check_key(fn) != "collision")


@pytest.mark.heavy
@pytest.mark.parametrize("fn", ROWS, ids=check_key)
def test_quick_row_passes(tmp_path, fn):
    c = run_check(fn, True, tmp_path)
    assert c.status == "pass", (c.name, c.measured)
    assert c.name and c.reference and c.target and c.measured
    assert c.error is None or math.isfinite(c.error), c.measured
    strict_json(asdict(c))   # the report's row is JSON (no NaN or infinity)
    if c.plot:
        assert Path(c.plot).is_file(), c.plot


def test_the_command_reports_the_rows_it_ran(tmp_path):
    only = ["kernel", "neighbours", "curvature"]
    r = CliRunner().invoke(main, ["validate", "--quick", "--out", str(tmp_path), *sum((["--only", k] for k in only), [])])
    assert "Traceback" not in r.output

    def no_nan(token):
        raise AssertionError(f"report.json holds {token}: not JSON")

    rows = json.loads((tmp_path / "report.json").read_text(), parse_constant=no_nan)
    assert [c["name"] for c in rows] == ["kernel", "neighbour search", "curvature of a sphere and an ellipsoid"]
    assert all(c["status"] == "pass" for c in rows), rows
    md = (tmp_path / "report.md").read_text()
    assert "3 of 3 checks pass" in md and all(c["name"] in md for c in rows)
    assert (tmp_path / "report.html").exists()
    assert r.exit_code == 0, r.output


def test_only_names_every_row_and_refuses_an_unknown_one(tmp_path):
    help_text = CliRunner().invoke(main, ["validate", "--help"]).output
    assert all(check_key(fn) in help_text for fn in CHECKS)
    assert select_checks(()) == list(CHECKS)
    assert select_checks(["sessile", "kernel"]) == [CHECKS[0], CHECKS[-1]]   # the table's order
    r = CliRunner().invoke(main, ["validate", "--out", str(tmp_path / "v"), "--only", "colision"])
    assert r.exit_code == 2
    assert "colision" in r.output and "collision" in r.output and "Traceback" not in r.output
