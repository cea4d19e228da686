"""Viscous term of eq. (2).  Two registered operators (case key ``numerics.viscous_operator``):

``morris`` — the paper's eq. (2), 2nd term (Morris, Fox & Zhu 1997, J. Comput. Phys. 136, eq. 8):

    dv_a/dt = sum_b m_b (mu_a + mu_b) v_ab (r_ab . grad_a W_ab) / (rho_a rho_b (|r_ab|^2 + eta^2)),

a discrete mu lap(v) whose energy dissipation is mu int |grad v|^2 dV;

``monaghan`` — the Monaghan-Cleary-Gingold form (Monaghan & Gingold 1983, J. Comput. Phys. 52,
374; Cleary 1998, Appl. Math. Model. 22, 981; Monaghan 2005, Rep. Prog. Phys. 68, 1703, §4.3):

    dv_a/dt = xi sum_b m_b (mu_a + mu_b) (v_ab . r_ab) grad_a W_ab / (rho_a rho_b (|r_ab|^2 + eta^2)),

xi = d + 2 = 5 in 3D (here the lattice value :func:`kernels.mcg_moment`), the same mu lap(v)
inside an incompressible liquid, but acting along the line of centres: its dissipation is the
physical 2 mu int e:e dV (e the rate of strain), which differs from the Morris form's where the
flow is irrotational next to a free surface — the oscillation of a free drop (Lamb 1932, §355)
is damped twice as fast, as it should be.  Pairs moving apart sideways are not damped by it at
all, though; ``numerics.morris_fraction`` blends in that share of the Morris form (dissipation
(2 - fraction) mu e:e for such flows) to damp that particle-scale noise.

eta^2 = 0.01 h^2 keeps both finite.  Walls are at rest; for no-slip each wall particle carries the
ghost velocity v_w = -sum_f v_f W_wf / sum_f W_wf (Adami, Hu & Adams 2012, J. Comput. Phys. 231,
7057, eq. 23 with v_wall = 0), which puts the zero-velocity plane on the wall surface instead of
somewhere inside the wall layers.  Applied right after the inertial move, at r* (paper §2)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit, prange

from ..kernels import dw_over_r, separation
from ..registry import Registry
from .walls import extrapolate_from_liquid

# registry: operator -> its share of the Monaghan-Cleary-Gingold form, from the morris_fraction
OPERATORS = Registry("viscous operator", {"Morris1997": lambda morris_fraction: 0.0,
                                          "Cleary1998": lambda morris_fraction: 1.0 - morris_fraction},
                     aliases={"morris": "Morris1997", "monaghan": "Cleary1998"})


class Viscous(NamedTuple):
    """The viscous operator's constants (:func:`mcg_weight`, kernels.mcg_moment)."""

    mcg: float   # share of the Monaghan-Cleary-Gingold form (0: Morris' alone)
    xi: float    # its coefficient on the lattice (5 in the continuum)


def mcg_weight(operator: str, morris_fraction: float = 0.0) -> float:
    """Share of the Monaghan-Cleary-Gingold form in the viscous term of the registered
    ``operator``: 0 for 'morris', 1 - morris_fraction for 'monaghan'."""
    return OPERATORS[operator](morris_fraction)


@njit(inline="always", fastmath=True, cache=True)
def pair_factor(q_b, mu_a, mu_b, r2, f, h):
    """g = (m_b / rho_b) (mu_a + mu_b) f / (|r_ab|^2 + eta^2), eta^2 = 0.01 h^2, f = (dW/dr)/r
    [kg/(m^6 s)]: the factor the two forms share.  Per pair, the Morris form (module docstring)
    adds g |r_ab|^2 v_ab / rho_a and the Monaghan-Cleary-Gingold form xi g (v_ab . r_ab) r_ab / rho_a
    to dv_a/dt; ``q_b`` = m_b / rho_b is formed once per particle (:func:`particle_volumes`) and
    1 / rho_a once per row, so the pair loop neither gathers m and rho nor divides by them."""
    return q_b * (mu_a + mu_b) * f / (r2 + 0.01 * h * h)


@njit(parallel=True, fastmath=True, cache=True)
def particle_volumes(m, rho, q):
    """q_a = m_a / rho_a for every row (the neighbour's factor of :func:`pair_factor`)."""
    for a in prange(m.shape[0]):
        q[a] = m[a] / rho[a]


