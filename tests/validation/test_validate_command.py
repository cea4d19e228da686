"""``shizuku validate --quick`` runs the SPEC §4 table and reports every row: the
implemented checks are measured, none left out; the exit status says whether all pass, and all
must pass."""

import json

from click.testing import CliRunner

from shizuku.cli import main
from shizuku.validation import CHECKS


def test_validate_quick_lists_every_check(tmp_path):
    r = CliRunner().invoke(main, ["validate", "--quick", "--out", str(tmp_path)])
    assert "Traceback" not in r.output
    def no_nan(token):
        raise AssertionError(f"report.json holds {token}: not JSON")

    rows = json.loads((tmp_path / "report.json").read_text(), parse_constant=no_nan)
    assert len(rows) == len(CHECKS) == 12
    by = {c["name"]: c for c in rows}
    for name in ("kernel", "neighbour search", "hydrostatic tank at rest", "Poiseuille flow (periodic)",
                 "curvature of a sphere and an ellipsoid", "heat conduction", "solidification", "energy"):
        assert by[name]["status"] == "pass", by[name]
    md = (tmp_path / "report.md").read_text()
    assert all(c["name"] in md for c in rows)
    assert (tmp_path / "report.html").exists()
    failed = [c["name"] for c in rows if c["status"] != "pass"]
    assert r.exit_code == (0 if not failed else 1)
    assert not failed, f"validate --quick: failing rows {failed}"   # --quick passes in CI
