"""Pictures of results: ``shizuku render`` (particles, pyvista off-screen) and ``shizuku plot``
(diagnostics, matplotlib).  Both are optional (``pip install 'shizuku[viz]'``).

The vtk wheel renders headless through EGL; ``VTK_DEFAULT_OPENGL_WINDOW=vtkEGLRenderWindow`` is
set before vtk is imported so it does not warn about a missing X server.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from .errors import CaseError
from .io.diagnostics import read_csv
from .io.vtk import read_pvd
from .timestep import REPORTED

UNITS = {"Pressure": "Pa", "Density": "kg/m^3", "Temperature": "degC", "Velocity": "m/s", "Tag": "-",
         "Phase": "-", "Id": "-", "Surface": "-"}
# cameras (analysis.CaseAnalysis.view names one per case): (view direction, view-up)
VIEWS = {
    "xz": ((0.0, -1.0, 0.0), (0.0, 0.0, 1.0)),     # looking along +y: x to the right, z up
    "yz": ((1.0, 0.0, 0.0), (0.0, 0.0, 1.0)),
    "xy": ((0.0, 0.0, -1.0), (0.0, 1.0, 0.0)),
    "iso": ((-0.5, 1.5, -0.8), (0.0, 0.0, 1.0)),     # from the -y side, above: x to the right
}


def _need(module: str):
    try:
        return __import__(module)
    except ImportError:
        raise CaseError(f"this command needs {module}, an optional extra: install it with "
                        f"pip install 'shizuku[viz]'") from None


def _frames(run_dir: Path) -> list[tuple[float, Path]]:
    pvd = run_dir / "particles.pvd"
    if not pvd.exists():
        raise CaseError(f"{str(run_dir)!r} holds no particles.pvd: is it a shizuku output directory "
                        "written with output.frames = true?")
    return [(t, run_dir / name) for t, name in read_pvd(pvd)]


def _pick(frames, times: list[float] | None, every: bool) -> list[tuple[float, Path]]:
    if every or not times:
        if every:
            return frames
        # default: four evenly spread frames, first and last included
        idx = sorted({round(i * (len(frames) - 1) / 3) for i in range(4)})
        return [frames[i] for i in idx]
    out = []
    for t in times:
        out.append(min(frames, key=lambda f: abs(f[0] - t)))
    return out


def _case(run_dir: Path):
    """The run's registered analysis.CaseAnalysis (its plots and camera), from its config.toml."""
    from .analysis import ANALYSES
    try:
        import tomllib
        name = tomllib.loads((run_dir / "config.toml").read_text()).get("case", {}).get("analysis", "none")
    except (OSError, ValueError):
        name = "none"
    return ANALYSES[name] if name in ANALYSES else ANALYSES["none"]


