"""Heat conduction, the paper's eq. (3) (Shigeta et al., §2; the SPH Laplacian of Brookshaw 1985,
Proc. ASA 6, 207, and Cleary & Monaghan 1999, J. Comput. Phys. 148, 227):

    dT_a/dt = sum_b (m_b / rho_b) (K_a / (C_a rho_a) + K_b / (C_b rho_b)) (T_a - T_b) (r_ab . grad_a W_ab) / |r_ab|^2

(r_ab . grad_a W_ab < 0, so heat flows from hot to cold).  We integrate it as an energy balance on
the specific enthalpy h_a [J/kg] (phase_change.py turns h into T and phase),

    dh_a/dt = sum_b m_b / (rho_a rho_b) K_ab (T_a - T_b) F_ab ,   F_ab = (dW/dr)/r * r^2 / (r^2 + eta^2),

with a pair conductance K_ab [W/(m K)] that is symmetric in a and b, so that every pair's
exchange m_a dh_a = -m_b dh_b is antisymmetric and the total enthalpy is conserved to round-off
(the SPEC §4 energy check).  Two registered forms:

* ``paper`` — K_ab = (rho_a C_a + rho_b C_b)/2 * (K_a/(rho_a C_a) + K_b/(rho_b C_b)):  eq. (3)'s
  sum of diffusivities times the mean volumetric heat capacity.  For one material it is eq. (3)
  exactly (K_ab = 2K); for two materials it is the conservative reading of eq. (3).
* ``harmonic`` — K_ab = 4 K_a K_b / (K_a + K_b) (Cleary & Monaghan 1999, eq. 9): the flux across
  a contact of two conductivities is continuous; the better choice for very different materials.

The densities are the ones the pressure correction uses (summation density for liquid, rho0 for
wall and solid particles, ``density.neighbour_density``), the same for a and b in either
particle's sum.  eta^2 = 0.01 h^2 as in the viscous term (viscosity.py).  The kernel
normalisation is the viscous operator's (``sigma_v``), which makes the discrete Laplacian exact
for a quadratic field on the full cubic lattice.

Walls: a wall with a fixed temperature T_s is a heat reservoir.  Its particles take part with the
ghost temperature T_g = 2 T_s - sum_f T_f W_wf / sum_f W_wf (f: liquid and solid neighbours),
the mirror image of the material's temperature about T_s, which puts T = T_s on the wall surface
(the temperature counterpart of the no-slip ghost velocity of Adami, Hu & Adams 2012, eq. 23);
with the plain T_s on the wall particles the boundary acts as a contact resistance (measured:
the conduction-slab error 4.9 % instead of < 2 %).  An adiabatic wall exchanges nothing.  Wall
particles hold no enthalpy of their own.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit, prange

from ..kernels import dw_over_r, separation, w
from ..records import fields, pairs
from ..registry import Registry
from ..state import LIQUID, WALL
from . import phase_change
from .density import neighbour_density


@njit(inline="always", fastmath=True, cache=True)
def conductance_paper(cap_a, dif_a, cap_b, dif_b):
    """K_ab of eq. (3): mean volumetric heat capacity times the sum of the diffusivities [W/(m K)],
    from each particle's rho C [J/(m^3 K)] and K / (rho C) [m^2/s]."""
    return 0.5 * (cap_a + cap_b) * (dif_a + dif_b)


@njit(inline="always", fastmath=True, cache=True)
def conductance_harmonic(k_a, k_b):
    """K_ab = 4 K_a K_b / (K_a + K_b) (Cleary & Monaghan 1999, eq. 9) [W/(m K)]."""
    s = k_a + k_b
    return 4.0 * k_a * k_b / s if s > 0.0 else 0.0


@njit(inline="always", fastmath=True, cache=True)
def heat_pair(m_b, rho_a, rho_b, k_ab, r2, f, h):
    """Scalar c with dh_a/dt = c (T_a - T_b) for one pair [J/(kg K s)] (c < 0); f = (dW/dr)/r."""
    return m_b * k_ab * f * r2 / (rho_a * rho_b * (r2 + 0.01 * h * h))


