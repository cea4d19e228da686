"""Adaptive time step: the smallest of the advective (CFL), body-force, viscous, capillary and
thermal limits and dt_max.  Every limit is reported so the diagnostics show which one binds.

    dt_cfl       = C_cfl h / max|v|                                  (Courant)
    dt_force     = C_f sqrt(h / max|a|)                              (Monaghan 1992)
    dt_viscous   = C_v h^2 min(rho / mu)                             (Morris et al. 1997, eq. 23)
    dt_capillary = C_s sqrt(rho h^3 / (2 pi gamma))                  (Brackbill et al. 1992)
    dt_thermal   = C_t h^2 min(rho C / K)                            (explicit diffusion)
"""

from __future__ import annotations

import math

import numpy as np

LIMITS = ("cfl", "force", "viscous", "capillary", "thermal", "max")


def max_speed(v: np.ndarray) -> float:
    """max |v| over the rows of v [m/s] (0 for none)."""
    return float(np.sqrt(np.max(np.einsum("ij,ij->i", v, v)))) if v.shape[0] else 0.0


def limits(cfg, h: float, vmax: float, mu: np.ndarray, rho: np.ndarray, accel: float,
           gamma: float = 0.0, diffusivity: float = 0.0) -> dict[str, float]:
    """All the time-step limits [s] for the liquid particles (inf where a limit does not apply);
    ``vmax`` = their largest speed (:func:`max_speed`)."""
    t = cfg.time
    nu = float(np.max(mu / rho)) if mu.shape[0] else 0.0
    rho_min = float(rho.min()) if rho.shape[0] else 1.0
    out = {
        "cfl": t.cfl * h / vmax if vmax > 0 else math.inf,
        "force": t.force_number * math.sqrt(h / accel) if accel > 0 else math.inf,
        "viscous": t.viscous_number * h * h / nu if nu > 0 else math.inf,
        "capillary": t.capillary_number * math.sqrt(rho_min * h ** 3 / (2 * math.pi * gamma)) if gamma > 0 else math.inf,
        "thermal": t.thermal_number * h * h / diffusivity if diffusivity > 0 else math.inf,
        "max": t.dt_max,
    }
    return out


def choose(lims: dict[str, float]) -> tuple[float, str]:
    name = min(lims, key=lims.get)
    return lims[name], name