def render(run_dir: Path, *, color: str = "Tag", times: list[float] | None = None, every: bool = False,
           movie: bool | str | Path = True, out_dir: Path | None = None, view: str | None = None,
           walls: str = "faint", size: tuple[int, int] = (1200, 900),
           clim: tuple[float, float] | None = None, fps: float = 12.0) -> dict:
    """PNG snapshots of a result directory, and a movie of every frame.

    ``run_dir``: a directory written by ``shizuku run``; ``color``: the point array that colours
    the particles (``Tag``, ``Pressure`` [Pa], ``Velocity`` [m/s, its magnitude], ``Temperature``
    [degC], ...); ``times``: simulated times [s] of the snapshots (the nearest frames; default four
    spread over the run); ``every``: a PNG of every frame; ``movie``: True for an animated GIF in
    ``out_dir``, False for none, or a path ending in ``.mp4`` (H.264, through the ffmpeg that the
    ``imageio-ffmpeg`` wheel carries: no system ffmpeg needed) or ``.gif``; ``view``: camera
    (``xz``, ``yz``, ``xy``, ``iso``; default the case's); ``size``: PNG size in pixels (width,
    height); ``clim``: colour range in the array's unit (default: the first and last frames'
    range); ``fps``: movie frames per second.

    Returns ``{"png": [paths], "movie": path or None}``."""
    run_dir = Path(run_dir)
    frames = _frames(run_dir)
    if not frames:
        raise CaseError(f"{str(run_dir)!r} has no frames yet.")
    if movie not in (True, False, None):
        movie_kind(Path(movie))   # (before anything is drawn)
    os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    pv = _need("pyvista")
    pv.OFF_SCREEN = True
    out_dir = Path(out_dir) if out_dir else run_dir / "render"
    out_dir.mkdir(parents=True, exist_ok=True)
    view = view or _case(run_dir).view
    movie_path = None if movie is False or movie is None else (
        out_dir / f"{color.lower()}.gif" if movie is True else Path(movie))
    kind = movie_kind(movie_path) if movie_path is not None else None
    if view not in VIEWS:
        raise CaseError(f"unknown view {view!r}; known: {sorted(VIEWS)}")
    first = pv.read(frames[0][1])
    if color not in first.point_data:
        raise CaseError(f"{color!r} is not a point array of the frames; they have {sorted(first.point_data)}")
    # fixed colour range and camera over the whole run (from the first and last frames)
    last = pv.read(frames[-1][1])
    liq0 = _liquid(first)
    if clim is None:
        vals = np.concatenate([_scalar(_liquid(m), color) for m in (first, last)])
        clim = (float(np.nanmin(vals)), float(np.nanmax(vals))) if vals.size else (0.0, 1.0)
        if clim[0] == clim[1]:
            clim = (clim[0] - 0.5, clim[1] + 0.5)
    bounds = _bounds([first, last])
    static_walls = run_dir / "frames" / "walls.vtu"   # written once when the frames omit the walls
    wall_mesh = pv.read(static_walls) if static_walls.exists() else None
    stripes = color == "Tag" and np.unique(_scalar(liq0, "Tag")).size > 2
    if stripes:
        clim = (0.0, 1.0)
    pngs = []

    def draw(t, path, target, size=size):
        mesh = pv.read(path)
        p = pv.Plotter(off_screen=True, window_size=size)
        p.set_background("white")
        liq = _phase(mesh, 0)
        solid = _phase(mesh, 1)
        if color != "Tag" and solid.n_points:    # solids share the colour scale; with Tag they get their own colour
            liq = _liquid(mesh)
            solid = None
        if liq.n_points:
            sc = _scalar(liq, color)
            if stripes:
                sc = np.mod(sc, 2.0)    # bands: alternate two colours
            liq.point_data["_c"] = sc
            p.add_mesh(liq, scalars="_c", render_points_as_spheres=True, point_size=_point_size(liq0, bounds, size),
                       cmap="viridis" if color != "Tag" else "coolwarm", clim=clim, show_scalar_bar=True,
                       scalar_bar_args={"title": f"{color} [{UNITS.get(color, '-')}]", "vertical": True,
                                        "color": "black", "position_x": 0.88, "position_y": 0.15,
                                        "height": 0.7, "width": 0.06, "fmt": "%.3g"},
                       smooth_shading=True)
        if solid is not None and solid.n_points:
            p.add_mesh(solid, color="#2b2b2b", render_points_as_spheres=True,
                       point_size=_point_size(liq0, bounds, size), smooth_shading=True, label="solid")
            p.add_text("dark grey: solid", position="lower_left", color="#2b2b2b", font_size=11)
        if walls != "hidden":
            wall = _phase(mesh, 2)
            if wall.n_points == 0 and wall_mesh is not None:
                wall = wall_mesh
            wall = _clip(wall, bounds)
            if wall.n_points:
                p.add_mesh(wall, color="grey", opacity=0.12, render_points_as_spheres=True,
                           point_size=max(2, _point_size(liq0, bounds, size) // 2))
        p.add_text(f"t = {t:.4g} s", position="upper_left", color="black", font_size=14)
        d, up = VIEWS[view]
        c = [(bounds[0] + bounds[1]) / 2, (bounds[2] + bounds[3]) / 2, (bounds[4] + bounds[5]) / 2]
        ext = max(bounds[1] - bounds[0], bounds[3] - bounds[2], bounds[5] - bounds[4])
        dv = np.asarray(d, float) / np.linalg.norm(d)
        p.camera_position = [tuple(np.asarray(c) - 3.0 * ext * dv), tuple(c), up]
        p.camera.zoom(1.3)
        p.screenshot(str(target))
        p.close()

    for t, path in _pick(frames, times, every):
        target = out_dir / f"{color.lower()}_{path.stem}.png"
        draw(t, path, target)
        pngs.append(str(target))
    if movie_path is not None and len(frames) > 1:
        movie_path.parent.mkdir(parents=True, exist_ok=True)
        # the GIF at half size keeps it small; H.264 wants sides that are multiples of 16
        msize = (size[0] // 2, size[1] // 2) if kind == "gif" else (size[0] // 16 * 16, size[1] // 16 * 16)
        tmp = []
        try:
            for i, (t, path) in enumerate(frames):
                f = out_dir / f".movie_{i:05d}.png"
                draw(t, path, f, size=msize)
                tmp.append(f)
            write_movie(tmp, movie_path, fps=fps)
        finally:
            for f in tmp:
                f.unlink(missing_ok=True)
        movie_path = str(movie_path)
    else:
        movie_path = None
    return {"png": pngs, "movie": movie_path}


MOVIE_KINDS = {".gif": "gif", ".mp4": "mp4"}


def movie_kind(path: Path) -> str:
    """'gif' or 'mp4' from a movie file's suffix (a clear error for any other)."""
    kind = MOVIE_KINDS.get(Path(path).suffix.lower())
    if kind is None:
        raise CaseError(f"--movie {str(path)!r}: a movie is written as .mp4 or .gif (by the name's suffix).")
    return kind


def write_movie(pngs: list[Path], target: Path, fps: float = 12.0) -> Path:
    """A movie of PNG images of one size, in order: an animated GIF (Pillow) or an H.264 MP4
    (``imageio-ffmpeg``, whose wheel carries its own ffmpeg; chosen over a system ffmpeg so that
    ``pip install 'shizuku[viz]'`` is all it takes).  Written to a temporary name and renamed."""
    from PIL import Image

    target = Path(target)
    kind = movie_kind(target)
    part = target.with_name("." + target.name + ".tmp" + target.suffix)
    try:
        if kind == "gif":
            images = [Image.open(f).convert("P", palette=Image.ADAPTIVE) for f in pngs]
            images[0].save(part, format="GIF", save_all=True, append_images=images[1:],
                           duration=round(1000 / fps), loop=0)
        else:
            try:
                import imageio_ffmpeg
            except ImportError:
                raise CaseError("an .mp4 movie needs imageio-ffmpeg, an optional extra: install it with "
                                "pip install 'shizuku[viz]' (or write a .gif)") from None
            first = Image.open(pngs[0]).convert("RGB")
            w, h = first.size
            writer = imageio_ffmpeg.write_frames(str(part), (w, h), fps=fps, codec="libx264", quality=7,
                                                 macro_block_size=2, output_params=["-movflags", "+faststart"])
            writer.send(None)
            try:
                for f in pngs:
                    im = Image.open(f).convert("RGB")
                    if im.size != (w, h):
                        im = im.resize((w, h))
                    writer.send(im.tobytes())
            finally:
                writer.close()
        os.replace(part, target)
    finally:
        part.unlink(missing_ok=True)
    return target


def _liquid(mesh):
    """Liquid and solid particles (everything but walls)."""
    if "Phase" not in mesh.point_data:
        return mesh
    return mesh.extract_points(np.asarray(mesh.point_data["Phase"]).ravel() != 2, adjacent_cells=False)


def _phase(mesh, phase: int):
    if "Phase" not in mesh.point_data:
        return mesh if phase == 0 else mesh.extract_points(np.zeros(mesh.n_points, bool), adjacent_cells=False)
    return mesh.extract_points(np.asarray(mesh.point_data["Phase"]).ravel() == phase, adjacent_cells=False)


def _clip(mesh, bounds):
    """The points of ``mesh`` inside the picture's bounds (a long slope is cut to what is shown)."""
    if mesh.n_points == 0:
        return mesh
    pts = np.asarray(mesh.points)
    lo = np.array(bounds[0::2])
    hi = np.array(bounds[1::2])
    return mesh.extract_points(np.all((pts >= lo) & (pts <= hi), axis=1), adjacent_cells=False)


def _scalar(mesh, name):
    a = np.asarray(mesh.point_data[name]) if mesh.n_points else np.zeros(0)
    return np.linalg.norm(a, axis=1) if a.ndim == 2 else a.ravel().astype(float)


def _bounds(meshes, pad: float = 0.1):
    """Box around the liquid and solid of the given frames, padded by ``pad`` of its largest side."""
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    for m in meshes:
        pts = np.asarray(_liquid(m).points)
        if pts.size:
            lo = np.minimum(lo, pts.min(axis=0))
            hi = np.maximum(hi, pts.max(axis=0))
    if not np.all(np.isfinite(lo)):
        lo, hi = np.zeros(3), np.ones(3)
    d = pad * float(np.max(hi - lo))
    return [lo[0] - d, hi[0] + d, lo[1] - d, hi[1] + d, lo[2] - d, hi[2] + d]


def _point_size(liq, bounds, size) -> int:
    """Screen size of a particle: its spacing (volume^(1/3)) relative to the view extent."""
    n = max(liq.n_points, 1)
    pts = np.asarray(liq.points)
    span = pts.max(axis=0) - pts.min(axis=0) if n > 1 else np.ones(3)
    vol = float(np.prod(np.maximum(span, 1e-12)))
    spacing = (vol / n) ** (1.0 / 3.0)
    ext = max(bounds[1] - bounds[0], bounds[3] - bounds[2], bounds[5] - bounds[4]) * 1.0
    return int(min(40, max(2, 0.9 * spacing / ext * min(size) * 1.3)))


# -- diagnostics plots -----------------------------------------------------------------------

# plots of every run with heat transfer (columns present only then)
THERMAL_PLOTS = [("temperature", ["temperature_min", "temperature_mean_liquid", "temperature_max"], "T [degC]"),
                 ("solid_fraction", ["solid_fraction"], "solid fraction [-]"),
                 ("enthalpy", ["total_enthalpy"], "total enthalpy sum m h [J]")]


def plot(run_dir: Path, out_dir: Path | None = None) -> list[str]:
    """PNG plots of diagnostics.csv: solver, time step, energy and the case's own quantities."""
    run_dir = Path(run_dir)
    path = run_dir / "diagnostics.csv"
    if not path.exists():
        raise CaseError(f"{str(run_dir)!r} holds no diagnostics.csv: is it a shizuku output directory?")
    _need("matplotlib")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    d = read_csv(path)
    t = np.asarray(d["time"], float)
    out_dir = Path(out_dir) if out_dir else run_dir / "plots"
    out_dir.mkdir(parents=True, exist_ok=True)
    files = []

    def save(fig, name):
        target = out_dir / f"{name}.png"
        part = target.with_name("." + target.name + ".tmp.png")
        fig.savefig(part, dpi=110, bbox_inches="tight")
        plt.close(fig)
        os.replace(part, target)
        files.append(str(target))

    fig, ax = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    ax[0].semilogy(t[1:], np.maximum(np.asarray(d["density_error_max"][1:], float), 1e-16), ".-")
    ax[0].set_ylabel("max |rho - rho0| / rho0")
    ax[1].plot(t[1:], d["iterations_mean"][1:], ".-", label="mean")
    ax[1].plot(t[1:], d["iterations_max"][1:], ".-", label="max")
    ax[1].set_ylabel("correction sweeps per step")
    ax[1].set_xlabel("t [s]")
    ax[1].legend()
    save(fig, "solver")

    fig, ax = plt.subplots(figsize=(7, 4))
    ax.semilogy(t[1:], d["dt"][1:], "k.-", label="dt taken")
    for k in REPORTED:
        v = np.asarray(d.get(f"dt_{k}", [math.inf] * len(t))[1:], float)
        if np.isfinite(v).any():
            ax.semilogy(t[1:], v, "--", label=k)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("dt [s]")
    ax.legend()
    save(fig, "time_step")

    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(t, d["kinetic_energy"], ".-")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("kinetic energy [J]")
    save(fig, "energy")

    for name, cols, label in list(_case(run_dir).plots) + THERMAL_PLOTS:
        present = [c for c in cols if c in d]
        if not present:
            continue
        fig, ax = plt.subplots(figsize=(7, 4))
        for c in present:
            ax.plot(t, d[c], ".-", label=c)
        ax.set_xlabel("t [s]")
        ax.set_ylabel(label)
        if len(present) > 1:
            ax.legend()
        save(fig, name)
    return files