class Thermal(NamedTuple):
    """The per-particle thermal arrays of the conduction pass."""

    T: np.ndarray           # (N,) temperature [degC], walls' ghost values (:func:`ghost_temperature`)
    k: np.ndarray           # (N,) thermal conductivity [W/(m K)]
    cp: np.ndarray          # (N,) specific heat [J/(kg K)]
    wall_fixed: np.ndarray  # (N,) int8: 1 where a wall particle holds its temperature, 0 adiabatic


class Conductors(NamedTuple):
    """The per-particle parts of a pair's conduction terms (:func:`conductors`), formed once so
    that the pair loop reads floats instead of testing phases and dividing."""

    rho_n: np.ndarray      # (N,) the density each particle counts with as a neighbour [kg/m^3]
    cap: np.ndarray        # (N,) rho C [J/(m^3 K)]
    dif: np.ndarray        # (N,) K / (rho C) [m^2/s]
    conducts: np.ndarray   # (N,) 0.0 for an adiabatic wall particle, else 1.0


@njit(parallel=True, fastmath=True, cache=True)
def ghost_temperature(F, T, wall_fixed, P, K, out):
    """out = T for liquid and solid; T_g = 2 T_s - Shepard average of the material's T for
    fixed-temperature wall particles (T_s where no material is near)."""
    x, _, _, _, _, _, phase = F   # (read only: records.py)
    start, nbr = P
    h, sigma, _, _, box = K
    r2max = 4.0 * h * h
    for a in prange(x.shape[0]):
        out[a] = T[a]
        if phase[a] != WALL or wall_fixed[a] == 0:
            continue
        num = 0.0
        den = 0.0
        for j in range(start[a], start[a + 1]):
            b = nbr[j]
            if phase[b] == WALL:
                continue
            dx, dy, dz, r2 = separation(x, x, a, b, box)
            if r2 >= r2max:
                continue
            wab = w(np.sqrt(r2), h, sigma)
            num += T[b] * wab
            den += wab
        if den > 0.0:
            out[a] = 2.0 * T[a] - num / den


@njit(inline="always", fastmath=True, cache=True)
def pair_rate(x, m, th, C, K, a, b, harmonic):
    """b's share of dh_a/dt in eq. (3) [W/kg] (``th``: :class:`Thermal`, ``C``: :class:`Conductors`);
    ``harmonic``: the pair conductance :func:`conductance_harmonic`, else :func:`conductance_paper`
    (a constant in each compiled loop)."""
    T, k, _, _ = th   # (locals, read only: records.py)
    rho_n, cap, dif, conducts = C
    h, _, _, sigma_v, box = K
    dx, dy, dz, r2 = separation(x, x, a, b, box)   # (no test of it: the gradient is 0 beyond the support)
    if harmonic:
        kab = conductance_harmonic(k[a], k[b])
    else:
        kab = conductance_paper(cap[a], dif[a], cap[b], dif[b])
    # (every factor is finite for an adiabatic wall too: it drops out by its weight 0)
    f = dw_over_r(np.sqrt(r2), h, sigma_v)
    return conducts[b] * heat_pair(m[b], rho_n[a], rho_n[b], kab, r2, f, h) * (T[a] - T[b])


@njit(inline="always", fastmath=True, cache=True)
def enthalpy_row(x, m, th, C, P, K, a, harmonic):
    """dh_a/dt of eq. (3) over a's list (:func:`enthalpy_rate`, :func:`pair_rate`)."""
    start, nbr = P
    acc = 0.0
    for j in range(start[a], start[a + 1]):
        acc += pair_rate(x, m, th, C, K, a, nbr[j], harmonic)
    return acc


