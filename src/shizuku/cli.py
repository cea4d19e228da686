"""Command line: ``shizuku cases | check | new | run | render | plot``.  Bad input: one paragraph, exit status 2."""

from __future__ import annotations

import sys
import time
import tomllib
from pathlib import Path

import click

from .config import builtin_cases, describe, load_case, override_keys, split_override
from .errors import ShizukuError


def _fail(exc: Exception) -> None:
    code = getattr(exc, "exit_code", 1)
    click.echo(f"shizuku: error: {exc}", err=True)
    sys.exit(code)


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="shizuku")
def main():
    """shizuku — 3D incompressible SPH for droplets and solidifying films."""


@main.command("cases")
def cases_cmd():
    """List the built-in cases."""
    for name, path in sorted(builtin_cases().items()):
        try:
            desc = tomllib.loads(path.read_text()).get("case", {}).get("description", "")
        except tomllib.TOMLDecodeError:
            desc = "(unreadable)"
        click.echo(f"{name:<22} {desc}")


@main.command("check")
@click.argument("case")
@click.option("--set", "overrides", multiple=True, metavar="SECTION.KEY=VALUE", help="override a case key")
@click.option("--time/--no-time", "timing", default=True,
              help="time a few steps here for a run-time estimate (default) or skip it")
@click.option("--threads", type=int, default=None, help="threads for the timed steps (default: all cores)")
def check_cmd(case, overrides, timing, threads):
    """Validate CASE (built-in name or TOML file) and print the resolved configuration with units,
    the particle counts and an estimate of the steps, the run time here and the disk use."""
    try:
        cfg = load_case(case, list(overrides))
        from . import geometry

        walls = geometry.build_walls(cfg)
        s = geometry.build_state(cfg, walls)
    except ShizukuError as exc:
        _fail(exc)
    click.echo(describe(cfg))
    n_liq = int((s.phase == 0).sum())
    click.echo(f"# particles: {s.n} ({n_liq} liquid, {s.n - n_liq} wall)")
    click.echo(case_estimate(cfg, s))
    if timing:
        from .run import calibrate, kernels_cached

        if not kernels_cached():
            click.echo("compiling the kernels on first use (about a minute here; numba caches them for later runs)",
                       err=True)
        try:
            click.echo(time_estimate(cfg, calibrate(cfg, threads=threads)))
        except ShizukuError as exc:
            click.echo(f"# run time: not estimated: the first steps failed ({exc})")


def time_estimate(cfg, cal) -> str:
    """A comment line: the run time on this machine from ``cal`` (a :class:`~shizuku.run.Calibration`
    of the case's first steps): their cost per step times the steps of the end time at their mean
    step, plus those of the relaxation."""
    steps = (cfg.case.end_time + cfg.relaxation.time) / max(cal.dt_mean, 1e-300)
    return (f"# run time: ~{_clock(steps * cal.seconds_per_step)} of stepping here on {cal.threads} thread(s) "
            f"(~{steps:.3g} steps of {1e3 * cal.seconds_per_step:.3g} ms, as the first {cal.steps} steps took: "
            f"dt {cal.dt_mean:.3g} s, {cal.sweeps_mean:.3g} sweeps each)")


def case_estimate(cfg, s) -> str:
    """A comment line: the steps the case takes at least (its time step at rest: moving liquid only
    shortens it), and what it writes, frames (the size of one frame of these particles, in the
    text the run writes, times the output intervals) and the checkpoint, against the free space
    of the current directory."""
    import shutil

    import numpy as np

    from . import timestep
    from .io.vtk import vtu_text
    from .physics import heat as heat_mod
    from .state import WALL

    h, rho0 = cfg.h, cfg.fluid.density
    nu = max(cfg.fluid.viscosity / rho0, 0.0)
    alpha = heat_mod.max_diffusivity(s, rho0) if cfg.heat.enabled else 0.0
    lims = timestep.limits(cfg, h, 0.0, nu, rho0, float(np.linalg.norm(cfg.physics.gravity)),
                           gamma=cfg.surface_tension.coefficient, diffusivity=alpha)
    dt, name = timestep.choose(lims)
    end, interval = cfg.case.end_time, cfg.case.output_interval
    moving = s.phase != WALL   # (the walls go into frames/walls.vtu once)
    n = int(moving.sum())
    typical = np.full(n, -1.2345678901234567e-3)   # a full-width float, as the run's values are
    frame = len(vtu_text(s.x[moving], {"Velocity": np.column_stack([typical] * 3), "Pressure": typical,
                                       "Density": typical, "Temperature": typical, "Phase": s.phase[moving].astype(np.int32),
                                       "Id": s.id[moving], "Tag": s.tag[moving], "Surface": s.tag[moving]}))
    n_frames = int(end / interval) + 1 if cfg.output.frames else 0
    checkpoint = sum(a.nbytes for a in s.arrays().values())
    free = shutil.disk_usage(".").free
    return (f"# estimate: at least {end / dt:.3g} steps (dt {dt:.3g} s at rest, limit '{name}'); writes "
            f"~{n_frames * frame / 1e6:.3g} MB of frames ({n_frames} of {frame / 1e6:.3g} MB) and a "
            f"{checkpoint / 1e6:.3g} MB checkpoint; {free / 1e9:.3g} GB free here")


