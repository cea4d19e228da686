"""The time step — the only place that orders the physics (SPEC §1, the paper's §2).

:func:`advance` runs these stages in this order; each names the arrays it reads and writes.

    0. free surface and normals              surface.py (Marrone et al. 2010)
    1. external forces and inertial move     v* = v + dt (F/rho - grad P_old/rho) ; r* = r + dt v*
                                             F: gravity, surface tension (eq. 4, surface_tension.py)
                                             (eq. 2, 3rd term; P_old: incremental projection;
                                             warm_start_region "interior": P_old = 0 on the
                                             surface band, pressure_correction.restart_near_surface)
    2. viscous term at r*                    v** = v* + dt a_visc ; r** = r* + dt^2 a_visc (eq. 2, 2nd term)
    3. position correction                   iterate  rho (eq. 1) -> dp -> dr (eq. 2, 1st term)
                                             until the density is uniform; P = P_old + sum of dp
    4. velocity update                       v = v** + (r_corrected - r**) / dt
    5. particle shifting                     r += dr_shift (shifting.py, Lind et al. 2012)
    6. heat conduction at the new positions  h += dt dh/dt (eq. 3, heat.py)
    7. phase change                          T, phase from h (phase_change.py): a liquid that has
                                             lost its latent heat freezes in place and acts as a wall

Which neighbour pairs each stage runs over is the :class:`Lists` object's business (the lists
hold the pairs within 2h + skin; a stage asks for those within the support at the current
positions, and gets them cut to it or whole), so the physics code sees only records.Pairs.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from .neighbors import room_to_cut, trim_into
from .physics import body_forces, pressure_correction, shifting, surface, viscosity, walls
from .physics.pressure_correction import Scratch, Solver
from .physics.projection import Projection, ProjectionSettings
from .physics.shifting import Shifting
from .physics.surface import SurfaceFields
from .physics.viscosity import Viscous
from .records import Kernel, Pairs, Sets, fields
from .state import LIQUID, ParticleState

# (a hair over 2h, so that a pair on the support's edge is never lost to rounding)
SUPPORT = 2.0 * (1.0 + 1e-9)


@dataclass(frozen=True)
class Params:
    """Constants of a run, derived once from the configuration (run.make_params), one record per
    part of the step."""

    kernel: Kernel             # kernel constants and the periodic box
    rho0: float                # rest density [kg/m^3]
    gravity: np.ndarray        # (3,) [m/s^2]
    dx: float                  # initial particle spacing [m]
    solver: Solver             # the position correction
    omega: float               # the correction's relaxation ceiling
    warm_start_region: str     # registry name, pressure_correction.WARM_START_REGIONS
    shifting: str              # registry name, shifting.METHODS, or "none"
    shift: Shifting            # the shifting's constants
    viscous: Viscous           # the viscous operator's constants
    projection: ProjectionSettings | None = None   # the pressure by projection (None: the position correction)

    @property
    def h(self) -> float:
        return self.kernel.h

    @property
    def box(self) -> np.ndarray:
        return self.kernel.box


@dataclass
class StepInfo:
    sweeps: int
    density_error: float
    converged: bool
    viscous_work: float = 0.0   # the kinetic energy the viscous term added to the liquid (<= 0) [J]
    wall_heat: np.ndarray | None = None   # heat each wall gave the liquid and solid (heat transfer on) [J]


class Workspace:
    """Work arrays reused from step to step (reallocated only when N changes), one meaning each."""

    def __init__(self, n: int):
        self.n = n
        self.x_pred = np.zeros((n, 3))            # positions entering the correction (stage 3) [m]
        self.grad_p = np.zeros((n, 3))            # the predictor's sum of P_old (stage 1, fused in the detection)
        self.a_tension = np.zeros((n, 3))         # surface-tension acceleration (stage 1) [m/s^2]
        self.a_visc = np.zeros((n, 3))            # viscous acceleration (stage 2) [m/s^2]
        self.vg = np.zeros((n, 3))                # velocities the viscous term reads (walls: ghost) [m/s]
        self.q = np.zeros(n)                      # m / rho per particle (viscosity.apply_viscosity) [m^3]
        self.shift = np.zeros((n, 3))             # the shifting's displacement (stage 5) [m]
        self.a_pressure = np.zeros((n, 3))        # -grad P / rho of the projection (stage 3, scheme "projection") [m/s^2]
        self.dp = np.zeros(n)                     # the correction's arrays: pressure_correction.Scratch
        self.err = np.zeros(n)
        self.disp = np.zeros((n, 3))
        self.coef = np.zeros(n)
        self.diag = np.zeros(n)
        self.dp_prev = np.zeros(n)
        self.p_floor = np.zeros(n)                # lower bound of P [Pa] (0, or gamma kappa < 0 under a concave surface)
        self.p_wall = np.zeros(n)
        self.liquid_w = np.zeros(n)               # 1.0 liquid, 0.0 wall or solid (walls.liquid_weight), each step
        self.beside_walls = np.zeros(n, np.bool_)  # liquid with a wall or solid neighbour (walls.liquid_beside_walls)
        self.lam = np.ones(n)                     # free-surface arrays: surface.SurfaceFields
        self.normal = np.zeros((n, 3))
        self.grad_c = np.zeros((n, 3))
        self.surface = np.zeros(n, np.int8)
        self.band = np.zeros(n, np.int8)
        self.liquid = np.zeros(0, np.int64)           # indices of the liquid particles (set each step)
        self.near_walls = np.zeros(0, np.int64)       # indices of the walls with liquid nearby (each step)
        self.omega = np.inf                       # relaxation the next correction starts from (capped by Params.omega)
        self.projection = None                    # physics.projection.Projection (scheme "projection"), made on first use

    @classmethod
    def ensure(cls, ws: "Workspace | None", n: int) -> "Workspace":
        return ws if ws is not None and ws.n == n else cls(n)

    STEP_ATTRIBUTES = ("liquid", "near_walls", "omega", "projection")   # set by each step, not per-particle arrays

    def head(self, n: int) -> "Workspace":
        """The workspace of a step over the first ``n`` particles only (the active head,
        ParticleState.head): its per-particle arrays are views of these; :meth:`take` hands the
        step's other attributes back."""
        if n == self.n:
            return self
        h = object.__new__(Workspace)
        for k, v in vars(self).items():
            setattr(h, k, v[:n] if isinstance(v, np.ndarray) and k not in self.STEP_ATTRIBUTES else v)
        h.n = n
        return h

    def take(self, other: "Workspace") -> None:
        """Keep the per-step attributes a step set on ``other`` (a :meth:`head` of this one)."""
        if other is not self:
            for k in self.STEP_ATTRIBUTES:
                setattr(self, k, getattr(other, k))

    def sets(self) -> Sets:
        return Sets(self.liquid, self.near_walls, self.liquid_w, self.beside_walls)

    def correction(self) -> Scratch:
        return Scratch(self.dp, self.err, self.disp, self.coef, self.diag, self.dp_prev, self.p_floor, self.p_wall)

    def surface_fields(self) -> SurfaceFields:
        return SurfaceFields(self.lam, self.normal, self.grad_c, self.surface)


