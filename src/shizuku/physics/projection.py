"""Pressure by projection: one pressure Poisson equation solved per step, an alternative to the
position correction of eqs. (1)-(2) (``solver.scheme = "projection"``).

The velocity after the explicit terms, v** at the moved positions r**, is projected by a pressure
P that solves

    div(grad P / rho) = (1 - alpha) div v** / dt + alpha e (rho0 - rho**) / (rho0 dt^2)      (1)

(Cummins & Rudman 1999, J. Comput. Phys. 152, 584, the divergence-free source; Asai, Aly, Sonoda
& Sakai 2012, J. Appl. Math. 2012, 139583, the relaxed density-invariance term), then

    r -= dt^2 grad P / rho ,   v = v** + (r - r**) / dt   (step.velocity_update).

e = 1 below the surface particles (the liquid just below the surface is held to rho0 too, so it
does not expand); on them the summation density is truncated and only a compression
(rho > rho0) counts, with the weight 1 instead of alpha.

The void beyond the free surface is at a given pressure P_void: 0, or with
``surface_tension.model = "laplace-pressure"`` the Laplace pressure gamma (kappa + kappa_bump) of
the surface particles (the paper's wording of eq. 4, surface_tension.py), extended two supports
inwards.  It enters both operators through the part of a particle's support that the liquid does
not fill:

* the Laplacian is Brookshaw's (1985; Cummins & Rudman 1999, eq. 23),
  div(grad P / rho)_a = (2 / rho0) sum_b V_b (P_a - P_b) F_ab, F_ab = (dW/dr / r) r^2/(r^2 + eta^2),
  normalised so that it is exact for z^2 on the lattice (kernels.lattice_moments, L); a row's
  missing share of the full lattice's diagonal couples it to P_void (:func:`_fill`);
* the gradient of a particle whose support reaches the void (band 0 and 1) is
  grad P_a = sum_b V_b (P_b - P_a) grad_a W_ab + beta (P_void,a - P_a) sum_void V grad W,
  the void's share being minus the liquid's sum (:func:`pressure_acceleration`), so a pressure
  equal to P_void everywhere exerts no force at any arrangement of the particles: a drop whose
  surface carries a uniform gamma kappa is balanced by construction.

The void's share is weighted by beta (:func:`void_weights` for the Laplacian, 2.04 on the
surface particles at h = 1.2 dx; :func:`gradient_void_weights` for the gradient, 2.09), which
puts P_void on the surface dx/2 beyond the outer particles' centres rather than where the void's
share sits on average (1.02 dx beyond them).  Deeper down, where the support holds no void
(band >= 2), the gradient is renormalised, grad P_a = B_a^-1 sum_b V_b (P_b - P_a) grad_a W_ab with
B_a = sum_b V_b (x_b - x_a) (x) grad_a W_ab (Bonet & Lok 1999, Comput. Methods Appl. Mech. Eng.
180, 97): exact for a linear pressure at any arrangement of the particles, so the hydrostatic
pressure balances gravity whatever the particles' positions next to a wall (without it a liquid
at rest in a walled tank sets off a circulation that grows e-fold every ~7 ms).  The pressure force divides by rho0, the density of
the Poisson equation (1), not by a surface particle's truncated summation density.

Walls and solids take part as filled support at rest.  In the pair with liquid particle a, a wall
particle b carries P_a + rho0 g . (x_b - x_a) (:func:`wall_pressure`: the liquid's pressure
continued hydrostatically, Adami, Hu & Adams 2012, eq. 27, per pair), in both the Laplacian (so
its pairs are terms of the right side, the Neumann condition dP/dn = rho0 g . n, and the matrix
stays symmetric) and the gradient; in the divergence it moves at dt g, so that the normal flux a
wall stops is counted once: gravity's part by the Neumann condition, the rest (v - dt g) by the
divergence.  For the same reason the density, the divergence and the Laplacian's wall pairs take
the wall dt^2 g from where it is, where the inertial move would have carried it: the liquid that
gravity has moved towards a floor is not compressed against it a second time.  In the summation
density wall particles count as liquid ones.

The divergence is the renormalised difference form (:func:`consistent_divergence`), exact for a
linear velocity field, truncated support included.  V times the Laplacian is a symmetric negative
definite matrix; conjugate gradients (scipy.sparse.linalg.cg from the previous step's P,
preconditioned by its diagonal or by an algebraic multigrid V-cycle, :class:`Preconditioner`)
solve (1): scipy is the well-kept sparse solver of the Python stack, and the
matrix is assembled in compiled code from the neighbour pairs.  Each free liquid body (no wall or
solid in its lists) loses the mass-weighted mean of the pressure acceleration: the pressure force
on a closed free surface, oint P n dA with P = gamma kappa, is zero.  Phase change (liquid that
freezes into a wall during the run) is not supported by this scheme yet (config.py says so).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit, prange

from ..kernels import dw_dr_shape, dw_over_r, lattice_neighbourhood, separation, w
from ..records import fields
from ..registry import Registry
from ..state import LIQUID
from .density import summation_density
from .laplace_pressure import MIN_CONDITION
from .surface import less_outer, solve_sym3, sym3_min_eigenvalue

# the conjugate gradients' preconditioner: the matrix's diagonal, or a smoothed-aggregation
# algebraic multigrid V-cycle (Vanek, Mandel & Brezina 1996, Computing 56, 179; pyamg), whose
# iteration count does not grow with the problem (:class:`Preconditioner`)
PRECONDITIONERS = Registry("projection preconditioner", {"Jacobi": "jacobi", "Vanek1996": "amg"},
                           aliases={"jacobi": "Jacobi", "smoothed-aggregation": "Vanek1996", "amg": "Vanek1996"})

# eta^2 / h^2 of the Laplacian's denominator (as the Morris viscous operator, kernels.lattice_moments)
ETA2 = 0.01


class ProjectionSettings(NamedTuple):
    """The projection's constants (config solver section)."""

    rho0: float       # reference density [kg/m^3]
    alpha: float      # weight of the density-invariance source in (1) [-]
    tol: float        # relative residual of the conjugate gradients [-]
    max_iter: int     # iteration cap of the conjugate gradients
    d_full: float     # diagonal of a full support per unit volume squared (:func:`full_row_sum`)
    beta: tuple       # the void's weight in the Laplacian on band 0 and band 1 (:func:`void_weights`)
    beta_grad: tuple  # the same in the gradient (:func:`gradient_void_weights`)
    g: np.ndarray     # (3,) gravity [m/s^2]: the walls' hydrostatic pressure condition (:func:`wall_pressure`)
    preconditioner: str = "Jacobi"   # registry name, PRECONDITIONERS


