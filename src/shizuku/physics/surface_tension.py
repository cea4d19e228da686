"""Surface tension from the Laplace pressure (the paper's eq. 4; SPEC §1).

    dp = gamma (1/R1 + 1/R2) = gamma kappa ,   kappa = kappa1 + kappa2 (curvature.py)

acts on the liquid at its free surface as an external force along the inward normal.  We spread
it over the surface layer as a volume force in the continuum-surface-force way (Brackbill, Kothe
& Zemach 1992, J. Comput. Phys. 100, 335, eq. 13):

    f_a = gamma kappa_a grad C_a / s0 ,    grad C_a = sum_b V_b grad_a W_ab ,

grad C pointing into the liquid and integrating, across the surface layer, to s0 per unit area;
s0 is that integral over a flat face of the cubic lattice (:func:`flat_surface_integral`), so
that the force per unit area is exactly gamma kappa there and the position correction builds a
pressure jump of gamma kappa across the surface: 2 gamma / R inside a resting drop.  (Across a
curved surface the continuum integral is larger on the convex side, by 5 % for R = 10 dx;
dividing that out moved the l = 2 period from +1.2 % to +8.1 % of Rayleigh's, so it is not done.)  kappa_a at a
particle below the surface is the kernel-weighted mean of the curvature of the surface particles
around it.  The surface curvature itself is smoothed once over the surface particles within 2h
(the quadric fit on a raw lattice is noisy, SPEC §1).

That smooth curvature is blind to a single particle standing out of the surface, so under a
concave surface (kappa < 0, pulling outwards) such a particle would be pulled out further and
fly off as spray.  Each surface particle therefore also carries the curvature of its own bump,
kappa_b = -4 c0 / dx^2, c0 the height of the fitted quadric above the particle: the discrete
Laplacian of a surface displaced by -c0 at one node of a grid of spacing dx (5-point stencil),
so a particle sticking out by delta is pushed back with gamma 4 delta / dx^2.

Wetting (wetting.py): wall and solid particles are counted as liquid in C and in the surface
detection, so a liquid touching a wall has no free surface there ('perfect', the paper's
choice); 'contact-angle' adds Young's unbalanced force at the contact line, and beside a wall
takes the liquid's own grad C, along the wall (wetting.fluid_interface_gradient).
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import NamedTuple

import numpy as np
from numba import njit, prange

from ..kernels import dw_dr_shape, lattice_moments, shepard_sums, sigma3d
from ..neighbors import ClusterRoots, build_lists, sort_order
from ..records import Pairs, fields
from ..state import LIQUID
from ..registry import Registry
from . import curvature, laplace_pressure, wetting
from .pressure_correction import SCHEMES


@lru_cache(maxsize=16)
def flat_surface_integral(h_over_dx: float) -> float:
    """s0 = sum over the layers below a flat face of the lattice of dx |grad C| (dimensionless),
    with the lattice-normalised gradient (kernels.lattice_moments)."""
    K = lattice_moments(h_over_dx)[1]
    hh = h_over_dx
    n = int(math.ceil(2 * hh)) + 1
    g = np.arange(-n, n + 1, dtype=float)
    X, Y = np.meshgrid(g, g, indexing="ij")
    total = 0.0
    for k in range(n + 1):           # particle at depth (k + 1/2), the face at z = 0
        za = -(k + 0.5)
        gz = 0.0
        for j in range(n + 2 * n + 2):
            zb = -(j + 0.5)
            dz = za - zb
            r = np.sqrt(X ** 2 + Y ** 2 + dz ** 2)
            q = r / hh
            dw = dw_dr_shape(q, hh)
            f = np.where(r > 0, dw / np.where(r > 0, r, 1.0), 0.0) * sigma3d(hh) / K
            gz += float(np.sum(f * dz))
        total += abs(gz)
    return total


def subset_lists(x: np.ndarray, idx: np.ndarray, radius: float, lo, hi, periodic, box, cap_hint: int = 0):
    """Neighbour lists among the particles ``idx`` within ``radius``: returns (idx in the lists'
    order, NeighborList in subset numbering, their positions x[idx] in that order, contiguous);
    ``cap_hint`` as in ``neighbors.build_lists``."""
    xs = x[idx]
    order, grid, cs = sort_order(xs, radius, lo, hi, periodic)
    idx = idx[order]
    xs = np.ascontiguousarray(xs[order])
    nl = build_lists(xs, np.ones(idx.shape[0], np.bool_), grid, cs, radius, periodic, box, cap_hint)
    return idx, nl, xs


@njit(parallel=True, fastmath=True, cache=True)
def smooth_on_surface(xs, start, nbr, h, sigma, box, kappa_raw, okf, kappa):
    """kappa_i = sum_j kappa_raw_j W_ij / sum_j W_ij over surface neighbours within 2h with a valid
    fit (``okf`` = 1.0, else 0.0: a weight, not a branch), all in the subset's numbering
    (subset_lists: ``xs`` its positions, contiguous, not read through an index into all
    particles).  (The fit radius exceeds 2h; W is 0 beyond it by itself, kernels.w, so the
    distance is not tested.)"""
    kern = (h, sigma, box)
    for i in prange(xs.shape[0]):
        wsum, ksum = shepard_sums(xs, start, nbr, kern, i, okf, kappa_raw)
        kappa[i] = ksum / wsum if wsum > 0.0 else 0.0


class Curvature(NamedTuple):
    """The surface's curvature as the CSF force reads it (:func:`csf_acceleration`)."""

    kappa: np.ndarray       # (N,) smoothed total curvature of the surface particles, 0 elsewhere [1/m]
    is_surf: np.ndarray     # (N,) bool: liquid free-surface particle
    kappa_bump: np.ndarray  # (N,) the particle's own bump curvature -4 c0 / dx^2 (surface particles) [1/m]
    grad_c: np.ndarray      # (N, 3) grad C = sum_b V_b grad_a W_ab (surface.SurfaceFields) [1/m]