class Lists:
    """The neighbour-list policy of one step: which pairs each stage runs over.

    The lists (neighbors.NeighborList) hold the pairs within 2h + skin of the last build, and in
    a flow a third of their entries lie beyond the support.  :meth:`at_start` gives the lists cut
    to the support at the step's start positions (where enough passes run there to repay the cut:
    surface tension or the pressure predictor), :meth:`moved` the lists cut to
    (2 + TRIM_MARGIN) h after the inertial move (stages 2-3), and :meth:`corrected` the lists
    of the correction's last sweep for stage 5 where they still hold every pair within 2h.

    Every cut of the step is written into one pair of arrays (:attr:`cut_arrays`, as large as
    the lists), each over the one before (neighbors.trim_into), the correction's own cuts
    included: a cut is read only by the stages after it until the next, so the step holds the
    lists and one cut, never two."""

    def __init__(self, nl, h: float, box: np.ndarray):
        self.nl = nl
        self.h = h
        self.box = box
        self.full = Pairs(nl.start, nl.nbr)
        self.cut_arrays = None
        self.last = self.full
        self.last_drift = np.inf

    def _cut(self, x, radius: float) -> Pairs:
        if self.cut_arrays is None:
            self.cut_arrays = Pairs(*room_to_cut(self.nl.start, self.nl.nbr))
        trim_into(x, self.nl.start, self.nl.nbr, float(radius), self.box, *self.cut_arrays)
        return self.cut_arrays   # (its rows end at start[a + 1]: the entries past the cut's are never read)

    def at_start(self, x, cut: bool) -> Pairs:
        return self._cut(x, SUPPORT * self.h) if cut else self.full

    def moved(self, x) -> Pairs:
        return self._cut(x, (2.0 + pressure_correction.TRIM_MARGIN) * self.h)

    def after_correction(self, lists: Pairs, drift: float) -> None:
        self.last, self.last_drift = lists, drift

    def corrected(self, pushed: int) -> Pairs:
        """The last sweep's lists unless the wall guard moved a particle or they may miss a pair."""
        fresh = pushed == 0 and 2.0 * self.last_drift < pressure_correction.TRIM_MARGIN * self.h
        return self.last if fresh else self.full


