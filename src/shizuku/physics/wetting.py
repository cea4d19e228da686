"""Wetting of walls and solids by the liquid (SPEC §1, wettability).

Registry :data:`MODES` (case key ``surface_tension.wetting``):

* ``perfect`` — the paper's choice: wall and solid particles count as liquid in the surface
  model (free-surface detection, the colour function of the surface force), so a liquid touching
  a wall has no free surface there and no force acts on the contact line.
* ``contact-angle`` — the same counting, plus the contact-line force of Huber, Keller, Säckel,
  Hirschler, Kunz, Hassanizadeh & Nieken (2016, J. Comput. Phys. 310, 459, the "CLF"): the
  unbalanced Young force per unit length of contact line

      f = gamma (cos theta_e - cos theta_d) t ,

  theta_e the static contact angle (case key ``surface_tension.contact_angle_deg``), theta_d the
  present angle between the liquid surface and the wall, both measured through the liquid, and t
  the unit vector in the wall plane normal to the contact line pointing away from the liquid.
  Young's equation gamma cos theta_e = gamma_sv - gamma_sl is its balance (de Gennes 1985,
  Rev. Mod. Phys. 57, 827, eq. 1.1): f = 0 when theta_d = theta_e, and otherwise f pulls the line
  outwards (theta_d > theta_e) or inwards.

Discretisation.  A contact-line particle is a liquid free-surface particle whose nearest wall
(or solid) particle lies within :data:`LINE_DISTANCE` dx: the first layer of liquid on the wall.
At such a particle

    n_w = sum_w (x_a - x_w) W_aw / |.|      (wall normal, pointing into the liquid)
    n   = the normal of the quadric fitted to the surface around a (curvature.fit_curvatures),
          which, unlike the detection normal, is not tilted by the wall counted as liquid
    cos theta_d = n . n_w ,   t = (n - (n . n_w) n_w) / |.| ,

and the force on the particle is f times the length of contact line it stands for, one
spacing dx (the first layer holds one particle per dx of line): a_a = f dx / m_a.  The length
only sets how fast the line moves, not where it stops (f = 0 there).

Under an overhang (theta > 90 deg) the first layer of liquid at the line is not found as surface:
the wall below and the overhanging liquid above fill the umbrella test's cone (surface.py).  A
liquid particle within LINE_DISTANCE dx of a wall whose support is truncated (lambda <
:data:`LAMBDA_OVERHANG`, the wall counted as liquid) but which is not a surface particle is then
a contact-line particle too, where no surface particle of the line is among its neighbours: it
takes n as the W-weighted mean of its surface neighbours' fitted normals, and acts only where
that n makes theta_d > 90 deg (below 90 deg the line has surface particles of its own).  Those
neighbours sit 1-2 dx above the wall, where a cap's normal has already turned towards the
horizontal: on a conformed 135 deg cap the line reads 124.7 deg.

With the contact-line force the CSF force beside a wall is formed from the liquid's own colour
gradient, its component along the wall normal removed (:func:`fluid_interface_gradient`): the
gradient with the wall counted as liquid bends the force into the corner between the drop and
the wall, a wetting bias (sessile drop at 0.8 s: theta_e = 45, 60, 90 deg settled at 47.7, 63.4,
92.6 deg with it; 44.1, 60.9, 91.0 deg with the liquid's own gradient).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit, prange

from ..kernels import dw_over_r, separation, w
from ..records import Pairs, fields
from ..registry import Registry
from ..state import LIQUID

LINE_DISTANCE = 1.5   # dx: a contact-line particle's nearest wall particle is closer than this
LAMBDA_OVERHANG = 0.9   # a liquid particle on the wall with lambda below this has a truncated support

# registry: wetting mode -> the wetting term's class (None: 'perfect' adds no force), filled below
MODES: Registry


@njit(inline="always", fastmath=True, cache=True)
def young_force(gamma, cos_e, cos_d):
    """Unbalanced Young force per unit length of contact line [N/m] along t (outwards)."""
    return gamma * (cos_e - cos_d)


class Young(NamedTuple):
    """The contact-line force's constants."""

    gamma: float   # surface tension coefficient [N/m]
    cos_e: float   # cos theta_e, the static contact angle's
    dx: float      # the length of contact line a particle stands for [m]


class SurfaceFit(NamedTuple):
    """What the contact-line force reads of the surface (surface_tension.SurfaceTension)."""

    is_surf: np.ndarray   # (N,) bool: liquid free-surface particle
    nfit: np.ndarray      # (N, 3) unit normal of the fitted quadric (surface particles)
    fit_ok: np.ndarray    # (N,) bool: the fit was well posed
    lam: np.ndarray       # (N,) smallest eigenvalue of the renormalisation matrix (surface.detect)