@njit(inline="always", fastmath=True, cache=True)
def consistent_divergence(B, L):
    """div v = tr(L B^-1) for the velocity-gradient sum L = sum_b V_b (v_b - v_a) (x) grad_a W_ab
    (row-major 9-tuple) and the renormalisation matrix B (symmetric 6-tuple, surface.less_outer):
    exact for a linear velocity field, truncated support included (Randles & Libersky 1996).
    Where B is near singular (too few neighbours) the trace-normalised tr(L) / (tr(B) / 3)."""
    b00, b01, b02, b11, b12, b22 = B
    tr3 = (b00 + b11 + b22) / 3.0
    if not sym3_min_eigenvalue(b00, b01, b02, b11, b12, b22) > MIN_CONDITION * tr3:
        return (L[0] + L[4] + L[8]) / tr3 if tr3 > 0.0 else 0.0
    # tr(B^-1 L): the k-th component of B^-1 times L's k-th column
    y0, _, _ = solve_sym3(b00, b01, b02, b11, b12, b22, L[0], L[3], L[6])
    _, y1, _ = solve_sym3(b00, b01, b02, b11, b12, b22, L[1], L[4], L[7])
    _, _, y2 = solve_sym3(b00, b01, b02, b11, b12, b22, L[2], L[5], L[8])
    return y0 + y1 + y2


@njit(inline="always", fastmath=True, cache=True)
def moved_wall(ex, ey, ez, shift):
    """(x_a - x_b', |x_a - x_b'|^2) for a wall particle b taken at x_b' = x_b + ``shift`` (dt^2 g:
    where the step's gravity increment would have carried it, :func:`sources`, :func:`_fill`),
    from the pair's x_a - x_b."""
    ex -= shift[0]
    ey -= shift[1]
    ez -= shift[2]
    return ex, ey, ez, ex * ex + ey * ey + ez * ez


