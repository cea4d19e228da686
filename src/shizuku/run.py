"""The run loop: neighbours -> dt -> step -> checks -> output, with checkpoints and resume.

    for each step:
        remove gates whose time has come
        dt  = min of the limits (timestep.py), clipped to land on output times
        rebuild neighbour lists (counting sort into cell order) if particles moved past the skin
        advance one step (step.py)
        check: finite fields, particles inside the domain and outside every wall
        at each output interval: frame, diagnostics row, checkpoint

Nothing is global: a :class:`Simulation` holds one run.  Every file is written to a temporary
name and renamed.  A run that breaks restores the state from before the failing step, writes it
as a checkpoint and a frame, and raises :class:`SimulationError` saying what, where and when.
"""

from __future__ import annotations

import json
import math
import signal
import time as _time
from dataclasses import asdict, dataclass
from fractions import Fraction
from pathlib import Path

import numpy as np

from . import analysis, geometry, neighbors, timestep
from .openings import Openings
from .config import Config, config_to_toml, load_case
from .errors import CaseError, OutputError, SimulationError
from .io.atomic import write_text
from .io.diagnostics import read_csv
from .io.checkpoint import has_checkpoint
from .io.output import CHECKPOINT, PREVIOUS, RunOutput
from .kernels import lattice_moments, mcg_moment, sigma3d
from .kernels import w as w_scalar
from .physics import heat as heat_mod
from .physics import surface, viscosity, walls
from .physics.density import summation_density
from .physics.surface_tension import SurfaceTension
from .physics.pressure_correction import SCHEMES, lattice_diagonal, solver_settings
from .physics.projection import PRECONDITIONERS, ProjectionSettings, full_row_sum, gradient_void_weights, void_weights
from .physics.shifting import BAND_HOPS, Shifting
from .physics.viscosity import Viscous
from .records import Kernel, fields, pairs
from .state import LIQUID, SOLID, WALL, ParticleState
from .checks import Domain, StepChecks
from .runstate import ActiveRegion, IntervalStats, RunStats, return_freed_memory
from .step import Params, StepInfo, Workspace, advance

# the arrays a step changes (kept to restore the last good state when a step fails its checks);
# the thermal ones change only with heat transfer
_STEP_CHANGES = ("x", "v", "p", "p_capillary", "rho")
_NO_ROWS = np.zeros(1, np.int64)   # the CSR start of no lists (choose_dt before the first build)
_THERMAL_CHANGES = ("T", "enthalpy", "phase", "k", "cp")


@dataclass
class Result:
    """What :func:`run` and :func:`resume` return.

    Attributes:
        state: the final :class:`~shizuku.state.ParticleState`: N particles (liquid, solid and
            wall, in the run's cell order), arrays ``x`` (N, 3) [m], ``v`` (N, 3) [m/s], ``p`` (N,)
            [Pa], ``rho`` (N,) [kg/m^3], ``T`` (N,) [degC], ``phase`` (N,) int8 (0 liquid, 1 solid,
            2 wall), ``id`` (N,) int64 (permanent), ... (:data:`~shizuku.state.FIELDS` lists all
            with units).
        diagnostics: the diagnostics table, column name -> list of one value per output time
            (``time`` [s], ``kinetic_energy`` [J], ``density_error_max`` [-], ...; the columns of
            SPEC §3 and ``diagnostics.csv``, in SI units).
        summary: the figures of ``summary.json``: ``status`` (``completed``, ``failed`` or
            ``interrupted``), ``reason``, ``time`` [s], ``steps``, ``wall_time_s`` [s] and the
            case's own figures (e.g. ``pressure_rms_error`` [-] of ``hydrostatic``); a figure that
            is not defined is ``None``.
        out: the output directory, or None where nothing was written.
        config: the fully resolved :class:`~shizuku.config.Config` that ran.
    """

    state: ParticleState
    diagnostics: dict
    summary: dict
    out: Path | None
    config: Config


class Interrupted(Exception):
    """SIGINT or SIGTERM stopped a run after its current step: a checkpoint of that step was
    written, and ``summary.json`` says ``"status": "interrupted"``; :func:`resume` (or
    ``shizuku run --resume DIR``) continues it, bitwise as if it had not stopped.  The CLI exits
    with status 130."""

    exit_code = 130


def make_params(cfg: Config) -> Params:
    h = cfg.h
    S, K, L = lattice_moments(cfg.numerics.h_over_dx)
    sigma, sigma_g, sigma_v = sigma3d(h) / S, sigma3d(h) / K, sigma3d(h) / L
    m = cfg.fluid.density * cfg.numerics.dx ** 3
    box = np.zeros(3)
    if any(cfg.domain.periodic):
        for k in range(3):
            if cfg.domain.periodic[k]:
                box[k] = cfg.domain.hi[k] - cfg.domain.lo[k]
    rho0 = float(cfg.fluid.density)
    gravity = np.asarray(cfg.physics.gravity, float)
    sv = cfg.solver
    solver = solver_settings(sv.method, sv.acceleration, rho0=rho0, g=gravity, tol=sv.density_tolerance,
                             max_iter=sv.max_iterations, d_uniform=lattice_diagonal(h, cfg.numerics.dx, sigma_g, m, rho0),
                             warm_start=sv.warm_start, spectral_radius=sv.spectral_radius)
    shift = Shifting(rho0=rho0, w_dx=float(w_scalar(cfg.numerics.dx, h, sigma)), coeff=float(cfg.shifting.coefficient),
                     cap=float(cfg.shifting.max_shift * cfg.numerics.dx), hops=BAND_HOPS)
    visc = Viscous(mcg=float(viscosity.mcg_weight(cfg.numerics.viscous_operator, cfg.numerics.morris_fraction)),
                   xi=float(mcg_moment(cfg.numerics.h_over_dx)))
    return Params(kernel=Kernel(float(h), float(sigma), float(sigma_g), float(sigma_v), box), rho0=rho0,
                  gravity=gravity, dx=float(cfg.numerics.dx), solver=solver, omega=float(sv.relaxation),
                  warm_start_region=sv.warm_start_region, shifting=cfg.shifting.method, shift=shift, viscous=visc,
                  projection=(ProjectionSettings(rho0=rho0, alpha=float(sv.density_relaxation),
                                                 tol=float(sv.projection_tolerance), max_iter=int(sv.max_iterations),
                                                 d_full=full_row_sum(h, cfg.numerics.dx, sigma_v, rho0),
                                                 beta=void_weights(cfg.numerics.h_over_dx),
                                                 beta_grad=gradient_void_weights(cfg.numerics.h_over_dx), g=gravity,
                                                 preconditioner=PRECONDITIONERS.name(sv.projection_preconditioner))
                              if SCHEMES.name(sv.scheme) == "Asai2012" else None))