@njit(parallel=True, fastmath=True, cache=True)
def _velocity_update(v, x, x_pred, phase, dt):
    for a in prange(x.shape[0]):
        if phase[a] == LIQUID:
            for k in range(3):
                v[a, k] += (x[a, k] - x_pred[a, k]) / dt


@dataclass
class Step:
    """What the stages of one step share: the state and its records, the run's constants and
    terms, the neighbour-list policy, the step's length, and what the stages hand on."""

    s: ParticleState
    par: Params
    ws: Workspace
    lists: Lists
    dt: float
    tension: object = None     # physics.surface_tension.SurfaceTension, or None
    heat: object = None        # physics.heat.HeatTransfer, or None
    guard: object = None       # callable(state) -> particles pushed out of walls, or None
    restart: object = None     # the warm start's restart depth (pressure_correction.restart_depth)
    near: Pairs = None         # the lists at the step's start positions (stages 0-1)
    moved: Pairs = None        # the lists after the inertial move (stages 2-3)
    drift: float = 0.0         # bound on the move since ``moved`` was cut [m]
    pushed: int = 0            # particles the wall guard moved after the correction
    viscous_work: float = 0.0  # the kinetic energy the viscous term added (stage 2) [J]
    info: StepInfo = None

    @property
    def F(self):
        return fields(self.s)

    @property
    def detection(self) -> bool:
        """The free-surface detection runs where surface tension or shifting needs it."""
        return self.tension is not None or self.par.shifting != "none"

    @property
    def fused(self) -> bool:
        """The warm start's predictor sum is formed in the detection's pass."""
        return self.par.solver.warm_start and self.detection and self.restart is None


def form_sets(s: ParticleState, nl, ws: Workspace) -> Sets:
    """The index sets of the state ``s`` over the lists ``nl`` (neighbors.NeighborList), into
    ``ws``: the liquid, the walls with liquid in their lists, the liquid weight and the liquid
    beside walls (walls.py)."""
    ws.liquid = np.flatnonzero(s.phase == LIQUID)
    ws.near_walls = walls.near_walls(s.phase, nl.start, nl.nbr)
    walls.liquid_weight(s.phase, ws.liquid_w)
    walls.liquid_beside_walls(s.phase, nl.start, nl.nbr, ws.near_walls, ws.beside_walls, nl.wall_rows)
    return ws.sets()


def index_sets(st: Step) -> None:
    """Reads phase and the lists; writes ws.liquid, near_walls, liquid_w, beside_walls; with the
    laplace-pressure surface tension, p becomes P_dyn = P - p_capillary for the step's stages
    (physics/laplace_pressure.py)."""
    form_sets(st.s, st.lists.nl, st.ws)
    if st.tension is not None:
        st.tension.split(st.s)
    st.near = st.lists.at_start(st.s.x, cut=st.tension is not None or st.par.solver.warm_start)