@njit(parallel=True, fastmath=True, cache=True)
def conductors(F, th, rho0, out):
    """The :class:`Conductors` of every particle, and dh/dt = 0 in ``out`` for the walls."""
    _, _, _, rho, _, _, phase = F   # (read only: records.py)
    _, k, cp, wall_fixed = th
    n = rho.shape[0]
    rho_n = np.empty(n)
    cap = np.empty(n)
    dif = np.empty(n)
    conducts = np.empty(n)
    for a in prange(n):
        rho_n[a] = neighbour_density(rho, phase, a, rho0)
        cap[a] = rho_n[a] * cp[a]
        dif[a] = k[a] / cap[a] if cap[a] > 0.0 else 0.0
        conducts[a] = 0.0 if (phase[a] == WALL and wall_fixed[a] == 0) else 1.0
        if phase[a] == WALL:
            out[a] = 0.0
    return Conductors(rho_n, cap, dif, conducts)


def _rate_pass(harmonic: bool):
    """The parallel row loop of :func:`enthalpy_rate` for one pair conductance (one compiled loop
    each: a run-time choice tested per pair keeps LLVM from vectorising the loop)."""

    @njit(parallel=True, fastmath=True, cache=True)
    def run(F, th, C, P, idx, K, out):
        x = F.x   # (locals: records.py)
        m = F.m
        for i in prange(idx.shape[0]):
            out[idx[i]] = enthalpy_row(x, m, th, C, P, K, idx[i], harmonic)

    return run


_rate_paper = _rate_pass(False)
_rate_harmonic = _rate_pass(True)


@njit(cache=True)
def enthalpy_rate(F, th, P, idx, K, rho0, harmonic, out):
    """out_a = dh_a/dt [W/kg] for the liquid and solid particles ``idx`` (0 for walls), over the
    pairs ``P`` (records.Fields, Pairs, Kernel; ``th``: :class:`Thermal`, its T with the walls'
    ghost values); returns the :class:`Conductors` it formed."""
    C = conductors(F, th, rho0, out)
    if harmonic:
        _rate_harmonic(F, th, C, P, idx, K, out)
    else:
        _rate_paper(F, th, C, P, idx, K, out)
    return C


@njit(cache=True)
def wall_heat_rate(F, th, C, P, rows, tag, K, harmonic, n_walls):
    """Heat flowing from each wall into the liquid and solid [W], by wall (a wall particle's tag
    is -1 - its wall's index): the wall pairs' share of eq. (3), sum over the ``rows`` (liquid and
    solid with a wall in their list) of m_a c_ab (T_a - T_b) over their wall neighbours b.  The
    material's pairs exchange heat antisymmetrically, so this is the whole change of its
    enthalpy (in one fixed order, the same bits on any number of threads)."""
    x, _, m, _, _, _, phase = F   # (read only: records.py)
    start, nbr = P
    q = np.zeros(n_walls)
    for i in range(rows.shape[0]):
        a = rows[i]
        for j in range(start[a], start[a + 1]):
            b = nbr[j]
            wall = -1 - tag[b]
            if phase[b] == WALL and 0 <= wall < n_walls:
                q[wall] += m[a] * pair_rate(x, m, th, C, K, a, b, harmonic)
    return q


@njit(parallel=True, fastmath=True, cache=True)
def integrate(enthalpy, rate, phase, dt):
    """h_a += dt dh_a/dt (explicit Euler; stable under the thermal time-step limit)."""
    for a in prange(enthalpy.shape[0]):
        if phase[a] != WALL:
            enthalpy[a] += dt * rate[a]


# registry: conduction form -> whether the harmonic conductance is used (Cleary & Monaghan 1999)
FORMS = Registry("heat-conduction form", {"paper": False, "Cleary1999": True}, aliases={"harmonic": "Cleary1999"})