@njit(parallel=True, fastmath=True, cache=True)
def sources(F, P, K, band, rho0, dt, alpha, src, rho_out, wall_v):
    """For each liquid particle: the summation density rho_a = sum_b m_b W_ab (itself included)
    and the source of (1), (1 - alpha) div v_a / dt + e_a / (rho0 dt^2): e_a = alpha (rho0 - rho_a)
    below the surface layer (band >= 1, where the support is full or nearly so), min(rho0 - rho_a,
    0) on the surface particles (their truncated support reads low, so only a compression is
    real, and it is corrected whole: the void coupling holds their rows near the void's
    pressure, so a smaller weight would let them crowd); the divergence
    :func:`consistent_divergence`; 0 for walls and solids.  A wall or solid neighbour moves at
    ``wall_v`` = dt g: the part of the liquid's normal velocity that gravity gave it this step is
    the Neumann condition's (:func:`wall_pressure`), and the divergence takes the rest, so that
    the wall's normal flux is counted once; in the density and the divergence it sits where that
    velocity would have taken it since the step's start (dt wall_v away), so the compression of
    the inertial move against it (dt^2 g) is not counted again."""
    x, v, m, _, _, _, phase = F   # (read only: records.py)
    start, nbr = P
    h, sigma, sigma_g, _, box = K
    shift = dt * wall_v
    for a in prange(x.shape[0]):
        src[a] = 0.0
        rho_out[a] = 0.0
        if phase[a] != LIQUID:
            continue
        rho = m[a] * w(0.0, h, sigma)
        B = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        l00 = l01 = l02 = l10 = l11 = l12 = l20 = l21 = l22 = 0.0
        for k in range(start[a], start[a + 1]):
            b = nbr[k]
            ex, ey, ez, r2 = separation(x, x, a, b, box)
            if phase[b] != LIQUID:   # the wall where it would be had it moved at wall_v this step
                ex, ey, ez, r2 = moved_wall(ex, ey, ez, shift)
            r = np.sqrt(r2)
            rho += m[b] * w(r, h, sigma)
            g = m[b] / rho0 * dw_over_r(r, h, sigma_g)   # V_b grad_a W_ab = g (x_a - x_b)
            if phase[b] == LIQUID:
                du = v[b, 0] - v[a, 0]
                dv = v[b, 1] - v[a, 1]
                dw = v[b, 2] - v[a, 2]
            else:
                du = wall_v[0] - v[a, 0]
                dv = wall_v[1] - v[a, 1]
                dw = wall_v[2] - v[a, 2]
            l00 += du * g * ex
            l01 += du * g * ey
            l02 += du * g * ez
            l10 += dv * g * ex
            l11 += dv * g * ey
            l12 += dv * g * ez
            l20 += dw * g * ex
            l21 += dw * g * ey
            l22 += dw * g * ez
            B = less_outer(B, g, ex, ey, ez)
        div = consistent_divergence(B, (l00, l01, l02, l10, l11, l12, l20, l21, l22))
        rho_out[a] = rho
        err = alpha * (rho0 - rho)
        if band[a] == 0:      # truncated support: only a compression is real, and it is taken whole
            err = min(rho0 - rho, 0.0)
        src[a] = (1.0 - alpha) * div / dt + err / (rho0 * dt * dt)


@njit(inline="always", fastmath=True, cache=True)
def wall_pressure(pa, rho0, g, ex, ey, ez):
    """The pressure a wall (or solid) particle b carries in the pair with liquid particle a, for
    (ex, ey, ez) = x_a - x_b: P_b = P_a + rho0 g . (x_b - x_a), the liquid's pressure continued
    hydrostatically into the wall (Adami, Hu & Adams 2012, eq. 27, taken per pair), so that the
    pair's share of both operators is the Neumann condition dP/dn = rho0 g . n of a wall at rest."""
    return pa - rho0 * (g[0] * ex + g[1] * ey + g[2] * ez)


@njit(cache=True)
def _pair_coefficient(r2, h, sigma_v, vol_a, vol_b, rho0):
    """c_ab = -V_a V_b (2 / rho0) F_ab >= 0: the coupling of a and b in V_a times the Laplacian."""
    r = np.sqrt(r2)
    return -vol_a * vol_b * 2.0 / rho0 * dw_over_r(r, h, sigma_v) * r2 / (r2 + ETA2 * h * h)


