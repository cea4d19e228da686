"""Solidification and melting by the enthalpy method (the paper's §2 latent-heat rule; Voller &
Cross 1981, Int. J. Heat Mass Transfer 24, 545).

The specific enthalpy h [J/kg] is measured from the solid at the melting point T_m:

    solid  (h <= 0):      T = T_m + h / C_s
    at T_m (0 < h < L):   T = T_m              the latent heat L is being lost or absorbed
    liquid (h >= L):      T = T_m + (h - L) / C_l

The paper's rule — a liquid particle that has cooled to T_m stays at T_m until it has lost its
latent heat, then becomes solid, fixed in place and treated as a wall particle from then on —
is the transition liquid -> solid at h <= 0.  Going beyond the paper, a solid particle heated to
T_m absorbs L at constant T and becomes liquid at h >= L.  Between 0 and L a particle keeps the
phase it had (it is "at the melting point"), so a particle does not flicker between phases.

Particles keep their mass and volume through the change (no solidification shrinkage); the
liquid and solid may differ in conductivity and specific heat.  A particle that freezes stops
(v = 0); one that melts starts at rest.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit, prange

from ..state import LIQUID, SOLID, WALL


@njit(inline="always", fastmath=True, cache=True)
def temperature_from_enthalpy(h, t_melt, latent, c_solid, c_liquid):
    """T(h) of the enthalpy method [degC]."""
    if h <= 0.0:
        return t_melt + h / c_solid
    if h >= latent:
        return t_melt + (h - latent) / c_liquid
    return t_melt


def enthalpy_from_temperature(T, phase, t_melt, latent, c_solid, c_liquid):
    """h(T) for a particle of the given phase that is fully liquid or fully solid [J/kg]
    (a liquid below T_m is taken as supercooled liquid, a solid above T_m as superheated solid)."""
    T = np.asarray(T, float)
    return np.where(np.asarray(phase) == LIQUID, latent + c_liquid * (T - t_melt), c_solid * (T - t_melt))


@njit(inline="always", fastmath=True, cache=True)
def next_phase(phase, h, latent):
    """Liquid -> solid once the latent heat is gone (h <= 0); solid -> liquid once it is absorbed (h >= L)."""
    if phase == LIQUID and h <= 0.0:
        return SOLID
    if phase == SOLID and h >= latent:
        return LIQUID
    return phase


class Material(NamedTuple):
    """The two phases' constants of the enthalpy method."""

    t_melt: float     # melting point [degC]
    latent: float     # latent heat L [J/kg]
    k_solid: float    # conductivity of the solid [W/(m K)]
    c_solid: float    # specific heat of the solid [J/(kg K)]
    k_liquid: float   # conductivity of the liquid [W/(m K)]
    c_liquid: float   # specific heat of the liquid [J/(kg K)]
    melting: bool     # False keeps solids solid whatever their enthalpy (the paper: solidification only)


@njit(parallel=True, fastmath=True, cache=True)
def update(enthalpy, T, phase, v, k, cp, mat):
    """Phase and temperature of every liquid and solid particle from its enthalpy (in place);
    ``mat``: :class:`Material`.  A particle that changes phase stops and takes the new phase's
    conductivity and specific heat."""
    t_melt, latent, k_solid, c_solid, k_liquid, c_liquid, melting = mat   # (scalars: records.py)
    for a in prange(enthalpy.shape[0]):
        ph = phase[a]
        if ph == WALL:
            continue
        h = enthalpy[a]
        new = next_phase(ph, h, latent)
        if new == LIQUID and ph == SOLID and not melting:
            new = SOLID
        if new != ph:
            phase[a] = new
            v[a, 0] = 0.0
            v[a, 1] = 0.0
            v[a, 2] = 0.0
            if new == SOLID:
                k[a] = k_solid
                cp[a] = c_solid
            else:
                k[a] = k_liquid
                cp[a] = c_liquid
        T[a] = temperature_from_enthalpy(h, t_melt, latent, c_solid, c_liquid)


def solid_fraction_by_enthalpy(enthalpy: np.ndarray, latent: float) -> np.ndarray:
    """Per particle, the frozen fraction 1 - h / L clipped to [0, 1] (0 liquid, 1 solid)."""
    return np.clip(1.0 - np.asarray(enthalpy) / latent, 0.0, 1.0)


@njit(parallel=True, fastmath=True, cache=True)
def update_single_phase(enthalpy, T, phase, cp):
    """Without phase change: T = h / C (h measured from the liquid at 0 degC) for liquid and solid."""
    for a in prange(enthalpy.shape[0]):
        if phase[a] != WALL:
            T[a] = enthalpy[a] / cp[a]
