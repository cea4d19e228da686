"""Viscous term of eq. (2) (Morris, Fox & Zhu 1997, J. Comput. Phys. 136, eq. 8):

    dv_a/dt = sum_b m_b (mu_a + mu_b) v_ab (r_ab . grad_a W_ab) / (rho_a rho_b (|r_ab|^2 + eta^2)),

eta^2 = 0.01 h^2 keeps it finite.  Wall particles are at rest and carry the liquid's viscosity,
which gives no-slip.  Applied right after the inertial move, at r* (paper §2)."""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from ..kernels import dw_over_r, pair_vector
from ..state import LIQUID


@njit(inline="always", fastmath=True, cache=True)
def viscous_pair(m_b, mu_a, mu_b, rho_a, rho_b, r2, f, h):
    """Scalar c such that the pair's acceleration on a is c * v_ab  [1/s];  f = (dW/dr)/r."""
    return m_b * (mu_a + mu_b) * f * r2 / (rho_a * rho_b * (r2 + 0.01 * h * h))


@njit(parallel=True, fastmath=True, cache=True)
def apply_viscosity(x, v, m, rho, mu, phase, start, nbr, h, sigma, box, dt, acc):
    """v += dt a_visc and r += dt^2 a_visc (the move then equals r + dt v) for liquid particles.

    Accelerations are computed from the velocities before any update (Jacobi) into the work
    array ``acc`` (N, 3), then applied."""
    n = x.shape[0]
    r2max = 4.0 * h * h
    for a in prange(n):
        if phase[a] != LIQUID:
            continue
        ax = 0.0
        ay = 0.0
        az = 0.0
        for k in range(start[a], start[a + 1]):
            b = nbr[k]
            dx, dy, dz = pair_vector(x, x, a, b, box)
            r2 = dx * dx + dy * dy + dz * dz
            if r2 >= r2max:
                continue
            c = viscous_pair(m[b], mu[a], mu[b], rho[a], rho[b], r2, dw_over_r(np.sqrt(r2), h, sigma), h)
            ax += c * (v[a, 0] - v[b, 0])
            ay += c * (v[a, 1] - v[b, 1])
            az += c * (v[a, 2] - v[b, 2])
        acc[a, 0] = ax
        acc[a, 1] = ay
        acc[a, 2] = az
    for a in prange(n):
        if phase[a] != LIQUID:
            continue
        for k in range(3):
            v[a, k] += dt * acc[a, k]
            x[a, k] += dt * dt * acc[a, k]