@njit(parallel=True, cache=True)
def _row_counts(x, P, K, unknown, counts):
    start, nbr = P
    h, _, _, _, box = K
    for a in prange(x.shape[0]):
        counts[a] = 0
        if unknown[a] < 0:
            continue
        c = 1
        for k in range(start[a], start[a + 1]):
            b = nbr[k]
            if unknown[b] >= 0:
                _, _, _, r2 = separation(x, x, a, b, box)
                if r2 < 4.0 * h * h:
                    c += 1
        counts[a] = c


@njit(parallel=True, cache=True)
def _fill(x, m, phase, P, K, sv, band, unknown, rows, offset, p_void, src, indices, data, rhs, wall_dx):
    """The CSR rows of M = -(V times the Laplacian) over the liquid, and the right side -V_a src_a.
    The part of a row's support that neither liquid nor wall fills (the void beyond the free
    surface), d_full V_a^2 - sum_b c_ab (:func:`full_row_sum`) times :func:`void_weight`, couples
    the row to the void's pressure ``p_void``.  A wall or solid neighbour b carries
    :func:`wall_pressure`, so its pair c_ab (P_a - P_b) = -c_ab rho0 g . (x_b - x_a) is no entry of
    the matrix but a term of the right side (the Neumann condition); its pairs are taken with the
    wall moved by ``wall_dx`` (dt^2 g: where it would be had it moved with the inertial move, as
    in :func:`sources`), so that a liquid at rest that the inertial move has brought that much
    closer meets the same Neumann flux as before it."""
    rho0 = sv.rho0
    d_full = sv.d_full
    beta = sv.beta
    g = sv.g
    start, nbr = P
    h, _, _, sigma_v, box = K
    for i in prange(rows.shape[0]):
        a = rows[i]
        vol_a = m[a] / rho0
        o = offset[i]
        indices[o] = i
        k_out = o + 1
        d = 0.0       # the diagonal's share of the liquid pairs
        filled = 0.0  # and of the wall pairs (filled support, no entry)
        neumann = 0.0
        for k in range(start[a], start[a + 1]):
            b = nbr[k]
            ex, ey, ez, r2 = separation(x, x, a, b, box)
            if phase[b] != LIQUID:
                ex, ey, ez, r2 = moved_wall(ex, ey, ez, wall_dx)
                if r2 >= 4.0 * h * h:
                    continue
                c = _pair_coefficient(r2, h, sigma_v, vol_a, m[b] / rho0, rho0)
                filled += c
                neumann += c * wall_pressure(0.0, rho0, g, ex, ey, ez)
                continue
            if r2 >= 4.0 * h * h:   # (the matrix's structure: a pair beyond the support is no entry)
                continue
            c = _pair_coefficient(r2, h, sigma_v, vol_a, m[b] / rho0, rho0)
            d += c
            indices[k_out] = unknown[b]
            data[k_out] = -c
            k_out += 1
        void = max(d_full * vol_a * vol_a - d - filled, 0.0) * void_weight(beta, band[a])
        data[o] = d + void      # (the diagonal leads its row: data[offset[:-1]])
        rhs[i] = -vol_a * src[a] + void * p_void[a] + neumann


@njit(inline="always", cache=True)
def void_weight(beta, band_a):
    """The factor on the void's share of particle a's support: beta[0] on the surface particles,
    beta[1] one support below, 1 deeper (where the support does not reach the void)."""
    return beta[0] if band_a == 0 else (beta[1] if band_a == 1 else 1.0)


def void_weights(h_over_dx: float) -> tuple[float, float]:
    """(beta_0, beta_1): where the surface lies dx/2 beyond the outer particles' centres, the
    factor that puts the void's pressure on that surface.  The void's share of a support acts as
    one neighbour at the weighted mean height l_k of the empty lattice points above a particle of
    the k-th layer (depth d_k = (k + 1/2) dx below a flat face, the weights those of the
    Laplacian); linear interpolation between the particle and that point gives P_void on the
    surface when the point carries P_a + (l_k / d_k)(P_void - P_a), i.e. when its coupling is
    l_k / d_k times as strong (the ghost-fluid Dirichlet condition, Gibou et al. 2002).  At
    h = 1.2 dx: 2.04 and 1.33."""
    hh = float(h_over_dx)
    _, _, Z, r, f = lattice_neighbourhood(hh)
    c = np.where(r < 2 * hh, -f * r * r / (r * r + ETA2 * hh * hh), 0.0)   # the Laplacian's weights
    out = []
    for k in (0, 1):
        void = Z >= k + 1
        cv = float(c[void].sum())
        out.append(float((c[void] * Z[void]).sum()) / cv / (k + 0.5) if cv > 0 else 1.0)
    return out[0], out[1]


