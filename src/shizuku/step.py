"""The time step — the only place that orders the physics (SPEC §1, the paper's §2).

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

The neighbour lists hold the pairs within 2h + skin; steps 0-1 run over them cut to 2h at the
step's start positions (where surface tension or the predictor runs), steps 2-3 over them cut to
(2 + TRIM_MARGIN) h after the inertial move (neighbors.trim_lists,
pressure_correction.correction_loop), and step 5 over the lists of the correction's last sweep
(unless the wall guard moved a particle): the same pairs, fewer entries.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from .neighbors import NeighborList
from .physics import body_forces, pressure_correction, shifting, surface, viscosity, walls
from .state import LIQUID, ParticleState


@dataclass
class Params:
    """Constants of a run, derived once from the configuration."""

    h: float
    sigma: float            # kernel normalisation 1/(pi h^3 S)
    sigma_g: float          # gradient normalisation 1/(pi h^3 K)
    sigma_v: float          # viscous-operator normalisation 1/(pi h^3 L)
    rho0: float
    gravity: np.ndarray     # (3,) [m/s^2]
    box: np.ndarray         # (3,) period per axis, 0 = not periodic [m]
    method: str
    tol: float
    max_iter: int
    omega: float
    warm_start: bool
    d_uniform: float
    dx: float = 0.0            # initial particle spacing [m]
    shifting: str = "none"     # registry name, see physics.shifting.METHODS
    shift_coeff: float = 0.0   # A in dr = -A h^2 grad C
    shift_cap: float = 0.0     # largest shift per step [m]
    w_dx: float = 1.0          # W(dx) [1/m^3], reference of the anti-clumping term
    mcg: float = 0.0           # share of the MCG form in the viscous term (viscosity.mcg_weight; 0 = Morris')
    xi: float = 5.0            # Monaghan-Cleary-Gingold coefficient on the lattice (kernels.mcg_moment)
    acceleration: str = "none"  # registry name, see physics.pressure_correction.ACCELERATIONS
    spectral_radius: float = 0.0  # of the relaxed Jacobi iteration, sets the Chebyshev weights
    warm_start_region: str = "all"  # registry name, see physics.pressure_correction.WARM_START_REGIONS


@dataclass
class StepInfo:
    sweeps: int
    density_error: float
    converged: bool


class Workspace:
    """Work arrays reused from step to step (reallocated only when N changes)."""

    def __init__(self, n: int):
        self.n = n
        self.x_pred = np.zeros((n, 3))
        self.vec = np.zeros((n, 3))
        self.vg = np.zeros((n, 3))
        self.dp = np.zeros(n)
        self.dp_prev = np.zeros(n)                # the previous sweep's increments (Chebyshev acceleration)
        self.diag = np.zeros(n)                   # the Jacobi diagonal D of the step (pressure_correction)
        self.coef = np.zeros(n)                   # dp / rho^2 per particle (pressure_correction.shift)
        self.err = np.zeros(n)
        self.q = np.zeros(n)                      # m / rho per particle (viscosity.apply_viscosity)
        self.liquid_w = np.zeros(n)               # 1.0 liquid, 0.0 wall or solid (walls.liquid_weight), each step
        self.beside_walls = np.zeros(n, np.bool_)  # liquid with a wall or solid neighbour (walls.liquid_beside_walls)
        self.lam = np.ones(n)                     # smallest eigenvalue of the renormalisation matrix
        self.normal = np.zeros((n, 3))            # outward unit normal (surface particles)
        self.grad_c = np.zeros((n, 3))            # grad C = sum_b V_b grad W_ab at the step's start (surface.detect)
        self.surface = np.zeros(n, np.int8)       # 1 = free-surface particle
        self.band = np.zeros(n, np.int8)          # kernel supports to the free surface (surface.surface_band)
        self.p_floor = np.zeros(n)                # lower bound of P [Pa] (0, or gamma kappa < 0 under a concave surface)
        self.liquid = np.zeros(0, np.int64)           # indices of the liquid particles (set each step)
        self.near_walls = np.zeros(0, np.int64)       # indices of the walls with liquid nearby (each step)
        self.omega = np.inf                       # relaxation the next correction starts from (capped by Params.omega)

    @classmethod
    def ensure(cls, ws: "Workspace | None", n: int) -> "Workspace":
        return ws if ws is not None and ws.n == n else cls(n)

    STEP_ATTRIBUTES = ("liquid", "near_walls", "omega")   # set by each step, not per-particle arrays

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


@njit(parallel=True, fastmath=True, cache=True)
def _velocity_update(v, x, x_pred, phase, dt):
    for a in prange(x.shape[0]):
        if phase[a] == LIQUID:
            for k in range(3):
                v[a, k] += (x[a, k] - x_pred[a, k]) / dt


def advance(s: ParticleState, nl, par: Params, dt: float, ws: Workspace, guard=None, tension=None,
            heat=None) -> StepInfo:
    """Advance the state by one step of length dt (in place).

    ``tension``: a :class:`physics.surface_tension.SurfaceTension`, or None for no surface tension.
    ``heat``: a :class:`physics.heat.HeatTransfer`, or None for no heat transfer.

    ``guard(state)``: optional non-penetration guard applied to the corrected positions before the
    velocity update (walls push back particles that entered them); returns how many it moved."""
    start, nbr = nl.start, nl.nbr
    # the liquid particles and the walls next to them: the pair loops run over these index lists
    ws.liquid = np.flatnonzero(s.phase == LIQUID)
    ws.near_walls = walls.near_walls(s.phase, start, nbr)
    walls.liquid_weight(s.phase, ws.liquid_w)
    walls.liquid_beside_walls(s.phase, start, nbr, ws.near_walls, ws.beside_walls, nl.wall_rows)
    # the lists carry the skin (at 2.3 h, a third of their entries lie beyond the support): the
    # passes at the step's start positions run over them cut to the support (neighbors.trim_lists),
    # where enough of them run to repay the cut: surface tension (with its curvature and net-force
    # passes) or the pressure predictor on top of the detection (the dam break, detection and band
    # only: 0.65 ms saved against 1.2 ms for the cut, measured with benchmarks/profile_step.py)
    # (a hair over 2h, so that a pair on the support's edge is never lost to rounding)
    near = nl.cut(s.x, 2.0 * (1.0 + 1e-9) * par.h, par.box) if (tension is not None or par.warm_start) else nl
    # 0. free-surface particles, normals and the band below them (needed by surface tension and
    #    shifting only; ws.band is computed BAND_HOPS supports deep, as shifting reads it); the
    #    detection's pair pass also forms the pressure predictor's sum (stage 1) where both run
    detection = tension is not None or par.shifting != "none"
    # (the warm start's "interior" region: the pressure near the surface restarts from zero, so
    # the predictor's sum waits for the band and runs as its own pass)
    restart = pressure_correction.restart_depth(par.warm_start_region) if par.warm_start else None
    fused = par.warm_start and detection and restart is None
    if fused:
        pressure_correction.predictor_coefficients(s.x, s.phase, ws.liquid_w, near.start, near.nbr, ws.liquid,
                                                   ws.near_walls, par.h, par.sigma, par.box, par.rho0, par.gravity,
                                                   s.rho, s.p, ws.dp, ws.err, ws.coef)
    if detection:
        surface.detect(s.x, s.m, s.rho, s.phase, near.start, near.nbr, par.h, par.sigma_g, par.box, par.rho0, ws.lam,
                       ws.normal, ws.surface, idx=ws.liquid, grad_c=ws.grad_c,
                       coef=ws.coef if fused else None, grad_p=ws.vec)
        surface.surface_band(s.x, s.phase, near.start, near.nbr, par.h, par.box, ws.surface, shifting.BAND_HOPS, ws.band)
    if restart is not None:
        if not detection:
            raise ValueError("the warm-start region needs the free-surface detection (surface tension or shifting)")
        pressure_correction.restart_near_surface(s.p, ws.liquid, ws.band, restart)
    # 1. external forces (and, incremental scheme, the previous step's pressure gradient), then the
    #    inertial move
    if par.warm_start:
        if fused:
            pressure_correction.add_pressure_velocity(s.v, ws.liquid, ws.vec, dt)
        else:
            pressure_correction.pressure_predictor(s.x, s.v, s.m, s.phase, ws.liquid_w, near.start, near.nbr,
                                                   ws.liquid, ws.near_walls, par.h, par.sigma, par.sigma_g, par.box,
                                                   par.rho0, par.gravity, s.rho, s.p, dt, ws.vec, ws.dp, ws.err,
                                                   ws.coef)
    if tension is not None:
        tension.accelerate(s, nl, ws, par, dt, near=near)   # also sets ws.p_floor
    body_forces.inertial_move(s.x, s.v, s.phase, par.gravity, dt)
    # 2. viscous term, at the moved positions r*, over the lists cut there with the correction's
    #    margin (it then starts from them: they still hold every pair within 2h after the small
    #    viscous move)
    moved = nl.cut(s.x, (2.0 + pressure_correction.TRIM_MARGIN) * par.h, par.box)
    viscosity.wall_ghost_velocity(s.x, s.v, ws.liquid_w, moved.start, moved.nbr, ws.liquid, ws.near_walls, par.h,
                                  par.sigma, par.box, ws.vg)
    viscosity.apply_viscosity(s.x, s.v, s.m, s.rho, s.mu, moved.start, moved.nbr, ws.liquid, par.h, par.sigma_v,
                              par.box, dt, ws.vec, ws.vg, ws.q, par.mcg, par.xi)
    drift = dt * dt * pressure_correction.max_norm(ws.vec, ws.liquid)   # the viscous move (ws.vec: a_visc)
    # 3. position correction until the density is uniform; P accumulates in s.p
    ws.x_pred[:] = s.x
    last = {}
    sweeps, err, ok, omega = pressure_correction.correct_positions(
        par.method, cut=moved, drift=drift, acceleration=par.acceleration, spectral_radius=par.spectral_radius,
        prev=ws.dp_prev, lists_out=last, beside_walls=ws.beside_walls, x=s.x, m=s.m, phase=s.phase,
        liquid_w=ws.liquid_w, start=start, nbr=nbr, idx=ws.liquid, widx=ws.near_walls, h=par.h,
        sigma=par.sigma, sigma_g=par.sigma_g, box=par.box, rho0=par.rho0, g=par.gravity, rho=s.rho, p=s.p, dt=dt,
        omega=min(par.omega, ws.omega), d_uniform=par.d_uniform,
        tol=par.tol, max_iter=par.max_iter, warm_start=par.warm_start, dp=ws.dp, err=ws.err, work=ws.vec, p_floor=ws.p_floor,
        coef=ws.coef, diag=ws.diag)
    ws.omega = omega * pressure_correction.OMEGA_RECOVER   # a lowered relaxation regrows step by step
    pushed = guard(s) if guard is not None else 0
    # 4. velocity from the corrected positions
    _velocity_update(s.v, s.x, ws.x_pred, s.phase, dt)
    # 5. shifting keeps the distribution uniform, at the corrected positions: over the lists the
    #    correction's last sweep ran over, which hold every pair within 2h there unless the guard
    #    moved a particle (the same pairs as the whole lists, 73 % of the entries on the collided drop)
    if par.shifting != "none":
        fresh = pushed == 0 and 2.0 * last["drift"] < pressure_correction.TRIM_MARGIN * par.h
        lists = NeighborList(last["start"], last["nbr"], moved.radius, nl.x_built) if fresh else nl
        shifting.apply(par.shifting, s, lists, par, ws, dt)
        if guard is not None:
            guard(s)
    # 6.-7. heat conduction, then temperatures and phases from the enthalpy
    if heat is not None:
        heat.advance(s, nl, par, dt)
    return StepInfo(int(sweeps), float(err), bool(ok))