def conduct(form: str, s, nl, par, wall_fixed: np.ndarray, dt: float, work: np.ndarray, t_ghost: np.ndarray,
            n_walls: int) -> np.ndarray:
    """Advance the enthalpy of every liquid and solid particle by dt of conduction (in place);
    returns the heat each of the ``n_walls`` walls gave the material in it [J]
    (:func:`wall_heat_rate`, at the step's start temperatures as the update)."""
    harmonic = FORMS[form]
    F = fields(s)
    P = pairs(nl)
    ghost_temperature(F, s.T, wall_fixed, P, par.kernel, t_ghost)
    th = Thermal(t_ghost, s.k, s.cp, wall_fixed)
    material = s.phase != WALL
    idx = np.flatnonzero(material)
    C = enthalpy_rate(F, th, P, idx, par.kernel, par.rho0, harmonic, work)
    rows = np.flatnonzero(material & nl.wall_rows[:s.n]) if nl.wall_rows is not None else idx
    q = wall_heat_rate(F, th, C, P, rows, s.tag, par.kernel, harmonic, n_walls) * dt
    integrate(s.enthalpy, work, s.phase, dt)
    return q


def max_diffusivity(s, rho0: float) -> float:
    """Largest K / (rho C) over liquid and solid particles [m^2/s] (for the thermal dt limit)."""
    sel = s.phase != WALL
    if not sel.any():
        return 0.0
    rho = np.where(s.phase[sel] == LIQUID, s.rho[sel], rho0)
    return float(np.max(s.k[sel] / (rho * s.cp[sel])))


class HeatTransfer:
    """Conduction (this module) and the phase change (phase_change.py) of one run.

    ``wall_fixed_by_wall[i]``: whether wall i holds its temperature (else adiabatic); the
    per-particle flags are rebuilt from the wall tags (-1 - i) whenever the particles are reordered."""

    def __init__(self, form: str, wall_fixed_by_wall, phase_change_cfg=None, c_liquid: float = 0.0,
                 k_liquid: float = 0.0):
        FORMS.name(form)   # (an unknown name is refused here)
        self.form = form
        self.fixed = np.asarray(wall_fixed_by_wall, bool)
        self.pc = phase_change_cfg if (phase_change_cfg is not None and phase_change_cfg.enabled) else None
        self.c_liquid, self.k_liquid = c_liquid, k_liquid
        self.wall_fixed = np.zeros(0, np.int8)
        self.rate = np.zeros(0)

    def reorder(self, s) -> None:
        """Per-particle wall flags for the current particle order."""
        wf = np.zeros(s.n, np.int8)
        wall = s.phase == WALL
        idx = -1 - s.tag[wall]
        ok = (idx >= 0) & (idx < self.fixed.size)
        wf[np.flatnonzero(wall)[ok]] = self.fixed[idx[ok]]
        self.wall_fixed = wf
        if self.rate.shape[0] != s.n:
            self.rate = np.zeros(s.n)
            self.t_ghost = np.zeros(s.n)

    def permute_head(self, order: np.ndarray) -> None:
        """The wall flags follow ParticleState.permute_head(order)."""
        self.wall_fixed[:order.shape[0]] = self.wall_fixed[:order.shape[0]][order]

    def advance(self, s, nl, par, dt: float) -> np.ndarray:
        """Conduct for dt, then update temperatures and phases from the enthalpy (in place);
        returns the heat each wall gave the liquid and solid in the step [J] (:func:`conduct`)."""
        n = s.n   # the whole state, or its active head (run.Simulation.do_step)
        if self.wall_fixed.shape[0] < n:
            self.reorder(s)
        q = conduct(self.form, s, nl, par, self.wall_fixed[:n], dt, self.rate[:n], self.t_ghost[:n], self.fixed.size)
        self.update_phases(s)
        return q

    def update_phases(self, s) -> None:
        if self.pc is None:
            phase_change.update_single_phase(s.enthalpy, s.T, s.phase, s.cp)
        else:
            pc = self.pc
            mat = phase_change.Material(float(pc.melting_point_C), float(pc.latent_heat),
                                        float(pc.solid_conductivity), float(pc.solid_specific_heat),
                                        float(self.k_liquid), float(self.c_liquid), bool(pc.melting))
            phase_change.update(s.enthalpy, s.T, s.phase, s.v, s.k, s.cp, mat)