def gradient_void_weights(h_over_dx: float) -> tuple[float, float]:
    """(beta_0, beta_1) of the gradient (:func:`pressure_acceleration`): the factor on the void's
    share that makes the gradient exact for a pressure that falls linearly to P_void on a flat
    surface dx/2 beyond the outer particles' centres, for a particle of the k-th layer below it
    (depth (k + 1/2) dx, the neighbours at heights Z >= k + 1 above it void).  With the gradient's
    weights Z f (f = dW/dr / r) the condition is
    beta_k = sum_void Z^2 f / ((k + 1/2) sum_void Z f), the void's mean height in those weights
    over the depth, as :func:`void_weights` is for the Laplacian's.  At h = 1.2 dx: 1.92 and 1.27."""
    _, _, Z, r, f = lattice_neighbourhood(float(h_over_dx))
    f = np.where(r < 2 * float(h_over_dx), f, 0.0)
    out = []
    for k in (0, 1):
        void = Z >= k + 1
        s1 = float((Z[void] * f[void]).sum())
        out.append(float((Z[void] ** 2 * f[void]).sum()) / s1 / (k + 0.5) if s1 != 0 else 1.0)
    return out[0], out[1]


def full_row_sum(h: float, dx: float, sigma_v: float, rho0: float) -> float:
    """sum_b c_ab / (V_a V_b) over the full cubic lattice around a particle [m^3 / kg / m^5]: the
    diagonal of a row whose support the liquid fills, per unit volume squared."""
    n = int(math.ceil(2.0 * h / dx)) + 1
    g = np.arange(-n, n + 1, dtype=float) * dx
    X, Y, Z = np.meshgrid(g, g, g, indexing="ij")
    r2 = (X * X + Y * Y + Z * Z).ravel()
    r2 = r2[(r2 > 0.0) & (r2 < 4.0 * h * h)]
    r = np.sqrt(r2)
    q = r / h
    dwdr = sigma_v * dw_dr_shape(q, h)
    return float(np.sum(-2.0 / rho0 * dwdr / r * r2 / (r2 + ETA2 * h * h)))


@njit(parallel=True, fastmath=True, cache=True)
def pressure_acceleration(F, P, idx, K, vol, p_void, sv, band, acc):
    """acc_a = -grad P_a / rho0 for the liquid particles ``idx``, 0 elsewhere, with the void
    beyond the free surface at ``p_void``:

        grad P_a = sum_b V_b (P_b - P_a) grad_a W_ab + beta_a (P_void,a - P_a) sum_void V grad_a W ,

    the void's share of the support being what the liquid leaves of a full one,
    sum_void V grad_a W = -sum_b V_b grad_a W_ab (zero over a full lattice), beta_a its weight
    (:func:`void_weight` of ``sv.beta_grad``), for a particle whose support reaches the void
    (band 0, 1): a uniform pressure equal to the void's exerts no force at all, truncated support
    included.  Deeper (band >= 2) the renormalised B_a^-1 sum_b V_b (P_b - P_a) grad_a W_ab (module
    docstring; the plain sum where B_a is near singular).  A wall or solid neighbour carries
    :func:`wall_pressure` (filled support, not void).  ``vol``: V_b of every particle (walls and
    solids included); ``sv``: :class:`ProjectionSettings`."""
    x, _, _, _, p, _, phase = F   # (read only: records.py)
    beta = sv.beta_grad
    rho0 = sv.rho0
    gv = sv.g
    h, _, sigma_g, _, box = K
    start, nbr = P
    for a in prange(x.shape[0]):
        acc[a, 0] = 0.0
        acc[a, 1] = 0.0
        acc[a, 2] = 0.0
    for i in prange(idx.shape[0]):
        a = idx[i]
        pa = p[a]
        sx = sy = sz = 0.0
        cx = cy = cz = 0.0
        B = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        for k in range(start[a], start[a + 1]):
            b = nbr[k]
            ex, ey, ez, r2 = separation(x, x, a, b, box)
            g = vol[b] * dw_over_r(np.sqrt(r2), h, sigma_g)   # V_b grad_a W_ab = g (x_a - x_b)
            pb = p[b] if phase[b] == LIQUID else wall_pressure(pa, rho0, gv, ex, ey, ez)
            d = (pb - pa) * g
            sx += d * ex
            sy += d * ey
            sz += d * ez
            cx += g * ex
            cy += g * ey
            cz += g * ez
            B = less_outer(B, g, ex, ey, ez)
        c = -1.0 / rho0   # (the Poisson equation's density: rho0, not the truncated sum of a surface particle)
        if band[a] >= 2:   # no void in the support: the renormalised gradient (exact for linear P)
            b00, b01, b02, b11, b12, b22 = B
            if sym3_min_eigenvalue(b00, b01, b02, b11, b12, b22) > MIN_CONDITION * (b00 + b11 + b22) / 3.0:
                gx, gy, gz = solve_sym3(b00, b01, b02, b11, b12, b22, sx, sy, sz)
                acc[a, 0] = c * gx
                acc[a, 1] = c * gy
                acc[a, 2] = c * gz
                continue
        dv = (p_void[a] - pa) * void_weight(beta, band[a])
        acc[a, 0] = c * (sx - dv * cx)
        acc[a, 1] = c * (sy - dv * cy)
        acc[a, 2] = c * (sz - dv * cz)