def hydrostatic_pressure(s: ParticleState, g: np.ndarray, rho0: float, dx: float) -> np.ndarray:
    """rho0 |g| times the depth of each liquid particle below the top of its column
    (columns of width dx across g; the top is the highest particle centre + dx/2)."""
    p = np.zeros(s.n)
    gmag = float(np.linalg.norm(g))
    liq = np.flatnonzero(s.phase == LIQUID)
    if gmag == 0 or liq.size == 0:
        return p
    up = -g / gmag
    e1 = np.cross(up, [1.0, 0, 0] if abs(up[0]) < 0.9 else [0, 1.0, 0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(up, e1)
    x = s.x[liq]
    key = np.stack([np.floor(x @ e1 / dx), np.floor(x @ e2 / dx)], axis=1).astype(np.int64)
    _, inv = np.unique(key, axis=0, return_inverse=True)
    z = x @ up
    top = np.full(inv.max() + 1, -np.inf)
    np.maximum.at(top, inv.ravel(), z)
    p[liq] = rho0 * gmag * (top[inv.ravel()] + 0.5 * dx - z)
    return p


def _strict(value):
    """``value`` with every float that JSON cannot hold (NaN, inf) as None and numpy scalars as
    Python numbers, recursively."""
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _strict(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_strict(v) for v in value]
    return value


def strict_json(value) -> str:
    """JSON text that strict parsers read: a number that is not defined (NaN, inf) is null."""
    return json.dumps(_strict(value), indent=2, allow_nan=False) + "\n"


def summary_json(summary: dict) -> str:
    """summary.json's text (:func:`strict_json`)."""
    return strict_json(summary)


class Simulation:
    """One run: configuration, particles, neighbour lists, counters, output."""

    def __init__(self, cfg: Config, out: Path | None, *, log=None):
        return_freed_memory()
        self.cfg = cfg
        self.out = Path(out) if out is not None else None
        self.log = log or (lambda msg: None)
        self.par = make_params(cfg)
        self.walls = geometry.build_walls(cfg)
        self.openings = Openings(cfg)   # [[inlet]], [[outlet]]
        self.t = 0.0
        self.step = 0
        self.next_output = 0.0
        self.stats = RunStats()
        self._interval = IntervalStats()
        self._pushed = 0   # liquid particles the wall guard moved in the step being taken
        self.nl = None
        self.ws = None
        self.active = ActiveRegion()   # the head of the state that the lists cover (rebuild)
        self._guard_rows = np.zeros(0, np.int64)   # liquid with a wall in its list (rebuild, _guard)
        self._periodic = np.asarray(cfg.domain.periodic, np.bool_)
        self.grid_lo = self.grid_hi = None
        self.output = RunOutput(self.out, cfg.output.frames, cfg.output.include_walls)
        self.diag = self.output.diag
        self.dt_last = cfg.time.dt_max
        self.lims: dict[str, float] = {k: math.inf for k in timestep.LIMITS}
        self.lim_name = "max"
        self._stop_signal = None
        self.tension = None
        self.heat = None
        self.initial: dict = {}
        self.stage_times: dict | None = None   # {stage: seconds} where the loop's parts are timed (profile_step.py)
        self.dt_cap = math.inf        # after a failed step: the retry's dt, regrowing (checkpointed)
        self._snapshot = None         # (arrays, meta) of the last output row, for a retry that needs it
        self._failed_at = -math.inf   # simulated time of the last failure and the retries since
        self._retries_here = 0

    # -- set-up -------------------------------------------------------------------------
    def initialise(self) -> None:
        cfg = self.cfg
        s = geometry.build_state(cfg, self.walls)
        if cfg.solver.initial_pressure == "hydrostatic":
            s.p = hydrostatic_pressure(s, self.par.gravity, cfg.fluid.density, cfg.numerics.dx)
        self.state = s
        self._set_domain()
        self._make_terms()
        self.openings.start(self.stats, s.n)
        self.mass0_exact = Openings.free_mass(s)
        self.mass0 = float(self.mass0_exact)
        self.rebuild()
        if self.heat is not None:
            self.heat.update_phases(s)
        summation_density(fields(s), pairs(self.nl), self.par.kernel)
        if cfg.relaxation.time > 0:
            self.relax(cfg.relaxation.time)
        self.initial = analysis.initial_values(cfg, self.state)
        if self.heat is not None:
            self.initial["total_enthalpy"] = self._thermal_row()["total_enthalpy"]

    def relax(self, duration: float) -> None:
        """Damped settling before t = 0 (relaxation.time): every term of the case acts, the
        velocities are zeroed after each step; the initial velocities are restored afterwards."""
        s = self.state
        order = np.argsort(s.id)
        v0 = s.v[order].copy()            # by id: the rebuilds below reorder the particles
        s.v[:] = 0.0
        t = 0.0
        steps = 0
        while t < duration * (1 - 1e-12):
            dt, vmax = self.choose_dt()
            dt = min(dt, duration - t)
            if self._needs_rebuild(dt, vmax):
                self.rebuild()
            info = self._advance(dt, heat=False)   # no heat transfer before t = 0
            s.v[:] = 0.0
            self.check()
            t += dt
            steps += 1
        s = self.state
        s.v[:] = v0[np.argsort(np.argsort(s.id))]
        self.log(f"relaxed for {duration:g} s in {steps} damped steps (last density error {info.density_error:.2g})")

    def _set_domain(self) -> None:
        d = self.cfg.domain
        if d.lo is not None:
            self.lo, self.hi = np.asarray(d.lo, float), np.asarray(d.hi, float)
        else:
            pad = 2 * self.par.h
            self.lo = self.state.x.min(axis=0) - pad
            self.hi = self.state.x.max(axis=0) + pad
        self.domain = Domain(self.lo, self.hi, self._periodic)
        self.checks = StepChecks(self.walls, self.domain, self.cfg.heat.enabled)
        outside = self.domain.outside(self.state.x[self.state.phase == LIQUID])
        if outside.any():
            raise CaseError(f"{int(outside.sum())} liquid particles start outside the domain [domain.lo, domain.hi].")

    def _make_terms(self) -> None:
        st = self.cfg.surface_tension
        if st.coefficient > 0:
            self.tension = SurfaceTension(self.cfg, self.lo, self.hi, self.par.box)
        if self.cfg.heat.enabled:
            self.heat = heat_mod.HeatTransfer(self.cfg.heat.conduction, [w.thermal == "fixed" for w in self.cfg.wall],
                                              self.cfg.phase_change, c_liquid=self.cfg.fluid.specific_heat,
                                              k_liquid=self.cfg.fluid.conductivity)

    # -- neighbours -----------------------------------------------------------------------
    def rebuild(self, built: np.ndarray | None = None) -> None:
        """Neighbour lists in cell order, over the active particles only (runstate.ActiveRegion):
        the liquid and solid, and the wall particles near them.  They are the first ``n_active``
        rows of the state; the far walls stay behind them, untouched, with empty lists.

        ``built``: the positions the lists of a checkpointed run were built from (restore), with
        its active region already set: the same lists are made again, in the order the state
        already has, so that the resumed run goes on exactly as the run it continues."""
        s = self.state
        per = self.cfg.domain.periodic
        radius = (2.0 + self.cfg.numerics.skin) * self.par.h
        if built is None:
            for k in range(3):
                if per[k]:
                    s.x[:, k] = self.lo[k] + np.mod(s.x[:, k] - self.lo[k], self.hi[k] - self.lo[k])
            reselected = self.active.select(s, radius, per)
        else:
            reselected = True
        na = self.n_active
        xb = s.x[:na] if built is None else built
        order, grid, cell_start = neighbors.sort_order(xb, radius, self.lo, self.hi, per)
        s.permute_head(order)   # (the identity where ``built`` is given: the state is in its cell order)
        if built is not None:
            xb = np.ascontiguousarray(built[order])
        # lists for liquid/solid particles, and for the wall particles next to them (their
        # pressure and ghost values are extrapolated from the liquid); far walls need none.  The
        # old lists are let go first, so that two sets are never held at once
        cap_hint = self.nl.max_count if self.nl is not None else 0
        self.nl = None
        self.nl = neighbors.build_material_and_wall_lists(xb if built is not None else s.x[:na],
                                                          s.phase[:na] == WALL, grid, cell_start, radius,
                                                          per, self.par.box, cap_hint=cap_hint, n_total=s.n)
        self.ws = Workspace.ensure(self.ws, s.n)
        self._guard_rows = walls.liquid_next_to_walls(s.phase[:na], self.nl.wall_rows[:na])
        if self.heat is not None:
            if reselected or self.heat.wall_fixed.shape[0] != s.n:
                self.heat.reorder(s)
            else:
                self.heat.permute_head(order)

    @property
    def n_active(self) -> int:
        """Particles in the neighbour lists: the head of the state (ActiveRegion)."""
        return self.active.n_active

    def _needs_rebuild(self, dt: float, vmax: float) -> bool:
        disp = self.nl.max_displacement(self.state.x, self.par.box)
        return 2.0 * (disp + 2.0 * vmax * dt) + 0.02 * self.par.h > self.cfg.numerics.skin * self.par.h

    # -- time step -------------------------------------------------------------------------
    def _advance(self, dt: float, heat: bool) -> StepInfo:
        """One step of the pipeline (step.advance) over the active head: the far walls behind it
        have empty lists and are nobody's neighbours, so the step's whole-array passes need not
        run over them (the film: 78,000 of 602,000 rows early on)."""
        na = self.n_active
        ws = self.ws.head(na)
        info = advance(self._head(), self.nl.head(na), self.par, dt, ws,
                       guard=self._guard if self.walls else None, tension=self.tension,
                       heat=self.heat if heat else None, timer=self.stage_times)
        self.ws.take(ws)
        return info

    def _head(self) -> ParticleState:
        """Views of the active head (rebuild): it holds every liquid and solid particle, and the far
        walls behind it take part in nothing, so the per-step checks need not scan them (the
        film's slope: 586,000 wall particles, 16,000 of the rest)."""
        na = self.n_active if self.nl is not None else self.state.n
        return self.state if na == self.state.n else self.state.head(na)

    def choose_dt(self) -> tuple[float, float]:
        s = self._head()
        accel = float(np.linalg.norm(self.par.gravity))
        # isolated: no entry in the neighbour list of the last build (free flight, timestep.py)
        start = self.nl.start[:s.n + 1] if self.nl is not None else _NO_ROWS
        v_int, v_free, nu, rho_min = timestep.liquid_extremes(s.v, s.mu, s.rho, s.phase, start)
        vmax = max(v_int, v_free)     # of every liquid particle: the neighbour-list skin needs it
        alpha = heat_mod.max_diffusivity(s, self.par.rho0) if self.heat is not None else 0.0
        self.lims = timestep.limits(self.cfg, self.par.h, v_int, nu, rho_min, accel,
                                    gamma=self.cfg.surface_tension.coefficient, diffusivity=alpha, vmax_free=v_free)
        dt, self.lim_name = timestep.choose(self.lims)
        if self.dt_cap < dt:
            dt, self.lim_name = self.dt_cap, "retry"
        if not dt >= self.cfg.time.dt_min:   # (a NaN too)
            raise SimulationError(f"the time step collapsed to {dt:.3g} s (limit '{self.lim_name}', floor "
                                  f"time.dt_min = {self.cfg.time.dt_min:g} s) at t = {self.t:.6g} s, step {self.step}; "
                                  f"max |v| = {vmax:.3g} m/s.")
        return dt, vmax

    # -- checks (checks.py) ------------------------------------------------------------------
    def check(self) -> None:
        """The step's tests (checks.StepChecks); a liquid particle outside the domain is removed
        where domain.on_exit = "remove" (the one change a check makes, so it comes last: a failing
        check never follows it, and the step's backup needs only the arrays the step changes)."""
        s = self._head()
        bad = self.checks.broken(s, self.t)
        if bad is not None:
            self._fail(*bad)
        out = self.checks.outside(s)
        if out.size and self.cfg.domain.on_exit == "remove":
            self._remove(out)
        elif out.size:
            self._fail("particle left the domain", out)

    def _remove(self, which: np.ndarray) -> None:
        """domain.on_exit = 'remove': delete the liquid particles ``which`` (left the domain)."""
        s = self.state
        for a in which[:3]:
            self.log(f"t = {self.t:.6g} s: removed particle id {int(s.id[a])}, which left the domain at "
                     f"x = ({s.x[a, 0]:.4g}, {s.x[a, 1]:.4g}, {s.x[a, 2]:.4g}) m")
        keep = np.ones(s.n, bool)
        keep[which] = False
        self._count_enthalpy_out(which)
        s.keep(keep)
        self.stats.removed += int(which.size)
        self.rebuild()

    def _open(self) -> None:
        """After an accepted step: the held particles past their opening released, new layers
        appended, the liquid inside an outlet removed (openings.py); the lists built again where
        the particles changed."""
        remove, block = self.openings.after_step(self.state, self.t, self.stats, self._interval)
        if remove is None and block is None:
            return
        s = self.state
        if remove is not None:
            self._count_enthalpy_out(np.flatnonzero(remove))
            s.keep(~remove)
        if block is not None:
            s.append(block)
        self.rebuild()

    def _count_enthalpy_out(self, rows: np.ndarray) -> None:
        """The enthalpy m h of the liquid about to be removed (rows), for the heat balance."""
        if self.heat is not None:
            s = self.state
            self.stats.enthalpy_out += float(np.sum(s.m[rows] * s.enthalpy[rows]))

    def _guard(self, s: ParticleState) -> int:
        # s: the active head (_advance); only the liquid with a wall in its list can have entered
        # a wall (walls.liquid_next_to_walls, found at each rebuild; the phase may have changed since)
        liq = self._guard_rows[s.phase[self._guard_rows] == LIQUID]
        x = s.x[liq]
        x0 = x.copy()
        moved = geometry.push_out_of_walls(self.walls, x, self.t)
        if moved:
            s.x[liq] = x
            s.v[liq] = geometry.stop_into_walls(s.v[liq], x - x0)
            self._pushed += int(moved)   # counted once the step is accepted (do_step)
        return int(moved)

    def _fail(self, what: str, which: np.ndarray) -> None:
        a = int(which[0])
        s = self.state
        raise SimulationError(f"{what} at t = {self.t:.6g} s, step {self.step}: particle id {int(s.id[a])} at "
                              f"x = ({s.x[a, 0]:.6g}, {s.x[a, 1]:.6g}, {s.x[a, 2]:.6g}) m, |v| = "
                              f"{float(np.linalg.norm(s.v[a])):.3g} m/s ({which.size} particles affected).")

    # -- one step ---------------------------------------------------------------------------
    def release_gates(self) -> None:
        s = self.state
        gone = (s.phase == WALL) & (s.release <= self.t)
        if gone.any():
            s.keep(~gone)
            self.log(f"t = {self.t:.4g} s: gate removed ({int(gone.sum())} wall particles)")
            self.rebuild()

    def _timed(self, name: str, fn, *args):
        """fn(*args), its wall time added to stage_times[name] where the stages are timed."""
        if self.stage_times is None:
            return fn(*args)
        t0 = _time.perf_counter()
        try:
            return fn(*args)
        finally:
            self.stage_times[name] = self.stage_times.get(name, 0.0) + _time.perf_counter() - t0

    def do_step(self, end_time: float) -> None:
        dt, vmax = self._timed("time-step choice", self.choose_dt)
        target = min(self.next_output, end_time)
        if self.t + dt >= target - 1e-12 * max(1.0, target):
            dt = target - self.t
        elif self.t + 2 * dt > target:  # split the remainder evenly, no sliver steps
            dt = 0.5 * (target - self.t)
        if self._needs_rebuild(dt, vmax):
            self._timed("neighbour rebuild", self.rebuild)
        s = self.state
        changed = _STEP_CHANGES + (_THERMAL_CHANGES if self.heat is not None else ())
        # the step changes the active head only (the far walls behind it have no neighbours)
        na = self.n_active
        backup = {k: getattr(s, k)[:na].copy() for k in changed}
        held = self.openings.held(self._head()) if self.openings else None
        self.dt_tried = dt
        self._pushed = 0
        info = self._advance(dt, heat=True)
        if held is not None:
            self.openings.hold(s, held, backup["x"], self.t, self.t + dt)
        st = self.stats
        try:
            self._timed("checks", self.check)
            if not info.converged and st.consecutive_nonconverged + 1 >= self.cfg.solver.max_nonconverged_steps:
                raise SimulationError(
                    f"the position correction did not converge for {st.consecutive_nonconverged + 1} steps in a row "
                    f"(density error {info.density_error:.3g} > solver.density_tolerance = {self.par.solver.tol:g} "
                    f"after {self.par.solver.max_iter} sweeps) at t = {self.t + dt:.6g} s, step {self.step + 1}.")
        except SimulationError:
            for k, a in backup.items():
                getattr(s, k)[:na] = a
            raise
        self.t += dt
        self.step += 1
        self.dt_last = dt
        st.add_step(info)
        self._interval.add_step(info)
        st.wall_guard_corrections += self._pushed      # (checkpointed)
        self._interval.guard_moves += self._pushed
        if held is not None:
            self._open()
        if not info.converged and st.consecutive_nonconverged == 1:
            self.log(f"warning: position correction did not reach {self.par.solver.tol:g} within "
                     f"{self.par.solver.max_iter} sweeps at t = {self.t:.6g} s (error {info.density_error:.3g})")
        if self.dt_cap < math.inf:   # after a retry: regrow
            self.dt_cap = self.dt_cap * self.REGROWTH if self.dt_cap * self.REGROWTH < self.cfg.time.dt_max else math.inf
        self.last_info = info

    REGROWTH = 1.25   # per accepted step, of the time step after a retry

    def healing_step(self, end_time: float) -> None:
        """One step, taken again after a failure (time.retries): from the state before it with
        dt halved where that state is sound, else from the last output row's state (a NaN or a
        time-step collapse already in the state, which a smaller step cannot cure).  Retries
        count against time.retries until the run gets past the time of the failure; then the
        run stops with the step's error."""
        while True:
            try:
                self.do_step(end_time)
                if self.t > self._failed_at:
                    self._retries_here = 0
                return
            except SimulationError as exc:
                if self._retries_here >= self.cfg.time.retries:
                    if self._retries_here:
                        raise SimulationError(f"{exc} (after {self._retries_here} retries with smaller time "
                                              "steps)") from None
                    raise
                self._retry(exc)

    def _retry(self, exc: SimulationError) -> None:
        """Go back for a retry: to the state before the failed step (do_step restored it), or to
        the last output row's snapshot where that state is itself broken; halve the time step."""
        self._retries_here += 1
        tried = getattr(self, "dt_tried", math.nan)
        # the retries count until the run is past the time the failed step was to reach
        self._failed_at = max(self._failed_at, self.t + (tried if math.isfinite(tried) else 0.0))
        sound = self.checks.broken(self._head(), self.t) is None and "time step collapsed" not in str(exc)
        if not sound and self._snapshot is not None:
            kept = self.stats.wall_time, self.stats.retries   # (real time spent, and the count, stay)
            self._load(*self._snapshot)
            self.stats.wall_time, self.stats.retries = kept
            where = f"the last output row's state (t = {self.t:.6g} s)"
            tried = min(tried, self.dt_last) if math.isfinite(tried) else self.dt_last
        else:
            where = f"the state before it (t = {self.t:.6g} s)"
        if not math.isfinite(tried):
            tried = self.dt_last
        self.dt_cap = 0.5 * tried
        self.stats.retries += 1
        self._interval.retries += 1
        self.log(f"warning: a step failed ({exc}); retry {self._retries_here} of {self.cfg.time.retries} from "
                 f"{where} with dt <= {self.dt_cap:.3g} s")

    # -- output -----------------------------------------------------------------------------
    def point_data(self, sel: np.ndarray) -> dict[str, np.ndarray]:
        s = self.state
        surf = surface.detect_state(s, self.nl, self.par).surface
        return {"Velocity": s.v[sel], "Pressure": s.p[sel], "Density": s.rho[sel], "Temperature": s.T[sel],
                "Phase": s.phase[sel].astype(np.int32), "Id": s.id[sel], "Tag": s.tag[sel],
                "Surface": surf[sel].astype(np.int32)}

    def diag_row(self) -> dict:
        s = self.state
        liq = s.phase == LIQUID
        v = s.v[liq]
        mv = s.m[liq, None] * v
        iv = self._interval
        row = {
            "time": self.t, "dt": self.dt_last, "iterations": iv.sweeps_max,
            "density_error_max": iv.err_max,
            "kinetic_energy": float(0.5 * np.sum(s.m[liq] * np.einsum("ij,ij->i", v, v))),
            "momentum_x": float(mv[:, 0].sum()), "momentum_y": float(mv[:, 1].sum()), "momentum_z": float(mv[:, 2].sum()),
            "n_liquid": int(liq.sum()), "n_solid": int((s.phase == SOLID).sum()), "n_wall": int((s.phase == WALL).sum()),
            "step": self.step, "iterations_mean": iv.sweeps_mean,
            "iterations_max": iv.sweeps_max, "nonconverged_steps": iv.nonconv, "retries": iv.retries,
            "wall_guard_per_step": iv.guard_moves / iv.steps if iv.steps else 0.0,
            "dt_limit": self.lim_name,
            **{f"dt_{k}": float(self.lims[k]) for k in timestep.REPORTED},
            "velocity_max": timestep.max_speed(v),
            "pressure_max": float(s.p[liq].max()) if liq.any() else 0.0,
            "mass": float(s.m[s.phase != WALL].sum()), "wall_time": self.stats.wall_time,
            **self._thermal_row(),
            **(self.openings.row(self.t, self.stats, self._interval) if self.openings else {}),
            **analysis.monitor(self.cfg, s),
            "viscous_dissipation": self.stats.viscous_dissipation,
        }
        if "surface_energy" in row:   # the energy budget of a free liquid (drop cases)
            row["energy_total"] = row["kinetic_energy"] + row["surface_energy"] + row["viscous_dissipation"]
        return row

    def _thermal_row(self) -> dict:
        """Enthalpy and temperature columns (runs with heat transfer only)."""
        if self.heat is None:
            return {}
        s = self.state
        mat = s.phase != WALL
        liq = s.phase == LIQUID
        n_mat = int(mat.sum())
        total = float(np.sum(s.m[mat] * s.enthalpy[mat]))
        st = self.stats
        q = st.heat_by_wall(len(self.cfg.wall))
        return {"total_enthalpy": total,
                "solid_fraction": float((s.phase == SOLID).sum() / n_mat) if n_mat else 0.0,
                "temperature_min": float(s.T[mat].min()) if n_mat else math.nan,
                "temperature_max": float(s.T[mat].max()) if n_mat else math.nan,
                "temperature_mean_liquid": float(np.mean(s.T[liq])) if liq.any() else math.nan,
                **{f"heat_from_wall_{i}": qi for i, qi in enumerate(q)},
                "heat_from_walls": float(sum(q)), "enthalpy_out": st.enthalpy_out,
                "enthalpy_balance": self._enthalpy_balance(total, sum(q))}

    def _enthalpy_balance(self, total: float, heat_in: float) -> float:
        """H - H(0) - (heat from the walls) + (enthalpy removed) [J]: 0 to round-off where conduction
        conserves energy; NaN with inlets (their buffers are held at the inlet's temperature, a
        supply this balance does not count) and before the initial enthalpy is known."""
        e0 = self.initial.get("total_enthalpy", math.nan) if self.initial else math.nan
        if self.openings and self.openings.inlets:
            return math.nan
        return total - e0 - heat_in + self.stats.enthalpy_out

    @property
    def frame(self) -> int:
        """Output rows written so far (RunOutput)."""
        return self.output.frame

    def write_output(self, final: bool = False) -> None:
        """An output row: a frame, a diagnostics row and (at every interval, or ``final``) a
        checkpoint; in memory (no output folder) the diagnostics row alone."""
        if self.out is None:
            self.diag.add(self.diag_row())
            self._reset_interval()
            if self.cfg.time.retries and not final:
                self._snapshot = ({k: a.copy() for k, a in self.state.arrays().items()}, self._meta())
            return
        if not final:
            self.output.check_space(self.log)
        self.output.write_frame(self.state, self.t, self.point_data)
        self.diag.add(self.diag_row())
        self.output.written += self.diag.write()
        self._reset_interval()
        if self.cfg.output.checkpoint and not final:
            # fresh lists and active region at every checkpoint: the run goes on from the state
            # and lists the checkpoint holds (as a resumed run does)
            self.active.reset()
            self.rebuild()
        if self.cfg.output.checkpoint or final:
            self.write_checkpoint()
        self.output.end_row()
        if self.cfg.time.retries and not final:
            self._snapshot = ({k: a.copy() for k, a in self.state.arrays().items()}, self._meta())

    def _reset_interval(self) -> None:
        self._interval = IntervalStats(start=self.t)

    def _meta(self) -> dict:
        """The loop's counters, as a checkpoint holds them."""
        return {"time": self.t, "step": self.step, "next_output": self.next_output,
                "stats": json.dumps(self.stats.to_dict()), "mass0": self.mass0, "mass0_exact": str(self.mass0_exact),
                "dt_last": self.dt_last, "initial": json.dumps(self.initial),
                "config": config_to_toml(self.cfg), "dt_cap": self.dt_cap,
                "omega": float(self.ws.omega) if self.ws is not None else math.inf,
                "frame": self.output.frame, "pvd": json.dumps(self.output.pvd),
                "interval": json.dumps(asdict(self._interval)), "active": json.dumps(self.active.to_dict()),
                "x_built": self.nl.x_built.copy()}

    def write_checkpoint(self) -> None:
        self.output.write_checkpoint(self.state, self._meta())

    def restore(self, force: bool = False) -> None:
        """The state and counters of the newest intact checkpoint.  A case that differs from the
        one the checkpoint ran (its config.toml edited) is refused unless ``force``, where more
        than :data:`RESUMABLE_KEYS` changed; the changed keys are named either way."""
        s, meta = self.output.read_checkpoint(self.log)
        from . import __version__

        if meta.get("shizuku_version") != __version__:
            self.log(f"warning: the checkpoint was written by shizuku {meta.get('shizuku_version')}, this is "
                     f"{__version__}: the resumed run may differ from one run by a single version")
        if "config" in meta:
            changed = changed_keys(load_config_text(meta["config"]), self.cfg)
            physics = [k for k in changed if k not in RESUMABLE_KEYS]
            if physics and not force:
                raise CaseError(
                    f"the case in {str(self.out / 'config.toml')!r} differs from the one the checkpoint ran in "
                    f"{', '.join(physics)}: resuming would change the physics on the way. Undo the change, or give "
                    "--force to resume with it (the run is then no longer one case); only "
                    f"{', '.join(sorted(RESUMABLE_KEYS))} may change freely.")
            if changed:
                self.log(f"{'warning: ' if physics else ''}resuming with changed {', '.join(changed)}")
        self._load(s, meta)
        self.diag.load_until(self.t)

    def _load(self, arrays, meta: dict) -> None:
        """The state (a ParticleState, or its arrays, copied) and counters of a checkpoint or of
        the last output row's snapshot; the terms and lists are made anew, as in a new run."""
        s = arrays if isinstance(arrays, ParticleState) else ParticleState({k: a.copy() for k, a in arrays.items()})
        self.state = s
        self.output.frame = int(meta["frame"])
        self.output.pvd = [tuple(e) for e in json.loads(meta["pvd"])]
        self.dt_cap = float(meta.get("dt_cap", math.inf))
        self._interval = IntervalStats(**json.loads(meta["interval"])) if "interval" in meta else IntervalStats()
        self.nl = self.ws = None
        self.active = ActiveRegion.from_dict(json.loads(meta["active"])) if "active" in meta else ActiveRegion()
        self.t, self.step = float(meta["time"]), int(meta["step"])
        self.next_output = float(meta["next_output"])
        self.stats = RunStats.from_dict(json.loads(meta["stats"]))
        self.mass0 = float(meta["mass0"])
        self.mass0_exact = Fraction(str(meta["mass0_exact"]))
        self.dt_last = float(meta["dt_last"])
        self.initial = json.loads(meta["initial"]) if "initial" in meta else {}
        self._set_domain()
        self._make_terms()
        self.rebuild(built=meta.get("x_built"))
        self.ws.omega = float(meta.get("omega", math.inf))   # the correction's relaxation, as it had lowered

    def summary(self, status: str, reason: str = "") -> dict:
        """summary.json's content: ``status`` (completed, failed, interrupted) and its ``reason``
        in words, the run's totals and the case analysis's metrics."""
        s = self.state
        st = self.stats
        liq = s.phase == LIQUID
        # the mass balance, exact: what is here against what was, came in and was taken out
        m0 = self.mass0_exact + Fraction(st.inlet_mass_exact)
        balance = Openings.free_mass(s) - m0 + Fraction(st.outlet_mass_exact)
        out = {
            "case": self.cfg.case.name, "status": status, "reason": reason, "time": self.t, "steps": self.step,
            "n_particles": int(s.n), "n_liquid": int(liq.sum()), "n_solid": int((s.phase == SOLID).sum()),
            "n_wall": int((s.phase == WALL).sum()),
            "iterations_mean": st.sweeps_total / st.steps_total if st.steps_total else 0.0,
            "density_error_max": st.density_error_max, "nonconverged_steps": st.nonconverged_total,
            "mass_change": float(balance / m0) if m0 > 0 else 0.0, "wall_time_s": st.wall_time,
            "wall_guard_corrections": int(st.wall_guard_corrections), "particles_removed": int(st.removed),
            "retries": int(st.retries),
            "particle_steps_per_s": (st.steps_total * int((s.phase != WALL).sum()) / st.wall_time)
            if st.wall_time > 0 else 0.0,
        }
        if self.heat is not None:
            row = self._thermal_row()
            e0 = self.initial.get("total_enthalpy", math.nan)
            out.update({"solid_fraction": row["solid_fraction"], "total_enthalpy": row["total_enthalpy"],
                        "total_enthalpy_initial": e0,
                        "enthalpy_change": (row["total_enthalpy"] - e0) / abs(e0) if e0 else math.nan,
                        "heat_from_walls": row["heat_from_walls"], "enthalpy_out": row["enthalpy_out"],
                        "enthalpy_balance_error": row["enthalpy_balance"] / abs(e0) if e0 else math.nan})
        if self.openings:
            out.update(self.openings.summary(self.t, st))
        out.update(analysis.analyse(self.cfg, s, self.t, _diag_columns(self), self.initial))
        return out

    # -- the loop -------------------------------------------------------------------------
    def run(self, end_time: float, progress=None) -> dict:
        interval = self.cfg.case.output_interval
        old = self._install_signals()
        t_wall = _time.perf_counter()
        status = "completed"
        try:
            if self.step == 0 and self.frame == 0:
                # the first output row, at t = 0; its checkpoint records the next output time, so a
                # run resumed from it goes on to that time
                self.next_output = interval
                self.write_output()
            while self.t < end_time * (1 - 1e-12):
                self.release_gates()
                t0 = _time.perf_counter()
                try:
                    self.healing_step(end_time)
                finally:
                    self.stats.wall_time += _time.perf_counter() - t0
                if self.t >= self.next_output * (1 - 1e-12) or self.t >= end_time * (1 - 1e-12):
                    while self.next_output <= self.t * (1 + 1e-12):
                        self.next_output += interval
                    self.write_output()   # the checkpoint records the next output time
                if progress is not None:
                    progress(self)
                if self._stop_signal is not None:
                    raise Interrupted(self._stop_signal)
        except OutputError as exc:
            # a file could not be written: what was written before stays as it is; the summary
            # says why where it still fits
            err = self._stopped_by(exc)
            if self.out is not None:
                try:
                    write_text(self.out / "summary.json", summary_json(self.summary("failed", str(err))))
                except OutputError:
                    pass
            raise err from None
        except SimulationError as exc:
            status = "failed"
            if self.out is not None:
                self.write_output(final=True)
                write_text(self.out / "summary.json", summary_json(self.summary(status, str(exc))))
            raise
        except (Interrupted, KeyboardInterrupt) as exc:
            if self.out is not None:
                self.diag.write()
                self.write_checkpoint()
                # the case's figures so far (a resumed run overwrites them when it ends)
                summary = self.summary("interrupted", f"stopped by {str(exc) or 'SIGINT'} at t = {self.t:.6g} s; "
                                                      "--resume continues it")
                summary["wall_time_total_s"] = _time.perf_counter() - t_wall
                write_text(self.out / "summary.json", summary_json(summary))
            raise Interrupted(str(exc) or "SIGINT") from None
        finally:
            self._restore_signals(old)
        summary = self.summary(status, f"reached the end time {end_time:.6g} s")
        summary["wall_time_total_s"] = _time.perf_counter() - t_wall
        if self.out is not None:
            try:
                write_text(self.out / "summary.json", summary_json(summary))
            except OutputError as exc:
                raise self._stopped_by(exc) from None
        return summary

    def _stopped_by(self, exc: OutputError) -> OutputError:
        """``exc`` with what it means for this run: where it stopped and how to go on (resume from
        the checkpoint that is on disk, or rerun where none is yet)."""
        advice = getattr(exc, "advice", "fix the cause")
        on_disk = self.out is not None and has_checkpoint(self.out)
        if on_disk:
            from .io.checkpoint import CHECKPOINT as newest

            how = (f"the checkpoint on disk ({newest}) continues it: {advice} and resume "
                   f"(shizuku run --resume {self.out})")
        else:
            how = f"no checkpoint was written yet: {advice} and rerun (--force)"
        err = OutputError(f"{exc} The run stopped at t = {self.t:.6g} s (step {self.step}); every file written "
                          f"before is intact, and {how}.")
        err.advice = advice
        return err

    def _install_signals(self):
        if not _main_thread():
            return None

        def handler(signum, frame):
            self._stop_signal = signal.Signals(signum).name

        return {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}

    @staticmethod
    def _restore_signals(old):
        if old:
            for sig, h in old.items():
                signal.signal(sig, h)


def _main_thread() -> bool:
    import threading

    return threading.current_thread() is threading.main_thread()


def _check_out(out: Path, force: bool) -> None:
    """Refuse an output path that is a file, or a non-empty directory without ``force`` (nothing
    is created here: the case is built first)."""
    if out.exists() and not out.is_dir():
        raise CaseError(f"output path {str(out)!r} exists and is not a directory.")
    if out.exists() and any(out.iterdir()) and not force:
        raise CaseError(f"output directory {str(out)!r} is not empty; use --force to overwrite it or "
                        f"--resume to continue the run in it.")


def _prepare_out(out: Path, force: bool) -> None:
    _check_out(out, force)
    if out.exists() and force:
        for name in ("frames",):
            d = out / name
            if d.is_dir():
                for f in d.iterdir():
                    f.unlink()
        for f in ("particles.pvd", "diagnostics.csv", "summary.json", CHECKPOINT, PREVIOUS, "config.toml"):
            (out / f).unlink(missing_ok=True)
    try:
        (out / "frames").mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        from .io.atomic import output_error

        raise output_error(out / "frames", exc) from None


def kernels_cached(package: Path | None = None) -> bool:
    """Whether numba's cache holds the position correction's kernels (the package's own
    __pycache__, or NUMBA_CACHE_DIR): if not, the first steps compile them."""
    import numba

    package = Path(__file__).parent if package is None else Path(package)
    places = [package / "physics" / "__pycache__"]
    if getattr(numba.config, "CACHE_DIR", ""):
        places.append(Path(numba.config.CACHE_DIR))
    return any(next(d.rglob("pressure_correction*.nbi"), None) is not None for d in places if d.is_dir())


def set_threads(threads: int | None) -> None:
    """Run the kernels on ``threads`` threads (None: numba's default, all cores or
    NUMBA_NUM_THREADS); at most the number numba started with."""
    if threads is None:
        return
    import numba

    most = numba.config.NUMBA_NUM_THREADS
    if not 1 <= int(threads) <= most:
        raise CaseError(f"threads = {threads} is outside 1 .. {most} (the threads numba has here; "
                        "set NUMBA_NUM_THREADS before starting Python for more).")
    numba.set_num_threads(int(threads))


@dataclass
class Calibration:
    """What :func:`calibrate` measured: ``steps`` steps of ``seconds_per_step`` [s] each on
    ``threads`` threads, their mean time step ``dt_mean`` [s] and correction sweeps per step."""

    steps: int
    seconds_per_step: float
    dt_mean: float
    sweeps_mean: float
    threads: int


def calibrate(cfg: Config, *, steps: int = 10, budget_s: float = 5.0, threads: int | None = None) -> Calibration:
    """Time the first steps of a case on this machine, in memory (nothing is written): the
    particles are built, one step is taken untimed (it loads or compiles the kernels), then up to
    ``steps`` more are timed, or fewer where they take longer than ``budget_s`` [s].  The case's
    relaxation is left out (it costs the same per step)."""
    set_threads(threads)
    import numba

    quiet = cfg.model_copy(update={"relaxation": cfg.relaxation.model_copy(update={"time": 0.0})})
    sim = Simulation(quiet, None)
    sim.initialise()
    end = cfg.case.end_time
    sim.next_output = min(cfg.case.output_interval, end)
    sim.do_step(end)   # untimed: kernels loaded (or compiled) here
    wall = 0.0
    n = sweeps = 0
    t0_sim = sim.t
    while n < steps and wall < budget_s and sim.t < end * (1 - 1e-12):
        if sim.t >= sim.next_output * (1 - 1e-12):
            sim.next_output += cfg.case.output_interval
        t0 = _time.perf_counter()
        sim.do_step(end)
        wall += _time.perf_counter() - t0
        n += 1
        sweeps += sim.last_info.sweeps
    n = max(n, 1)
    return Calibration(n, wall / n, (sim.t - t0_sim) / n, sweeps / n, numba.get_num_threads())


def run(case, out=None, *, end_time: float | None = None, overrides=None, force: bool = False,
        progress=None, log=None, threads: int | None = None) -> Result:
    """Run a case from t = 0 to its end time and return a :class:`Result`.

    Args:
        case: a built-in case name (``shizuku.builtin_cases()``), the path of a TOML case file, or
            a :class:`~shizuku.config.Config` from :func:`~shizuku.config.load_case`.
        out: directory for the result files (``config.toml``, ``particles.pvd`` and ``frames/``,
            ``diagnostics.csv``, ``summary.json``, ``checkpoint.h5``); None writes nothing and
            keeps the diagnostics in memory.
        end_time: simulated end time [s], replacing ``case.end_time``.
        overrides: changes to the case before it is validated, ``{"section.key": value}`` or
            ``["section.key=value", ...]`` (values in the keys' units; a name or path ``case``
            only).
        force: overwrite the result files of a non-empty ``out``.
        progress: called as ``progress(sim)`` after every step with the
            :class:`Simulation` (``sim.t`` [s], ``sim.step``, ``sim.dt_last`` [s]).
        log: called with each message line (str) of the run; None is silent.
        threads: threads for the kernels (None: all cores or ``NUMBA_NUM_THREADS``).

    Raises:
        CaseError: bad input (an unknown key, a value out of range, a non-empty ``out``).
        SimulationError: the physics broke down; the last good state is on disk in ``out``.
        Interrupted: SIGINT or SIGTERM; a checkpoint was written and :func:`resume` continues.
    """
    set_threads(threads)
    cfg = case if isinstance(case, Config) else load_case(case, overrides)
    if end_time is not None:
        if not end_time > 0:
            raise CaseError(f"--end-time must be positive (got {end_time!r}).")
        cfg = cfg.model_copy(update={"case": cfg.case.model_copy(update={"end_time": float(end_time)})})
    outp = Path(out) if out is not None else None
    if outp is not None:
        _check_out(outp, force)
    sim = Simulation(cfg, outp, log=log)
    sim.initialise()   # the particles exist before anything is written
    if outp is not None:
        _prepare_out(outp, force)
        write_text(outp / "config.toml", config_to_toml(cfg))
    summary = sim.run(cfg.case.end_time, progress)
    return Result(sim.state, _diag_columns(sim), summary, outp, cfg)


def resume(out, *, end_time: float | None = None, progress=None, log=None, threads: int | None = None,
           output_interval: float | None = None, force: bool = False) -> Result:
    """Continue the run in ``out`` from its checkpoint and return a :class:`Result`.

    Args:
        out: a directory written by :func:`run` (it needs ``config.toml`` and ``checkpoint.h5``).
        end_time: a new simulated end time [s] (default: the run's ``case.end_time``); a later
            one extends a finished run.
        progress, log, threads: as for :func:`run`.
        output_interval: a new ``case.output_interval`` [s], used from the next output on.
        force: resume even where the run's config.toml was edited in keys that change the
            physics (they are named in the error otherwise).

    The newest intact checkpoint is used: ``checkpoint.h5``, or ``checkpoint.prev.h5`` with a
    warning where the newest is damaged (its checksum differs, or it is truncated).

    The run's ``config.toml`` is updated with the new end time and output interval; the
    result files are appended to, and the continued run equals an uninterrupted one bitwise.
    A warning is logged where the run is already at its end time.
    """
    set_threads(threads)
    outp = Path(out)
    if not has_checkpoint(outp) or not (outp / "config.toml").exists():
        raise CaseError(f"{str(outp)!r} holds no run to resume (needs config.toml and {CHECKPOINT} "
                        f"or {PREVIOUS}).")
    cfg = load_case(outp / "config.toml")
    changes = {k: float(v) for k, v in (("end_time", end_time), ("output_interval", output_interval)) if v is not None}
    for k, v in changes.items():
        if not v > 0:
            raise CaseError(f"case.{k} must be positive (got {v:g}) to resume {str(outp)!r}.")
    if changes:
        cfg = cfg.model_copy(update={"case": cfg.case.model_copy(update=changes)})
    sim = Simulation(cfg, outp, log=log)
    sim.restore(force=force)
    if changes:
        write_text(outp / "config.toml", config_to_toml(cfg))
    if sim.t >= cfg.case.end_time * (1 - 1e-12):
        sim.log(f"warning: the run in {str(outp)!r} is already at t = {sim.t:.6g} s, not before its end time "
                f"{cfg.case.end_time:.6g} s; nothing to continue (give a later --end-time to extend it)")
    summary = sim.run(cfg.case.end_time, progress)
    return Result(sim.state, _diag_columns(sim), summary, outp, cfg)


# the keys a resumed run may change without --force: they do not touch the physics
RESUMABLE_KEYS = frozenset({"case.end_time", "case.output_interval", "case.name", "case.description"})


def load_config_text(text: str) -> Config:
    """A Config from the TOML text a checkpoint carries (validated like a case file)."""
    import tomllib

    from .config import config_from_tree

    return config_from_tree(tomllib.loads(text), "the checkpoint's case")


def changed_keys(a: Config, b: Config) -> list[str]:
    """The dotted keys (``fluid.viscosity``, ``body.0.radius``) whose values differ in a and b."""
    def flat(v, prefix=""):
        if isinstance(v, dict):
            out = {}
            for k, x in v.items():
                out.update(flat(x, f"{prefix}{k}."))
            return out
        if isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            out = {f"{prefix}count": len(v)}
            for i, x in enumerate(v):
                out.update(flat(x, f"{prefix}{i}."))
            return out
        return {prefix[:-1]: v}

    fa, fb = flat(a.model_dump(mode="json")), flat(b.model_dump(mode="json"))
    return sorted(k for k in set(fa) | set(fb) if fa.get(k) != fb.get(k))


def _diag_columns(sim: Simulation) -> dict:
    if sim.out is not None and (sim.out / "diagnostics.csv").exists():
        return read_csv(sim.out / "diagnostics.csv")
    rows = sim.diag.rows
    return {k: [r.get(k) for r in rows] for k in sim.diag.columns}

