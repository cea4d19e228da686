"""kernel_cache.drop_stale: numba's cached kernels are dropped when any source of the package changes."""

from shizuku.kernel_cache import STAMP, drop_stale


def _package(tmp_path):
    (tmp_path / "physics" / "__pycache__").mkdir(parents=True)
    (tmp_path / "neighbors.py").write_text("A = 1\n")
    (tmp_path / "physics" / "pressure_correction.py").write_text("B = 2\n")
    return tmp_path


def _cached(pkg):
    f = pkg / "physics" / "__pycache__" / "pressure_correction.correction_loop-444.py311.nbi"
    f.write_bytes(b"index")
    (f.with_suffix(".1.nbc")).write_bytes(b"code")
    return f


def test_kept_while_the_sources_are_unchanged(tmp_path):
    pkg = _package(tmp_path)
    assert drop_stale(pkg)            # no stamp yet: whatever is cached is of unknown sources
    assert (pkg / "__pycache__" / STAMP).is_file()
    f = _cached(pkg)
    assert not drop_stale(pkg)
    assert f.is_file() and f.with_suffix(".1.nbc").is_file()


def test_dropped_when_another_module_changes(tmp_path):
    # the cached kernel's own module is unchanged: numba alone would keep it
    pkg = _package(tmp_path)
    drop_stale(pkg)
    f = _cached(pkg)
    (pkg / "neighbors.py").write_text("A = 3\n")
    assert drop_stale(pkg)
    assert not f.exists() and not f.with_suffix(".1.nbc").exists()
    g = _cached(pkg)
    assert not drop_stale(pkg)
    assert g.is_file()