@njit(cache=True)
def wall_ghost_velocity(F, P, S, K, vg, wall_v):
    """vg_w = 2 wall_v - sum_f v_f W_wf / sum_f W_wf for the wall particles ``S.near_walls`` (those
    with liquid nearby; Adami et al. 2012, eq. 23, for a wall moving at ``wall_v``), and vg_f = v_f
    for the liquid particles ``S.liquid``, so that the viscous pair loop reads its neighbour's
    velocity from ``vg`` whatever its phase.  ``wall_v`` is 0 (walls at rest), or with the
    projection dt g: the walls taken to move with the step's gravity increment, as its pressure
    does (physics/projection.py), so that the no-slip acts on the velocity without it (a liquid at
    rest, v* = dt g after the inertial move, feels no drag from the floor)."""
    v = F.v
    widx = S.near_walls
    idx = S.liquid
    extrapolate_from_liquid(F.x, P, S, K, v, np.zeros(3), vg)
    for i in range(widx.shape[0]):
        for k in range(3):
            vg[widx[i], k] = 2.0 * wall_v[k] - vg[widx[i], k]
    for i in range(idx.shape[0]):
        for k in range(3):
            vg[idx[i], k] = v[idx[i], k]


@njit(parallel=True, fastmath=True, cache=True)
def apply_viscosity(F, P, idx, K, visc, dt, acc, vg, q):
    """v += dt a_visc and r += dt^2 a_visc (the move then equals r + dt v) for the liquid
    particles ``idx``; a_visc = mcg * (Monaghan-Cleary-Gingold form, coefficient xi) +
    (1 - mcg) * (Morris form), both the same mu lap v in the bulk (``visc``: :class:`Viscous`;
    pair terms: :func:`pair_factor`; the kernel normalised by ``K.sigma_v``).

    Accelerations are computed from the velocities before any update (Jacobi) into the work
    array ``acc`` (N, 3), then applied.  ``vg`` holds the walls' ghost velocities
    (:func:`wall_ghost_velocity`), its liquid rows their velocities: the pair loop reads the
    neighbour's from it without testing its phase.  ``q``: work array (N,), filled with m / rho,
    so that the pair loop neither gathers m and rho nor divides by them."""
    x = F.x   # (locals: records.py)
    v = F.v
    m = F.m
    mu = F.mu
    rho = F.rho
    start, nbr = P
    h, _, _, sigma_v, box = K
    mcg = visc.mcg
    xi = visc.xi
    particle_volumes(m, rho, q)
    for i in prange(idx.shape[0]):
        a = idx[i]
        mx = 0.0   # sum of g (v_ab . r_ab) r_ab  (Monaghan-Cleary-Gingold)
        my = 0.0
        mz = 0.0
        nx = 0.0   # sum of g |r_ab|^2 v_ab  (Morris)
        ny = 0.0
        nz = 0.0
        mu_a = mu[a]
        for k in range(start[a], start[a + 1]):
            b = nbr[k]
            dx, dy, dz, r2 = separation(x, x, a, b, box)   # (no test of it: the gradient is 0 beyond the support)
            ux = v[a, 0] - vg[b, 0]
            uy = v[a, 1] - vg[b, 1]
            uz = v[a, 2] - vg[b, 2]
            g = pair_factor(q[b], mu_a, mu[b], r2, dw_over_r(np.sqrt(r2), h, sigma_v), h)
            c = g * (ux * dx + uy * dy + uz * dz)
            mx += c * dx
            my += c * dy
            mz += c * dz
            g *= r2
            nx += g * ux
            ny += g * uy
            nz += g * uz
        cm = mcg * xi / rho[a]
        cn = (1.0 - mcg) / rho[a]
        acc[a, 0] = cm * mx + cn * nx
        acc[a, 1] = cm * my + cn * ny
        acc[a, 2] = cm * mz + cn * nz
    for i in prange(idx.shape[0]):
        a = idx[i]
        for k in range(3):
            v[a, k] += dt * acc[a, k]
            x[a, k] += dt * dt * acc[a, k]


@njit(parallel=True, fastmath=True, cache=True)
def kinetic_energy_change(v, m, acc, idx, dt):
    """The change of the kinetic energy made by the velocity change dt acc that ended at v, over
    the particles ``idx`` [J]: sum_a m_a (dt v_a . acc_a - dt^2 |acc_a|^2 / 2) (= sum of
    m_a (|v_a|^2 - |v_a - dt acc_a|^2) / 2); for the viscous term the work it does, <= 0 for a
    dissipative operator."""
    total = 0.0
    for i in prange(idx.shape[0]):
        a = idx[i]
        va = v[a, 0] * acc[a, 0] + v[a, 1] * acc[a, 1] + v[a, 2] * acc[a, 2]
        aa = acc[a, 0] * acc[a, 0] + acc[a, 1] * acc[a, 1] + acc[a, 2] * acc[a, 2]
        total += m[a] * (dt * va - 0.5 * dt * dt * aa)
    return total
