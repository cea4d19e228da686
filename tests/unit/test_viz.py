"""``shizuku plot`` (matplotlib, in the test extra) and ``shizuku render`` (pyvista, the viz extra:
skipped where it is not installed) on a short real run; a missing extra is a clean error."""

import importlib.util

import pytest
from click.testing import CliRunner

import shizuku
from shizuku.cli import main


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("drop")
    shizuku.run("static-droplet", out=out, end_time=0.004,
                overrides={"case.output_interval": 0.002, "numerics.dx": 2.5e-4})
    return out


def test_plot_writes_pngs(run_dir):
    r = CliRunner().invoke(main, ["plot", str(run_dir)])
    assert r.exit_code == 0, r.output
    names = {p.split("/")[-1] for p in r.output.split()}
    assert {"solver.png", "time_step.png", "energy.png", "drop_axes.png", "aspect_ratio.png"} <= names
    for p in r.output.split():
        with open(p, "rb") as f:
            assert f.read(8) == b"\x89PNG\r\n\x1a\n"


def test_plot_of_a_non_result_is_a_clean_error(tmp_path):
    r = CliRunner().invoke(main, ["plot", str(tmp_path)])
    assert r.exit_code == 2 and "diagnostics.csv" in r.output and "Traceback" not in r.output


@pytest.mark.skipif(importlib.util.find_spec("pyvista") is None, reason="viz extra (pyvista) not installed")
def test_render_pngs_and_gif(run_dir, tmp_path):
    r = CliRunner().invoke(main, ["render", str(run_dir), "--color", "Pressure", "--out", str(tmp_path)])
    assert r.exit_code == 0, r.output
    files = r.output.split()
    assert any(f.endswith(".gif") for f in files)
    assert sum(f.endswith(".png") for f in files) >= 2
    r = CliRunner().invoke(main, ["render", str(run_dir), "--color", "NoSuchArray", "--out", str(tmp_path)])
    assert r.exit_code == 2 and "point array" in r.output


@pytest.mark.skipif(importlib.util.find_spec("pyvista") is None, reason="viz extra (pyvista) not installed")
def test_render_mp4_movie(run_dir, tmp_path):
    movie = tmp_path / "movies" / "drop.mp4"
    r = CliRunner().invoke(main, ["render", str(run_dir), "--movie", str(movie), "--fps", "5", "--out", str(tmp_path)])
    assert r.exit_code == 0, r.output
    assert str(movie) in r.output.split()
    assert movie.read_bytes()[4:8] == b"ftyp" and movie.stat().st_size > 1000
    assert not [f for f in tmp_path.rglob(".*")], "temporary files left behind"


def _pngs(tmp_path, n=4, size=(64, 48)):
    from PIL import Image

    files = []
    for i in range(n):
        f = tmp_path / f"f{i}.png"
        Image.new("RGB", size, (40 * i, 100, 200 - 40 * i)).save(f)
        files.append(f)
    return files


def test_write_movie_mp4_and_gif(tmp_path):
    pytest.importorskip("imageio_ffmpeg")
    import imageio_ffmpeg

    from shizuku import viz

    files = _pngs(tmp_path)
    mp4 = viz.write_movie(files, tmp_path / "m.mp4", fps=4)
    reader = imageio_ffmpeg.read_frames(str(mp4))
    meta = next(reader)
    frames = list(reader)
    assert meta["size"] == (64, 48) and len(frames) == 4 and abs(meta["fps"] - 4) < 1e-6
    gif = viz.write_movie(files, tmp_path / "m.gif", fps=4)
    assert gif.read_bytes()[:6] == b"GIF89a"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f0.png", "f1.png", "f2.png", "f3.png", "m.gif", "m.mp4"]


def test_movie_of_an_unknown_kind_is_a_clean_error(run_dir, tmp_path):
    r = CliRunner().invoke(main, ["render", str(run_dir), "--movie", str(tmp_path / "x.avi")])
    assert r.exit_code == 2 and ".mp4 or .gif" in r.output and "Traceback" not in r.output
    r = CliRunner().invoke(main, ["render", str(run_dir), "--movie", str(tmp_path / "x.mp4"), "--no-movie"])
    assert r.exit_code == 2 and "exclude each other" in r.output