def free_surface(st: Step) -> None:
    """Stage 0.  Reads x, m, rho, phase (and p with the fused predictor); writes ws.lam, normal,
    grad_c, surface, band (and the predictor's ws.coef, grad_p; walls' p)."""
    if not st.detection:
        return
    ws, par = st.ws, st.par
    if st.fused:
        pressure_correction.predictor_coefficients(st.F, st.near, ws.sets(), par.kernel, par.solver, ws.correction())
    surface.detect(st.F, st.near, ws.liquid, par.kernel, par.rho0, ws.surface_fields(),
                   coef=ws.coef if st.fused else None, grad_p=ws.grad_p)
    surface.surface_band(st.s.x, st.s.phase, st.near, par.kernel, ws.surface, shifting.BAND_HOPS, ws.band)
    if st.restart is not None:
        pressure_correction.restart_near_surface(st.s.p, ws.liquid, ws.band, st.restart)


def pressure_predictor(st: Step) -> None:
    """Stage 1, the incremental projection's part: v -= dt grad P_old / rho.  Reads x, m, rho, p
    (ws.grad_p where fused); writes v (and the walls' p)."""
    if not st.par.solver.warm_start:
        return
    ws, par = st.ws, st.par
    if st.fused:
        pressure_correction.add_pressure_velocity(st.s.v, ws.liquid, ws.grad_p, st.dt)
    else:
        pressure_correction.pressure_predictor(st.F, st.near, ws.sets(), par.kernel, par.solver, ws.correction(),
                                               st.dt, ws.grad_p)


def surface_tension(st: Step) -> None:
    """Stage 1, eq. (4): v += dt f_st / rho.  Reads x, rho, ws.surface, normal, grad_c, band;
    writes v, ws.a_tension, p_floor."""
    if st.tension is not None:
        st.tension.accelerate(st.s, st.lists.nl, st.ws, st.par, st.dt, near=st.near)


def inertial_move(st: Step) -> None:
    """Stage 1: v* = v + dt g, r* = r + dt v*.  Reads and writes v, x."""
    body_forces.inertial_move(st.s.x, st.s.v, st.s.phase, st.par.gravity, st.dt)


def viscous_term(st: Step) -> None:
    """Stage 2, eq. (2)'s 2nd term at r*.  Reads x, v, m, rho, mu; writes v, x, ws.vg, a_visc
    (and the kinetic energy it took, st.viscous_work)."""
    ws, par = st.ws, st.par
    st.moved = st.lists.moved(st.s.x)
    wall_v = st.dt * par.gravity if par.projection is not None else np.zeros(3)   # (viscosity.wall_ghost_velocity)
    viscosity.wall_ghost_velocity(st.F, st.moved, ws.sets(), par.kernel, ws.vg, wall_v)
    viscosity.apply_viscosity(st.F, st.moved, ws.liquid, par.kernel, par.viscous, st.dt, ws.a_visc, ws.vg, ws.q)
    st.drift = st.dt * st.dt * pressure_correction.max_norm(ws.a_visc, ws.liquid)   # the viscous move
    st.viscous_work = viscosity.kinetic_energy_change(st.s.v, st.s.m, ws.a_visc, ws.liquid, st.dt)


def position_correction(st: Step) -> None:
    """Stage 3, eq. (1)-(2): iterate until the density is uniform.  Reads x, m, rho, p, p_floor;
    writes x, rho, p, ws.x_pred, the correction's scratch, ws.omega (and p_capillary with the
    laplace-pressure model)."""
    ws, par = st.ws, st.par
    ws.x_pred[:] = st.s.x
    if par.projection is not None:
        project_pressure(st)
        return
    sweeps, err, ok, omega, last, last_drift = pressure_correction.correct_positions(
        st.F, st.lists.full, ws.sets(), par.kernel, par.solver, ws.correction(), st.dt, min(par.omega, ws.omega),
        cut=st.moved, drift=st.drift)
    st.lists.after_correction(last, last_drift)
    ws.omega = omega * pressure_correction.OMEGA_RECOVER   # a lowered relaxation regrows step by step
    st.info = StepInfo(sweeps, err, ok, st.viscous_work)
    if st.tension is not None:   # P = P_dyn + this step's Laplace pressure (laplace-pressure model)
        st.tension.join(st.s)