@main.command("new")
@click.argument("name")
@click.option("--from", "source", required=True, metavar="CASE", help="built-in case name or TOML file to start from")
@click.option("--set", "overrides", multiple=True, metavar="SECTION.KEY=VALUE", help="override a case key")
@click.option("--force", is_flag=True, help="overwrite an existing file")
def new_cmd(name, source, overrides, force):
    """Write NAME.toml (or NAME, if it ends in .toml): the case CASE with every key, its value,
    unit, default and meaning, named NAME; it runs as it is (shizuku run NAME.toml)."""
    from .errors import CaseError
    from .io.atomic import write_text

    try:
        path = Path(name if name.endswith(".toml") else f"{name}.toml")
        if path.exists() and not force:
            raise CaseError(f"{str(path)!r} exists; give --force to overwrite it.")
        cfg = load_case(source, list(overrides) + [f"case.name={path.stem!r}"])
        write_text(path, f"# shizuku case {path.stem!r}, started from {source!r}; every key with its unit, default "
                         f"and meaning.\n# Run it with: shizuku run {path} --out runs/{path.stem}\n\n" + describe(cfg) + "\n")
    except ShizukuError as exc:
        _fail(exc)
    except OSError as exc:
        _fail(CaseError(f"cannot write {str(path)!r}: {exc.strerror}."))
    click.echo(f"wrote {path}", err=True)


def _warn_if_shared(log, threads) -> None:
    """A warning when other processes already keep the cores busy (the 1-minute load average):
    runs that share cores slow each other several times over."""
    import os

    try:
        load = os.getloadavg()[0]
    except OSError:
        return
    import numba

    cores = os.cpu_count() or 1
    want = threads or numba.config.NUMBA_NUM_THREADS   # (all cores, unless NUMBA_NUM_THREADS says fewer)
    if load >= 1.0 and load + want > cores + 0.5:   # (a whole core's worth of other work, at least)
        log(f"warning: the load average is {load:.1f} on {cores} cores before this run starts; with "
            f"{want} thread(s) more the cores are shared and every process runs slower (--threads N to use fewer)")


def run_estimate(sim, end: float, wall: float, steps: int) -> str:
    """One line: the steps, wall time and frames the rest of the run will take, from the ``steps``
    steps of the last ``wall`` seconds (their mean step and cost) and the size of the last frame
    written, once per output interval left; with a warning where the output's file system has
    less free space than that."""
    import shutil

    t_left = max(end - sim.t, 0.0)
    dt = max(sim.dt_last, 1e-300)
    n_steps = t_left / dt
    secs = wall / max(steps, 1) * n_steps
    line = f"estimate: ~{n_steps:.3g} steps more (dt {dt:.2e} s), ~{_clock(secs)} of stepping"
    if sim.out is None:
        return line
    frames = sorted((sim.out / "frames").glob("frame_*.vtu"))
    per_frame = frames[-1].stat().st_size if frames else 0
    n_out = t_left / sim.cfg.case.output_interval
    need = per_frame * n_out
    line += f", ~{need / 1e6:.3g} MB more of frames ({n_out:.0f} more of {per_frame / 1e6:.3g} MB)"
    free = shutil.disk_usage(sim.out).free
    if need > free:
        line += (f"; warning: {str(sim.out)!r} has {free / 1e6:.3g} MB free: the disk will fill before the end "
                 "(output.frames = false writes no frames)")
    return line


def _clock(seconds: float) -> str:
    """h:mm:ss of a number of seconds ('-:--:--' where not known)."""
    if not seconds == seconds or seconds == float("inf") or seconds < 0:
        return "-:--:--"
    s = int(round(seconds))
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}"


