"""The documentation that is built from the code: the API reference (pdoc, from the docstrings)
and the example notebook (executed with nbclient at its coarse settings)."""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

import shizuku

ROOT = Path(__file__).resolve().parents[2]
PUBLIC = [n for n in shizuku.__all__ if n != "__version__"]


def test_every_public_name_has_a_docstring_with_units():
    for name in PUBLIC:
        obj = getattr(shizuku, name)
        if isinstance(obj, dict):
            continue
        doc = obj.__doc__ or ""
        assert len(doc.strip().splitlines()) >= 2 or name.endswith("Error"), f"{name}: no docstring to speak of"
    # the functions that take or return physical quantities say their units and shapes
    for name, must in {"run": ["[s]", "Args:", "Raises:"], "resume": ["[s]", "Args:"],
                       "load_case": ["units", "Raises:"], "Result": ["(N, 3) [m]", "[Pa]", "[s]"],
                       "ParticleState": ["(N, 3) position [m]", "[m/s]", "[Pa]", "[degC]"]}.items():
        doc = getattr(shizuku, name).__doc__
        for m in must:
            assert m in doc, f"{name}'s docstring does not say {m!r}"


def test_api_reference_builds(tmp_path):
    pytest.importorskip("pdoc")
    env = dict(os.environ, PDOC_ALLOW_EXEC="1")
    r = subprocess.run([sys.executable, "-m", "pdoc", "shizuku", "-o", str(tmp_path)], capture_output=True,
                       text=True, env=env, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    html = (tmp_path / "shizuku.html").read_text()
    ids = set(re.findall(r'id="([A-Za-z_.]+)"', html))
    missing = [n for n in PUBLIC if n not in ids]
    assert not missing, f"not in the API reference: {missing}"
    for member in ("Result.state", "Result.summary", "ParticleState.x", "Config.h"):
        assert member in ids, member
    assert "threads for the kernels" in html


@pytest.mark.slow
def test_example_notebook_runs(tmp_path):
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    pytest.importorskip("ipykernel")
    for path in sorted((ROOT / "docs" / "examples").glob("*.ipynb")):
        nb = nbformat.read(path, as_version=4)
        client = nbclient.NotebookClient(nb, timeout=600, kernel_name="python3",
                                         resources={"metadata": {"path": str(tmp_path)}})
        client.execute()   # raises CellExecutionError, with the cell and its traceback, on any error
        text = "\n".join(o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []))
        assert "completed" in text, f"{path.name}: the run did not complete:\n{text}"