class ContactLine(NamedTuple):
    """The contact line's state after a step (diagnostics)."""

    cos_d: np.ndarray     # (N,) cos theta_d on contact-line particles, else 0
    on_line: np.ndarray   # (N,) int8: 1 on contact-line particles with their own fit, 2 under an overhang, else 0


@njit(fastmath=True, cache=True)   # not inlined: numba drops its writes through `line` in a prange (records.py)
def line_row(F, P, K, fit, young, acc, line, a, borrowed):
    """Contact-line force on the liquid particle ``a`` if it is on the line (see
    :func:`contact_line_acceleration`): ``borrowed`` False, a surface particle with its own fit;
    True, a particle under an overhang, which takes the W-weighted mean of its surface neighbours'
    fitted normals where no neighbour is on the line with its own (``line.on_line`` = 1).  Sets
    on_line[a] = 1 or 2 (borrowed) and cos_d[a]."""
    x, _, m, _, _, _, phase = F   # (read only; the written arrays one a statement: records.py)
    start, nbr = P
    h, sigma, _, _, box = K
    is_surf, nfit, fit_ok, lam = fit
    gamma, cos_e, dx = young
    r2max = 4.0 * h * h
    wx = wy = wz = 0.0
    sx = sy = sz = 0.0
    dmin2 = r2max
    for k in range(start[a], start[a + 1]):
        b = nbr[k]
        liquid = phase[b] == LIQUID
        if liquid and not borrowed:
            continue   # a surface row needs only its walls
        ex, ey, ez, r2 = separation(x, x, a, b, box)
        if r2 >= r2max:
            continue
        wt = w(math.sqrt(r2), h, sigma)
        if liquid:
            if line.on_line[b] == 1:
                return
            if is_surf[b] and fit_ok[b]:
                sx += wt * nfit[b, 0]
                sy += wt * nfit[b, 1]
                sz += wt * nfit[b, 2]
            continue
        if r2 < dmin2:
            dmin2 = r2
        wx += wt * ex
        wy += wt * ey
        wz += wt * ez
    if dmin2 >= (LINE_DISTANCE * dx) ** 2:
        return
    wn = math.sqrt(wx * wx + wy * wy + wz * wz)
    if wn == 0.0:
        return
    wx /= wn
    wy /= wn
    wz /= wn
    if borrowed:
        sn = math.sqrt(sx * sx + sy * sy + sz * sz)
        if sn == 0.0:
            return
        nx, ny, nz = sx / sn, sy / sn, sz / sn
    else:
        nx, ny, nz = nfit[a, 0], nfit[a, 1], nfit[a, 2]
    c = nx * wx + ny * wy + nz * wz
    if borrowed and c >= 0.0:
        return   # theta_d <= 90 deg: no overhang, the line's own surface particles carry it
    tx, ty, tz = nx - c * wx, ny - c * wy, nz - c * wz
    tn = math.sqrt(tx * tx + ty * ty + tz * tz)
    if tn < 1e-6:
        return
    line.on_line[a] = 2 if borrowed else 1
    line.cos_d[a] = c
    f = young_force(gamma, cos_e, c) * dx / (m[a] * tn)
    acc[a, 0] += f * tx
    acc[a, 1] += f * ty
    acc[a, 2] += f * tz


@njit(parallel=True, fastmath=True, cache=True)
def contact_line_acceleration(F, P, K, fit, young, acc, line):
    """acc_a += gamma (cos theta_e - cos theta_d) t dx / m_a on contact-line particles (``fit``:
    :class:`SurfaceFit`, ``young``: :class:`Young`); writes ``line`` (:class:`ContactLine`).

    A contact-line particle is a liquid particle within LINE_DISTANCE dx of a wall or solid
    particle that is either (first pass) a surface particle with a well-posed fit, using its
    fitted normal, or (second pass) one whose support is truncated (lambda < LAMBDA_OVERHANG,
    surface.py) but which is not detected as surface, with no first-pass line particle among its
    neighbours: under an overhang (theta > 90 deg) the wall and the liquid above cover the
    umbrella test's cone, so the first layer at the line is not found as surface; it takes the
    mean fitted normal of the surface particles around it."""
    phase = F[6]
    is_surf, _, fit_ok, lam = fit
    on_line = line.on_line   # (local names for the written arrays: records.py)
    cos_d = line.cos_d
    n = phase.shape[0]
    for a in prange(n):
        on_line[a] = 0
        cos_d[a] = 0.0
    for a in prange(n):
        if phase[a] == LIQUID and is_surf[a] and fit_ok[a]:
            line_row(F, P, K, fit, young, acc, line, a, False)
    for a in prange(n):
        if phase[a] == LIQUID and not is_surf[a] and lam[a] < LAMBDA_OVERHANG:
            line_row(F, P, K, fit, young, acc, line, a, True)