class _Progress:
    """A rich progress bar in a terminal, plain log lines otherwise (every ``every`` seconds and at
    the end), both with elapsed time and ETA, both counted from the simulated time of the first
    step seen (a resumed run's checkpoint, not t = 0).  The bar's columns fit 80 characters with
    the time, the percentage and the ETA first."""

    def __init__(self, end_time: float, tty: bool, every: float = 10.0, log=None):
        self.end = end_time
        self.log = log or (lambda m: click.echo(m, err=True))
        self.seen = 0
        self.tty = tty
        self.every = every
        self.last = 0.0
        self.bar = None
        self.t_start = None
        self.wall_start = None
        self.first = None
        if tty:
            from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

            self.bar = Progress(TextColumn("[bold]t = {task.fields[t]} s"), BarColumn(bar_width=14),
                                TextColumn("{task.percentage:>5.1f}%"), TextColumn("ETA"), TimeRemainingColumn(),
                                TimeElapsedColumn(), TextColumn("{task.fields[info]}"), transient=False)
            self.task = self.bar.add_task("run", total=end_time, t="0", info="")
            self.bar.start()

    def eta(self, t: float) -> tuple[float, float]:
        """(elapsed wall seconds, estimated seconds left) at simulated time t."""
        elapsed = time.monotonic() - self.wall_start
        done = t - self.t_start
        # (the first step's own time is not in the clock: no estimate from it alone)
        left = elapsed * (self.end - t) / done if done > 0 and t > self.first else float("inf")
        return elapsed, left

    ESTIMATE_AFTER = 20   # steps: the estimate of the run's steps, time and disk after these

    def __call__(self, sim):
        if self.seen == self.ESTIMATE_AFTER:
            self.log(run_estimate(sim, self.end, time.monotonic() - self.wall_start, self.seen))
        self.seen += 1
        if self.t_start is None:
            self.t_start, self.wall_start, self.first = sim.t - sim.dt_last, time.monotonic(), sim.t
            if self.bar is not None:
                self.bar.reset(self.task, completed=self.t_start)
        info = (f"step {sim.step}  dt {sim.dt_last:.2e} ({sim.lim_name})  iter {sim.last_info.sweeps}  "
                f"drho {sim.last_info.density_error:.1e}")
        if self.bar is not None:
            self.bar.update(self.task, completed=sim.t, t=f"{sim.t:.4g}", info=info)
        elif time.monotonic() - self.last > self.every or sim.t >= self.end:
            self.last = time.monotonic()
            elapsed, left = self.eta(sim.t)
            click.echo(f"t = {sim.t:.5g} / {self.end:g} s ({100 * sim.t / self.end:.1f} %)  elapsed {_clock(elapsed)}"
                       f"  ETA {_clock(left)}  {info}", err=True)

    def close(self):
        if self.bar is not None:
            self.bar.stop()


@main.command("run")
@click.argument("case", required=False)
@click.option("--out", "out", type=click.Path(file_okay=False, path_type=Path), help="output directory")
@click.option("--end-time", type=float, default=None, help="simulated end time [s] (overrides case.end_time)")
@click.option("--set", "overrides", multiple=True, metavar="SECTION.KEY=VALUE", help="override a case key")
@click.option("--resume", "resume_dir", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="continue the run in this directory from its checkpoint")
@click.option("--force", is_flag=True, help="overwrite a non-empty output directory; with --resume: resume a "
              "case whose config.toml was edited in physics keys")
@click.option("--quiet", is_flag=True, help="no progress output")
@click.option("--threads", type=int, default=None, help="threads for the kernels (default: all cores)")
def run_cmd(case, out, end_time, overrides, resume_dir, force, quiet, threads):
    """Run CASE (built-in name or TOML file) writing the results to --out DIR."""
    from .run import Interrupted, resume, run

    try:
        if resume_dir is None and (case is None or out is None):
            raise click.UsageError("give CASE and --out DIR, or --resume DIR")
        if resume_dir is not None and case is not None:
            raise click.UsageError("--resume DIR takes no CASE (the run's config.toml is used)")
        resumable = {"case.end_time", "case.output_interval"}
        if resume_dir is not None and any(k not in resumable for k in override_keys(list(overrides))):
            raise click.UsageError("--resume DIR takes --set case.end_time=... and case.output_interval=... only "
                                   "(the rest of a run's case cannot change on the way)")
        if end_time is not None and not end_time > 0:
            from .errors import CaseError

            raise CaseError(f"--end-time must be positive (got {end_time:g}).")
        # --quiet: no progress or notes, but warnings still
        log = ((lambda m: click.echo(m, err=True) if m.startswith("warning") else None) if quiet
               else (lambda m: click.echo(m, err=True)))
        given = {}
        if resume_dir is not None:
            cfg_path = resume_dir / "config.toml"
            for key, value in map(split_override, overrides):
                try:
                    given[key.split(".", 1)[1]] = float(value)
                except ValueError:
                    from .errors import CaseError

                    raise CaseError(f"--set {key}={value}: {key} takes a number of seconds.") from None
            end_time = end_time or given.get("end_time")
            end = end_time or (load_case(cfg_path).case.end_time if cfg_path.exists() else 1.0)
        else:
            cfg = load_case(case, list(overrides))
            end = end_time or cfg.case.end_time
        _warn_if_shared(log, threads)
        from .run import kernels_cached

        if not kernels_cached():
            log("compiling the kernels on first use (about a minute here; numba caches them for later runs)")
        prog = None if quiet else _Progress(end, sys.stderr.isatty(), log=log)
        t0 = time.perf_counter()
        try:
            if resume_dir is not None:
                res = resume(resume_dir, end_time=end_time, progress=prog, log=log, threads=threads,
                             output_interval=given.get("output_interval"), force=force)
            else:
                res = run(cfg, out, end_time=end_time, force=force, progress=prog, log=log, threads=threads)
        finally:
            if prog is not None:
                prog.close()
        s = res.summary
        click.echo(f"done: {s['case']} to t = {s['time']:.6g} s in {s['steps']} steps, "
                   f"{time.perf_counter() - t0:.1f} s wall; mean {s['iterations_mean']:.2f} correction sweeps "
                   f"per step, max density error {s['density_error_max']:.2e}; results in {res.out}", err=True)
    except click.UsageError:
        raise
    except Interrupted as exc:
        click.echo(f"shizuku: interrupted ({exc}); checkpoint written. Continue with: "
                   f"shizuku run --resume {resume_dir or out}", err=True)
        sys.exit(130)
    except ShizukuError as exc:
        _fail(exc)


