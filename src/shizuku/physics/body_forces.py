"""External accelerations F_a / rho_a of eq. (2) and the inertial move of the fractional step."""

from __future__ import annotations

from numba import njit, prange

from ..state import LIQUID


@njit(parallel=True, fastmath=True, cache=True)
def inertial_move(x, v, phase, g, dt):
    """v* = v + dt g ;  r* = r + dt v*   for liquid particles (SPEC §1, step 1)."""
    for a in prange(x.shape[0]):
        if phase[a] != LIQUID:
            continue
        for k in range(3):
            v[a, k] += dt * g[k]
            x[a, k] += dt * v[a, k]