@njit(parallel=True, fastmath=True, cache=True)
def fluid_interface_gradient(F, P, idx, K, out):
    """out_a = the gradient of the liquid's own colour function, its component along the wall
    normal removed, for the liquid particles ``idx`` with a wall or solid particle within 2h:

        out_a = (I - n_w n_w) sum_b V_b grad_a W_ab   (b: liquid, V_b = m_b / rho_b),
        n_w = sum_w (x_a - x_w) W_aw / |.|           (w: wall and solid);

    the other rows of ``out`` are left as they are (the detection's gradient, walls counted as
    liquid, :meth:`ContactAngle.surface_gradient`).  The
    contact-line force acts with the surface force of the liquid-vapour interface alone (Huber et
    al. 2016); counting the wall as liquid there bends that force into the re-entrant corner at
    the line (a wetting bias), and the liquid's own gradient beside a wall has a part normal to
    it that no interface carries, which the wall takes up: only the part along the wall moves the
    contact line."""
    x, _, m, rho, _, _, phase = F   # (read only: records.py)
    start, nbr = P
    h, sigma, sigma_g, _, box = K
    r2max = 4.0 * h * h
    for i in prange(idx.shape[0]):
        a = idx[i]
        g0 = g1 = g2 = 0.0
        n0 = n1 = n2 = 0.0
        wall = False
        for k in range(start[a], start[a + 1]):
            b = nbr[k]
            ex, ey, ez, r2 = separation(x, x, a, b, box)
            if r2 >= r2max:
                continue
            r = math.sqrt(r2)
            if phase[b] != LIQUID:
                wall = True
                wt = w(r, h, sigma)
                n0 += wt * ex
                n1 += wt * ey
                n2 += wt * ez
            else:
                f = m[b] / rho[b] * dw_over_r(r, h, sigma_g)
                g0 += f * ex
                g1 += f * ey
                g2 += f * ez
        if not wall:
            continue
        nn = math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
        d = 0.0
        if nn > 0.0:
            n0 /= nn
            n1 /= nn
            n2 /= nn
            d = g0 * n0 + g1 * n1 + g2 * n2
        out[a, 0] = g0 - d * n0
        out[a, 1] = g1 - d * n1
        out[a, 2] = g2 - d * n2


class ContactAngle:
    """The 'contact-angle' mode: settings and the last contact-line state (for diagnostics)."""

    def __init__(self, theta_deg: float, dx: float):
        self.theta = math.radians(theta_deg)
        self.cos_e = math.cos(self.theta)
        self.dx = dx
        self.cos_d = None
        self.on_line = None

    def surface_gradient(self, s, nl, idx, par, grad_c) -> np.ndarray:
        """The colour gradient the surface force uses: ``grad_c`` (the detection's), with the rows
        of the liquid particles ``idx`` (those with a wall or solid in their lists) that have a wall
        or solid within 2h replaced (:func:`fluid_interface_gradient`)."""
        out = grad_c.copy()
        fluid_interface_gradient(fields(s), Pairs(nl.start, nl.nbr), idx, par.kernel, out)
        return out

    def add(self, s, nl, par, is_surf, nfit, fit_ok, lam, gamma, acc):
        if self.cos_d is None or self.cos_d.shape[0] != s.n:
            self.cos_d = np.zeros(s.n)
            self.on_line = np.zeros(s.n, np.int8)
        contact_line_acceleration(fields(s), Pairs(nl.start, nl.nbr), par.kernel, SurfaceFit(is_surf, nfit, fit_ok, lam),
                                  Young(gamma, self.cos_e, self.dx), acc, ContactLine(self.cos_d, self.on_line))


MODES = Registry("wetting mode", {"perfect": None, "Huber2016": ContactAngle}, aliases={"contact-angle": "Huber2016"})


def make(mode: str, theta_deg: float, dx: float):
    """The wetting term of ``mode`` (None for 'perfect', which adds no force)."""
    term = MODES[mode]
    return None if term is None else term(theta_deg, dx)