def project_pressure(st: Step) -> None:
    """Stage 3 with ``solver.scheme = "projection"`` (physics/projection.py): one Poisson solve for
    P, P on the surface from the surface tension (gamma kappa with the laplace-pressure model, else
    0), then r -= dt^2 grad P / rho.  Reads x, v, m, phase, ws.surface, band; writes p, rho, x,
    ws.a_pressure."""
    ws, par, s = st.ws, st.par, st.s
    if ws.projection is None:
        ws.projection = Projection()
    p_void = st.tension.void_pressure(s, st.moved, par) if st.tension is not None else np.zeros(s.n)
    iters, err, ok, move = ws.projection.project(s, st.moved, ws.liquid, par.kernel, par.projection, st.dt, ws.band,
                                                 p_void, ws.a_pressure, not par.kernel.box.any())
    st.lists.after_correction(st.moved, st.drift + move)
    st.info = StepInfo(iters, err, ok, st.viscous_work)


def velocity_update(st: Step) -> None:
    """Stage 4: v = v** + (r_corrected - r**) / dt.  Reads x, ws.x_pred; writes v."""
    _velocity_update(st.s.v, st.s.x, st.ws.x_pred, st.s.phase, st.dt)


def wall_guard(st: Step) -> None:
    """Stage 4b, the last resort: a liquid particle the correction left inside a wall's solid is
    moved to the nearest free exit, and loses the part of its velocity that points back into the
    wall (after the velocity update, so the move itself is no velocity: a push of 0.1 mm in a
    step of 0.2 ms would otherwise throw the particle off at 0.5 m/s).  Reads x, v; writes x, v."""
    st.pushed = st.guard(st.s) if st.guard is not None else 0


def particle_shifting(st: Step) -> None:
    """Stage 5.  Reads x, m, rho, ws.band, normal; writes x, ws.shift."""
    if st.par.shifting == "none":
        return
    shifting.apply(st.par.shifting, st.F, st.lists.corrected(st.pushed), st.par, st.ws)
    if st.guard is not None:
        st.guard(st.s)


def heat_and_phase(st: Step) -> None:
    """Stages 6-7: eq. (3) at the new positions, then T and phase from the enthalpy.  Reads x, m,
    rho, T, k, cp; writes enthalpy, T, phase, k, cp (and v of what froze), info.wall_heat."""
    if st.heat is not None:
        st.info.wall_heat = st.heat.advance(st.s, st.lists.nl, st.par, st.dt)


# the step, stage by stage, in the order of the paper's method (module docstring)
PIPELINE = (
    ("index sets", index_sets),
    ("free surface", free_surface),
    ("pressure predictor", pressure_predictor),
    ("surface tension", surface_tension),
    ("inertial move", inertial_move),
    ("viscous term", viscous_term),
    ("position correction", position_correction),
    ("velocity update", velocity_update),
    ("wall guard", wall_guard),
    ("shifting", particle_shifting),
    ("heat and phase change", heat_and_phase),
)


def advance(s: ParticleState, nl, par: Params, dt: float, ws: Workspace, guard=None, tension=None,
            heat=None, timer=None) -> StepInfo:
    """Advance the state by one step of length dt (in place): the stages of :data:`PIPELINE`.

    ``tension``: a :class:`physics.surface_tension.SurfaceTension`, or None for no surface tension.
    ``heat``: a :class:`physics.heat.HeatTransfer`, or None for no heat transfer.
    ``guard(state)``: optional non-penetration guard applied after the velocity update (walls
    push back particles that entered them, and take their velocity into the wall); returns how
    many it moved.
    ``timer``: a dict that receives each stage's wall time [s], added to what it holds."""
    restart = pressure_correction.restart_depth(par.warm_start_region) if par.solver.warm_start else None
    st = Step(s, par, ws, Lists(nl, par.kernel.h, par.kernel.box), dt, tension, heat, guard, restart)
    if restart is not None and not st.detection:
        raise ValueError("the warm-start region needs the free-surface detection (surface tension or shifting)")
    if timer is None:
        for _, stage in PIPELINE:
            stage(st)
    else:
        for name, stage in PIPELINE:
            t0 = time.perf_counter()
            stage(st)
            timer[name] = timer.get(name, 0.0) + time.perf_counter() - t0
    return st.info