@njit(parallel=True, fastmath=True, cache=True)
def csf_acceleration(F, P, idx, K, cv, gamma, s0, kappa_band, acc):
    """acc_a = gamma kappa_a grad C_a / (s0 rho_a) for the liquid particles ``idx`` within 2h of a
    surface particle (surface.surface_band <= 1: elsewhere kappa_a has no term and acc_a = 0);
    kappa_a from the surface particles within 2h (``cv``: :class:`Curvature`; cv.kappa valid
    where cv.is_surf, 0 elsewhere) plus the particle's own bump curvature.
    ``cv.grad_c``: grad C_a = sum_b V_b grad_a W_ab with walls and solids counted (perfect wetting),
    as the free-surface detection formed it at these positions (surface.renormalisation).  The
    surface particles' weights are summed as W_ab * [b is a surface particle], a float mask, not
    behind a test of is_surf[b] in the loop (which kept it from vectorising), and the distance
    is not tested (W is 0 beyond the support, kernels.w)."""
    x, _, _, rho, _, _, _ = F   # (read only: records.py)
    start, nbr = P
    h, sigma, _, _, box = K
    kappa_p, is_surf, kappa_own, grad_c = cv
    n = x.shape[0]
    surf_w = np.empty(n)
    for a in prange(n):
        acc[a, 0] = 0.0
        acc[a, 1] = 0.0
        acc[a, 2] = 0.0
        kappa_band[a] = 0.0
        surf_w[a] = 1.0 if is_surf[a] else 0.0
    kern = (h, sigma, box)
    for i in prange(idx.shape[0]):
        a = idx[i]
        wsum, ksum = shepard_sums(x, start, nbr, kern, a, surf_w, kappa_p)
        if wsum == 0.0:
            continue
        kap = ksum / wsum + kappa_own[a]
        kappa_band[a] = kap
        c = gamma * kap / (s0 * rho[a])
        # grad C points into the liquid; the force on a convex surface (kappa > 0) points in
        acc[a, 0] = c * grad_c[a, 0]
        acc[a, 1] = c * grad_c[a, 1]
        acc[a, 2] = c * grad_c[a, 2]