@main.command("render")
@click.argument("run_dir", type=click.Path(file_okay=False, path_type=Path))
@click.option("--color", default="Tag", show_default=True, help="point array to colour by (Tag, Pressure, Velocity, ...)")
@click.option("--time", "times", type=float, multiple=True, help="simulated time of a snapshot (repeatable; default: four)")
@click.option("--every", is_flag=True, help="a PNG of every frame")
@click.option("--no-movie", is_flag=True, help="skip the movie of all frames")
@click.option("--movie", "movie", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="movie file of all frames, .mp4 (H.264) or .gif (default RUN_DIR/render/COLOR.gif)")
@click.option("--fps", type=float, default=12.0, show_default=True, help="movie frames per second")
@click.option("--view", type=click.Choice(["xz", "yz", "xy", "iso"]), default=None, help="camera (default per case)")
@click.option("--walls", type=click.Choice(["faint", "hidden"]), default="faint", show_default=True)
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="where the images go (default RUN_DIR/render)")
def render_cmd(run_dir, color, times, every, no_movie, movie, fps, view, walls, out_dir):
    """PNG snapshots and a movie of a result directory (needs the viz extra)."""
    from . import viz

    if movie is not None and no_movie:
        raise click.UsageError("--movie PATH and --no-movie exclude each other")
    if not fps > 0:
        raise click.UsageError(f"--fps must be positive (got {fps:g})")
    try:
        res = viz.render(run_dir, color=color, times=list(times) or None, every=every,
                         movie=movie if movie is not None else not no_movie, out_dir=out_dir, view=view,
                         walls=walls, fps=fps)
    except ShizukuError as exc:
        _fail(exc)
    for f in res["png"]:
        click.echo(f)
    if res["movie"]:
        click.echo(res["movie"])


@main.command("plot")
@click.argument("run_dir", type=click.Path(file_okay=False, path_type=Path))
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="where the plots go (default RUN_DIR/plots)")
def plot_cmd(run_dir, out_dir):
    """PNG plots of diagnostics.csv (needs the viz extra)."""
    from . import viz

    try:
        files = viz.plot(run_dir, out_dir)
    except ShizukuError as exc:
        _fail(exc)
    for f in files:
        click.echo(f)


@main.command("validate")
@click.option("--quick/--full", default=True, help="coarse CI-sized checks (default) or the publication versions")
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), required=True,
              help="where report.md, report.html and the runs go")
@click.option("--threads", type=int, default=None, help="threads for the kernels (default: all cores)")
@click.option("--only", multiple=True, metavar="NAME",
              help="run only this check (repeatable): kernel, neighbours, curvature, hydrostatic, poiseuille, "
                   "conduction, static_drop, oscillating_drop, collision, stefan, energy, sessile")
def validate_cmd(quick, out_dir, threads, only):
    """Run the validation table of SPEC §4; exit status 1 if any check does not pass."""
    from . import validation
    from .run import set_threads

    try:
        set_threads(threads)
        results = validation.validate(out_dir, quick=quick, log=lambda m: click.echo(m, err=True), only=only)
    except ShizukuError as exc:
        _fail(exc)
    n_pass = sum(c.status == "pass" for c in results)
    click.echo(f"{n_pass} of {len(results)} checks pass; report: {out_dir / 'report.md'}", err=True)
    sys.exit(0 if n_pass == len(results) else 1)


if __name__ == "__main__":
    main()