def assemble(F, P, K, sv: ProjectionSettings, dt, band, p_void, rho_out, src):
    """The linear system of (1) over the liquid: (A, rhs, rows, diag), A = -(V times the
    Laplacian) as a scipy CSR matrix whose unknowns are the liquid particles ``rows`` in order,
    its diagonal ``diag``; :func:`sources` fills ``src`` and ``rho_out`` on the way.  The walls
    move at dt g in :func:`sources` and :func:`_fill` (the Neumann condition's share of the
    flux).  None where there is no liquid."""
    from scipy.sparse import csr_matrix

    x, _, m, _, _, _, phase = F
    wall_v = dt * sv.g
    sources(F, P, K, band, sv.rho0, dt, sv.alpha, src, rho_out, wall_v)
    rows = np.flatnonzero(phase == LIQUID)
    if rows.size == 0:
        return None
    unknown = np.full(x.shape[0], -1, np.int64)
    unknown[rows] = np.arange(rows.size)
    counts = np.zeros(x.shape[0], np.int64)
    _row_counts(x, P, K, unknown, counts)
    offset = np.zeros(rows.size + 1, np.int64)
    np.cumsum(counts[rows], out=offset[1:])
    indices = np.zeros(offset[-1], np.int64)
    data = np.zeros(offset[-1])
    rhs = np.zeros(rows.size)
    _fill(x, m, phase, P, K, sv, band, unknown, rows, offset, p_void, src, indices, data, rhs, dt * wall_v)
    return csr_matrix((data, indices, offset), shape=(rows.size, rows.size)), rhs, rows, data[offset[:-1]]


def solve_pressure(F, P, K, sv: ProjectionSettings, dt, band, p_void, rho_out, src, pre=None):
    """P on the liquid from (1) (:func:`assemble`), the void beyond the free surface at
    ``p_void`` (written into F.p, the conjugate gradients starting from what it holds).  ``pre``:
    the run's :class:`Preconditioner` (None: a Jacobi one for this solve).
    Returns (CG iterations, relative residual, converged)."""
    from scipy.sparse.linalg import cg

    system = assemble(F, P, K, sv, dt, band, p_void, rho_out, src)
    if system is None:
        return 0, 0.0, True
    A, rhs, rows, diag = system
    p = F.p
    if pre is None:
        pre = Preconditioner("Jacobi")
    M = pre.operator(A, diag)
    it = [0]

    def count(_):
        it[0] += 1

    sol, info = cg(A, rhs, x0=p[rows].copy(), rtol=sv.tol, atol=0.0, maxiter=sv.max_iter, M=M, callback=count)
    pre.solved(it[0])
    p[rows] = sol
    bnorm = float(np.linalg.norm(rhs))
    res = float(np.linalg.norm(rhs - A @ sol)) / bnorm if bnorm > 0 else 0.0
    return it[0], res, info == 0 and math.isfinite(res)