@njit(parallel=True, fastmath=True, cache=True)
def tension_floor(phase, band, kappa_band, gamma, p_floor):
    """p_floor_a = gamma min(0, kappa_a) below the surface (band >= 1), 0 on it and elsewhere: the
    pressure correction may let P fall to the local Laplace pressure of a concave surface."""
    for a in prange(phase.shape[0]):
        k = kappa_band[a]
        p_floor[a] = gamma * k if (phase[a] == LIQUID and band[a] >= 1 and k < 0.0) else 0.0


@njit(parallel=True, fastmath=True, cache=True)
def add_acceleration(v, phase, acc, dt):
    for a in prange(v.shape[0]):
        if phase[a] == LIQUID:
            v[a, 0] += dt * acc[a, 0]
            v[a, 1] += dt * acc[a, 1]
            v[a, 2] += dt * acc[a, 2]


@njit(cache=True)
def remove_net_force(acc, m, phase, start, nbr, root, idx, walls_near=True):
    """Per free liquid body (the liquid particles ``idx`` sharing a cluster ``root``, an index into
    the particles, none of which has a wall or solid neighbour), subtract the body's mass-weighted
    mean acceleration from all its particles.

    The capillary force on a closed surface sums to zero (the surface integral of gamma kappa n
    over it vanishes), so a free drop must not accelerate as a whole; the discrete CSF force of
    eq. (4) does not sum to zero exactly and would make a drop drift.  A body touching a wall is left alone (the wall takes the
    reaction of the contact line).  ``walls_near`` = False: no wall or solid particle has liquid
    in its list (walls.near_walls is empty), so no body touches one and the lists need not be
    searched for one."""
    n = acc.shape[0]
    f = np.empty((n, 3))             # per body, at its root's row (only those rows are touched)
    mass = np.empty(n)
    touches = np.empty(n, np.bool_)
    for i in range(idx.shape[0]):
        lab = root[idx[i]]
        mass[lab] = 0.0
        touches[lab] = False
        for k in range(3):
            f[lab, k] = 0.0
    for i in range(idx.shape[0]):
        a = idx[i]
        lab = root[a]
        mass[lab] += m[a]
        for k in range(3):
            f[lab, k] += m[a] * acc[a, k]
        if walls_near:
            for j in range(start[a], start[a + 1]):
                if phase[nbr[j]] != LIQUID:
                    touches[lab] = True
                    break
    for i in range(idx.shape[0]):
        a = idx[i]
        lab = root[a]
        if not touches[lab]:
            for k in range(3):
                acc[a, k] -= f[lab, k] / mass[lab]


# how the Laplace pressure gamma kappa acts: spread as a volume force over the surface layer, or
# imposed as the pressure of the surface particles (laplace_pressure.py)
MODELS = Registry("surface-tension model", {"Brackbill1992": "csf", "laplace-pressure": "lift"},
                  aliases={"csf": "Brackbill1992"})


