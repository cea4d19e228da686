"""Adaptive time step: the smallest of the advective (CFL), body-force, viscous, capillary and
thermal limits and dt_max.  Every limit is reported so the diagnostics show which one binds.

    dt_cfl       = C_cfl h / max|v|  over particles with neighbours   (Courant)
    dt_ballistic = C_b h / max|v|    over isolated particles         (free flight, below)
    dt_force     = C_f sqrt(h / max|a|)                              (Monaghan 1992)
    dt_viscous   = C_v h^2 min(rho / mu)                             (Morris et al. 1997, eq. 23)
    dt_capillary = C_s sqrt(rho h^3 / (2 pi gamma))                  (Brackbill et al. 1992)
    dt_thermal   = C_t h^2 min(rho C / K)                            (explicit diffusion)

The Courant limit resolves interactions: a particle must not cross a sizeable part of a neighbour's
support in one step.  A particle with no neighbour within the list radius (2h + skin) is in free
flight -- spray, or liquid that fell off an edge -- and its step is exact but for gravity's O(dt^2);
it only has to stay resolved when it arrives: moving at most C_b h = h/2 per step, it comes no
closer than ~1.25 h to anything that was beyond 2h (that one moving C_cfl h), where W is < 6 % of
its peak, and from the next step it is an interacting particle under the Courant limit.  Measured
on film-solidification: liquid that pours over the slope's top edge beside the tank falls freely
at up to 1.6 m/s and held the whole run at dt ~1e-4 s while the film itself moved at < 0.3 m/s.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .state import LIQUID

LIMITS = ("cfl", "ballistic", "force", "viscous", "capillary", "thermal", "max")
REPORTED = LIMITS[:-1]   # each a diagnostics column dt_<name> (dt_max is a setting, not reported)


def max_speed(v: np.ndarray) -> float:
    """max |v| over the rows of v [m/s] (0 for none)."""
    return float(np.sqrt(np.max(np.einsum("ij,ij->i", v, v)))) if v.shape[0] else 0.0


@njit(cache=True)
def liquid_extremes(v, mu, rho, phase, start):
    """In one pass over the liquid particles: (largest speed of those with a neighbour, largest
    speed of the isolated ones, largest mu / rho, smallest rho), with 0, 0, 0, inf where there
    are none (no liquid: no capillary limit).  Isolated: an empty row of the CSR neighbour lists ``start`` (an empty ``start``: none
    is).  (No fastmath: a NaN is left to the step's checks, not reasoned away.)"""
    v2 = 0.0
    v2f = 0.0
    nu = 0.0
    rho_min = np.inf
    rows = start.shape[0] - 1
    for a in range(v.shape[0]):
        if phase[a] != LIQUID:
            continue
        q = v[a, 0] * v[a, 0] + v[a, 1] * v[a, 1] + v[a, 2] * v[a, 2]
        if a < rows and start[a + 1] == start[a]:
            v2f = max(v2f, q)
        else:
            v2 = max(v2, q)
        nu = max(nu, mu[a] / rho[a])
        rho_min = min(rho_min, rho[a])
    return math.sqrt(v2), math.sqrt(v2f), nu, rho_min


def limits(cfg, h: float, vmax: float, nu: float, rho_min: float, accel: float,
           gamma: float = 0.0, diffusivity: float = 0.0, vmax_free: float = 0.0) -> dict[str, float]:
    """All the time-step limits [s] for the liquid particles (inf where a limit does not apply);
    ``vmax`` = the largest speed of those with a neighbour, ``vmax_free`` of the isolated ones,
    ``nu`` the largest kinematic viscosity mu / rho [m^2/s] (0: none), ``rho_min`` the smallest
    density [kg/m^3] (:func:`liquid_extremes`)."""
    t = cfg.time
    out = {
        "cfl": t.cfl * h / vmax if vmax > 0 else math.inf,
        "ballistic": t.ballistic_number * h / vmax_free if vmax_free > 0 else math.inf,
        "force": t.force_number * math.sqrt(h / accel) if accel > 0 else math.inf,
        "viscous": t.viscous_number * h * h / nu if nu > 0 else math.inf,
        "capillary": (t.capillary_number * math.sqrt(rho_min * h ** 3 / (2 * math.pi * gamma))
                      if gamma > 0 and rho_min < math.inf else math.inf),
        "thermal": t.thermal_number * h * h / diffusivity if diffusivity > 0 else math.inf,
        "max": t.dt_max,
    }
    return out


def choose(lims: dict[str, float]) -> tuple[float, str]:
    name = min(lims, key=lims.get)
    return lims[name], name