class Preconditioner:
    """The conjugate gradients' preconditioner over a run (PRECONDITIONERS).

    ``Jacobi``: the matrix's diagonal, formed for every solve.  ``Vanek1996``: a smoothed-
    aggregation multigrid hierarchy (pyamg.smoothed_aggregation_solver; one V-cycle per
    application), built for one step's matrix and kept for the steps after it: any fixed
    symmetric positive definite operator is a valid preconditioner, and the matrix changes
    slowly as the particles move.  It is built again when the number of unknowns changes or
    when a solve needs more than REBUILD_GROWTH times the iterations of the first solve with
    it.  pyamg is the well-kept algebraic multigrid of the Python stack (numpy/scipy only); a
    hierarchy costs about as much as a few Jacobi solves to build (0.8 s for the 100k tank's
    5.7 M entries)."""

    REBUILD_GROWTH = 1.5

    def __init__(self, name: str):
        self.kind = PRECONDITIONERS[name]
        self.ml = None
        self.size = -1
        self.first = None   # iterations of the first solve with the kept hierarchy
        self.last = None
        self.builds = 0

    def operator(self, A, diag):
        from scipy.sparse.linalg import LinearOperator

        if self.kind == "jacobi":
            inv_d = np.where(diag > 0.0, 1.0 / np.where(diag > 0.0, diag, 1.0), 0.0)
            return LinearOperator(A.shape, matvec=lambda y: inv_d * y)
        stale = self.first is not None and self.last is not None and self.last > self.REBUILD_GROWTH * max(self.first, 1)
        if self.ml is None or A.shape[0] != self.size or stale:
            import pyamg

            self.ml = pyamg.smoothed_aggregation_solver(A, symmetry="symmetric", max_coarse=500)
            self.size = A.shape[0]
            self.first = None
            self.builds += 1
        return self.ml.aspreconditioner(cycle="V")

    def solved(self, iterations: int) -> None:
        self.last = iterations
        if self.first is None:
            self.first = iterations


@njit(parallel=True, fastmath=True, cache=True)
def apply_move(x, idx, acc, dt2):
    """r_a += dt^2 acc_a for the particles ``idx``; returns the largest move [m]."""
    big = np.zeros(idx.shape[0])
    for i in prange(idx.shape[0]):
        a = idx[i]
        d2 = 0.0
        for k in range(3):
            d = dt2 * acc[a, k]
            x[a, k] += d
            d2 += d * d
        big[i] = d2
    return np.sqrt(big.max()) if idx.shape[0] else 0.0


@njit(parallel=True, cache=True)
def interior_density_error(rho, idx, band, rho0):
    """max |rho_a - rho0| / rho0 over the particles ``idx`` more than one support below the surface."""
    e = np.zeros(idx.shape[0])
    for i in prange(idx.shape[0]):
        a = idx[i]
        if band[a] >= 2:
            e[i] = abs(rho[a] - rho0) / rho0
    return e.max() if idx.shape[0] else 0.0


class Projection:
    """The projection stage's work arrays and the liquid bodies it tracks (one per run)."""

    def __init__(self):
        self.clusters = None
        self.pre = None

    def project(self, s, P, liquid, K, sv: ProjectionSettings, dt, band, p_void, acc, free_bodies):
        """P from (1), then r -= dt^2 grad P / rho0 on the liquid (module docstring), over the
        lists ``P`` (records.Pairs) at the current positions.  ``p_void``: the pressure beyond the
        free surface, per particle whose support reaches it [Pa]; ``acc`` (N, 3) receives
        -grad P / rho0; ``free_bodies``: remove each free liquid body's mean pressure acceleration
        (False in periodic domains).
        Returns (CG iterations, the density error after the move, converged, the largest move [m])."""
        from ..neighbors import ClusterRoots
        from .surface_tension import remove_net_force

        F = fields(s)
        n = s.n
        src = np.zeros(n)
        rho_new = np.zeros(n)
        if self.pre is None:
            self.pre = Preconditioner(sv.preconditioner)
        iters, _, ok = solve_pressure(F, P, K, sv, dt, band, p_void, rho_new, src, self.pre)
        vol = s.m / sv.rho0
        pressure_acceleration(F, P, liquid, K, vol, p_void, sv, band, acc)
        if free_bodies:
            if self.clusters is None:
                self.clusters = ClusterRoots()
            root = self.clusters.roots(s.x, P.start, P.nbr, s.phase == LIQUID, 2.0 * K.h, K.box, s.id)
            remove_net_force(acc, s.m, s.phase, P.start, P.nbr, root, liquid, bool((s.phase != LIQUID).any()))
        move = apply_move(s.x, liquid, acc, dt * dt)
        summation_density(F, P, K)   # (the density after the move, for the error reported)
        return iters, float(interior_density_error(s.rho, liquid, band, sv.rho0)), ok, float(move)