class SurfaceTension:
    """Per-run settings and work arrays of the surface-tension force (no global state)."""

    def __init__(self, cfg, lo, hi, box):
        """From the case (config.Config: surface_tension, numerics, domain) and the run's domain
        bounds ``lo``, ``hi`` [m] and periodic ``box``."""
        st, num = cfg.surface_tension, cfg.numerics
        self.gamma = st.coefficient
        self.wetting = wetting.make(st.wetting, st.contact_angle_deg, num.dx)
        self.tension = st.tension
        # laplace-pressure: with the projection gamma kappa is the surface's Dirichlet value
        # (:meth:`surface_pressure`), with the position correction a lifting P = P_dyn + Pi
        projected = SCHEMES.name(cfg.solver.scheme) == "Asai2012"
        self.dirichlet = MODELS[st.model] == "lift" and projected
        self.lifted = MODELS[st.model] == "lift" and not projected
        self.dx = num.dx
        self.r_fit = st.fit_radius * num.dx
        self.s0 = flat_surface_integral(num.h_over_dx)
        self.lo, self.hi = np.asarray(lo, float), np.asarray(hi, float)
        self.periodic = tuple(bool(p) for p in cfg.domain.periodic)
        self.box = box
        self.kappa = None          # (N,) smoothed total curvature on surface particles, 0 elsewhere
        self.kappa1 = None
        self.kappa2 = None
        self.kappa_band = None
        self.kappa_bump = None     # (N,) -4 c0 / dx^2 on surface particles (particle-scale roughness)
        self.normal_fit = None     # (N, 3) normal of the fitted quadric on surface particles (wetting only)
        self.fit_ok = None         # (N,) the fit was well posed (wetting only)
        self._fit_cap = 0          # longest fit-neighbour list of the last step (buffer hint)
        self._clusters = ClusterRoots()   # the liquid bodies, for the net-force removal

    def curvatures(self, s, ws, par):
        """Fit and smooth the curvature of the current surface (ws.surface, ws.normal)."""
        n = s.n
        idx = np.flatnonzero((ws.surface != 0) & (s.phase == LIQUID))
        self.kappa = np.zeros(n)
        self.kappa1 = np.zeros(n)
        self.kappa2 = np.zeros(n)
        self.kappa_bump = np.zeros(n)
        if self.wetting is not None:   # the only reader of the fitted normals
            self.normal_fit = np.zeros((n, 3))
            self.fit_ok = np.zeros(n, np.bool_)
        if idx.size == 0:
            return
        idx, sl, xs = subset_lists(s.x, idx, self.r_fit, self.lo, self.hi, self.periodic, self.box, self._fit_cap)
        self._fit_cap = sl.max_count
        fit = curvature.Fit(np.zeros(idx.size), np.zeros(idx.size), np.zeros(idx.size), np.zeros((idx.size, 3)),
                            np.zeros(idx.size, np.bool_))
        curvature.fit_curvatures(xs, np.ascontiguousarray(ws.normal[idx]), Pairs(sl.start, sl.nbr), self.r_fit,
                                 self.box, 0.5 * self.dx, fit)
        k1, k2, c0, nfit, ok = fit
        if self.wetting is not None:
            self.normal_fit[idx] = nfit
            self.fit_ok[idx] = ok
        self.kappa_bump[idx] = np.where(ok, -4.0 * c0 / self.dx ** 2, 0.0)
        ksm = np.zeros(idx.size)
        smooth_on_surface(xs, sl.start, sl.nbr, par.h, par.kernel.sigma, self.box, k1 + k2, ok.astype(np.float64), ksm)
        self.kappa[idx] = ksm
        self.kappa1[idx] = np.where(ok, k1, 0.0)
        self.kappa2[idx] = np.where(ok, k2, 0.0)

    def accelerate(self, s, nl, ws, par, dt, near=None):
        """v += dt f / rho on the liquid (step 1 of the pipeline); sets the pressure floor ws.p_floor.
        ``near``: the lists ``nl`` cut to the support at the current positions (NeighborList.cut),
        for the pair loops (the same pairs); a body touches a wall where a wall is in ``nl``.  Reads
        ws.grad_c and ws.band, which the free-surface detection of the same step formed at these
        positions over ``near`` (step.advance, stage 0)."""
        near = nl if near is None else near
        self.curvatures(s, ws, par)
        is_surf = (ws.surface != 0) & (s.phase == LIQUID)
        if self.lifted:
            self._laplace_pressure(s, ws, par, near, is_surf)
        elif self.dirichlet:   # gamma kappa (the particle's own bump included) is the void's pressure
            self.is_surf = is_surf
            self.p_surf = np.where(is_surf, self.gamma * (self.kappa + self.kappa_bump), 0.0)
            ws.a_tension[:] = 0.0
        else:
            self._csf(s, ws, par, near, is_surf)
        if not any(self.periodic):   # (a body closed through a periodic face is left alone)
            root = self._clusters.roots(s.x, near.start, near.nbr, s.phase == LIQUID, 2.0 * par.h, par.box, s.id)
            remove_net_force(ws.a_tension, s.m, s.phase, nl.start, nl.nbr, root, ws.liquid, ws.near_walls.shape[0] > 0)
        if self.wetting is not None:
            self.wetting.add(s, near, par, is_surf, self.normal_fit, self.fit_ok, ws.lam, self.gamma, ws.a_tension)
        add_acceleration(s.v, s.phase, ws.a_tension, dt)

    def _csf(self, s, ws, par, near, is_surf):
        """The Brackbill1992 model: ws.a_tension = the CSF force on the band within 2h of the
        surface (:func:`csf_acceleration`), and the pressure floor under concave parts."""
        if self.kappa_band is None or self.kappa_band.shape[0] != s.n:
            self.kappa_band = np.zeros(s.n)
        # (the band below the surface: the liquid within 2h of a surface particle)
        shell = ws.liquid[ws.band[ws.liquid] <= 1]
        # contact-angle wetting: the liquid's own gradient beside walls (wetting.fluid_interface_gradient),
        # over the band's particles with a wall or solid in their lists (ws.beside_walls)
        grad_c = (self.wetting.surface_gradient(s, near, shell[ws.beside_walls[shell]], par, ws.grad_c)
                  if self.wetting is not None else ws.grad_c)
        cv = Curvature(self.kappa, is_surf, self.kappa_bump, grad_c)
        csf_acceleration(fields(s), near, shell, par.kernel, cv, self.gamma, self.s0, self.kappa_band, ws.a_tension)
        if self.tension:
            tension_floor(s.phase, ws.band, self.kappa_band, self.gamma, ws.p_floor)

    def _laplace_pressure(self, s, ws, par, near, is_surf):
        """The laplace-pressure model: Pi = gamma kappa on the surface particles (the smoothed
        curvature), extended inwards; ws.a_tension = -grad Pi / rho; the floor of P_dyn.  Pi is
        kept in ``self.pi`` until :meth:`join` adds it to the corrected pressure.  The particle's
        own bump curvature acts on it alone, as in the CSF form (gamma kappa_bump grad C / (s0 rho)):
        without it nothing holds a particle that stands out of the surface; inside Pi its spike
        would push the particle's neighbours off as well."""
        self.pi = np.where(is_surf, self.gamma * self.kappa, 0.0)
        reached = is_surf.astype(np.float64)
        laplace_pressure.extend_inwards(s.x, s.phase, near, par.kernel, self.pi, reached)
        vol = np.empty(s.n)
        laplace_pressure.liquid_volumes(s.m, s.rho, s.phase, vol)
        laplace_pressure.laplace_acceleration(fields(s), near, ws.liquid, par.kernel, vol, self.pi, ws.a_tension)
        laplace_pressure.add_bump_force(s.rho, is_surf, self.kappa_bump, ws.grad_c, self.gamma / self.s0, ws.a_tension)
        laplace_pressure.dynamic_floor(s.phase, ws.band, self.pi, self.tension, ws.p_floor)

    def void_pressure(self, s, near, par) -> np.ndarray:
        """The pressure beyond the free surface for the projection [Pa], per liquid particle: gamma
        kappa of the surface particles with the laplace-pressure model (this step's
        :meth:`accelerate`), extended inwards (laplace_pressure.extend_inwards); 0 with the CSF
        force."""
        if not self.dirichlet:
            return np.zeros(s.n)
        pi = self.p_surf.copy()
        reached = self.is_surf.astype(np.float64)
        laplace_pressure.extend_inwards(s.x, s.phase, near, par.kernel, pi, reached, max_hops=2)
        return pi

    def split(self, s) -> None:
        """Start of a step: the state's P becomes the dynamic pressure P - Pi (laplace-pressure
        model only; the correction and the warm start work on it)."""
        if self.lifted:
            laplace_pressure.split(s)

    def join(self, s) -> None:
        """After the correction: P = P_dyn + Pi of this step (laplace-pressure model only)."""
        if self.lifted:
            laplace_pressure.join(s, self.pi)
