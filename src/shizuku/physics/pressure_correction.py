"""Particle-density uniformisation: the paper's position-correction step (Shigeta et al., §2).

After the inertial move the summation density (eq. 1) is no longer uniform.  Positions are
corrected iteratively by the pressure-gradient term of eq. (2) times dt^2, driven by pressure
increments dp set from the density excess:

    dr_a = -dt^2 sum_b m_b (dp_a / rho_a^2 + dp_b / rho_b^2) grad_a W_ab            (eq. 2, 1st term)

until max |rho - rho0| / rho0 <= tolerance over the particles that are compressed or carry a
pressure.  The increments add up to the physical pressure P (the total shift is -dt^2 grad P /
rho: a projection step), which is what we output.  Free-surface particles, whose truncated
support gives rho < rho0, are never pulled together: P >= floor is enforced on the running sum,
so an expanded particle only ever loses pressure it had.  The floor is 0, except below a concave
surface with surface tension, where it is the local Laplace pressure gamma kappa < 0 (a liquid
sustains that much tension), see surface_tension.tension_floor.

Wall particles do not move.  Their pressure is extrapolated from the liquid around them
(Adami, Hu & Adams 2012, J. Comput. Phys. 231, 7057, eq. 27):

    p_w = (sum_f p_f W_wf + rho0 g . sum_f (r_w - r_f) W_wf) / sum_f W_wf ,

so a wall pushes back on a liquid particle with the pressure of the liquid nearby even where
that particle itself sits at the free surface with P = 0.

The increment is a relaxed Jacobi step on the linearised density response

    drho_a = -dt^2 dp_a D_a ,   D_a = (sum_b m_b grad W_ab) . G_a + (m_a / rho_a^2) sum_{b liquid} m_b |grad W_ab|^2,
    G_a = sum_b m_b c_b grad W_ab ,  c_b = 1/rho_a^2 (+ 1/rho0^2 for a wall neighbour),

so dp_a = omega (rho_a - rho0) / (dt^2 D_a).  Relaxed Jacobi converges only while
omega < 2 / lambda_max(D^-1 A); the diagonal misses more of the off-diagonal coupling the more
disordered the particles are, so the configured omega is a ceiling and the loop lowers it when
the max error stops improving (OMEGA_PATIENCE, OMEGA_BACKOFF).  The diagonal is formed in the
first sweep's density pass and kept while the particles have moved less than DIAG_MOVE h since
(it only scales the increments, so the fixed point is the same), and the later density passes
sum W alone; the shift pass reads dp/rho^2 per particle (:func:`shift_coefficients`) instead of
forming it per pair.  Every pass runs over an index list of the liquid particles (and of the
walls next to them), not over all particles skipping the walls: prange splits its range
statically, and where the liquid is a small contiguous part of a large wall set one thread would
otherwise do all the work.  Registered methods (METHODS):

* ``Ihmsen2014`` (``particle-diagonal``) — D_a per particle, the diagonal of the pressure
  Poisson matrix as in IISPH (Ihmsen et al. 2014, IEEE TVCG 20(3) 426, eq. 12);
* ``Solenthaler2009`` (``uniform-diagonal``) — one D for all, that of a full lattice at rest: the
  PCISPH factor (Solenthaler & Pajarola 2009, ACM TOG 28(3) 40, eq. 8); the paper's plain
  iteration with a fixed stiffness is of this kind.

Registered accelerations (ACCELERATIONS): ``none``, or ``Golub1961`` (``chebyshev``) — the
Chebyshev semi-iteration on the increments (:func:`chebyshev_increments`,
:func:`chebyshev_weight`) for an assumed spectral radius of the relaxed Jacobi iteration,
restarted where the max error rises: the same tolerance in fewer sweeps.

With the warm start each step is incremental (Goda 1979, J. Comput. Phys. 30, 76; as IISPH/DFSPH
warm-start): the predictor applies the previous step's pressure gradient together with the
external forces, at the step's start positions, and the iteration only finds the pressure
*increment*.  A steady pressure field (hydrostatics, a drop's Laplace pressure) then needs no
sweep, and the velocity is not loaded with the noise of re-solving it from zero every step.
Registered warm-start regions (WARM_START_REGIONS): ``all`` carries every liquid particle's P;
``interior`` restarts the free-surface particles and the liquid within one kernel support (2h)
of them from P = 0 each step (:func:`restart_near_surface`), the deeper liquid keeping its P
(no built-in case uses it).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit, prange

from ..kernels import dw_dr_shape, dw_over_r, separation, w
from ..neighbors import room_to_cut, trim_into
from ..records import Pairs
from ..registry import Registry
from ..state import LIQUID
from .density import density_at, neighbour_density
from .walls import extrapolate_from_liquid


class Solver(NamedTuple):
    """The position correction's settings for a run (built by :func:`solver_settings`)."""

    rho0: float              # rest density [kg/m^3]
    g: np.ndarray            # (3,) gravity [m/s^2] (the walls' extrapolated pressure)
    tol: float               # max |rho - rho0| / rho0 to converge
    max_iter: int            # sweeps per step at most
    particle_diagonal: bool  # D per particle (METHODS)
    d_uniform: float         # D of a full lattice at rest (:func:`lattice_diagonal`)
    warm_start: bool         # increments add to the previous step's P
    radius: float            # spectral radius the Chebyshev weights assume (0: plain Jacobi)
    diag_move: float         # the diagonal is formed again after this many h of movement
    trim_margin: float       # the sweeps run over lists cut to (2 + trim_margin) h


class Scratch(NamedTuple):
    """The correction's per-particle arrays, one meaning each (step.Workspace holds them)."""

    dp: np.ndarray       # (N,) pressure increment of the sweep [Pa]
    err: np.ndarray      # (N,) |rho - rho0| / rho0 where compressed or pressurised, else 0
    disp: np.ndarray     # (N, 3) displacement of the sweep [m]
    coef: np.ndarray     # (N,) dp / rho^2 (or P / rho^2 in the predictor) [m^6/(kg s^2)]
    diag: np.ndarray     # (N,) Jacobi diagonal D of the step
    prev: np.ndarray     # (N,) the previous sweep's increments (Chebyshev acceleration)
    p_floor: np.ndarray  # (N,) lower bound of P [Pa] (0, or gamma kappa < 0 below a concave surface)
    p_wall: np.ndarray   # (N,) the predictor's extrapolated wall pressure [Pa]


@njit(inline="always", fastmath=True, cache=True)
def pressure_coefficient(dp, rho):
    """dp / rho^2 of one particle: the pair factor of the pressure-gradient term of eq. (2) is
    (dp_a/rho_a^2 + dp_b/rho_b^2), the sum of the two particles' coefficients."""
    return dp / (rho * rho)


@njit(inline="always", fastmath=True, cache=True)
def density_row(x, m, P, K, liquid_w, a, inv_rho0_2, all_liquid):
    """Summation density rho_a (eq. 1) and the diagonal D_a of the linearised density response
    (module docstring) of liquid particle a, in one neighbour loop.  For D_a, wall neighbours are
    taken to carry dp_a (their extrapolated increment is dominated by the nearest liquid).
    ``liquid_w`` (walls.liquid_weight) splits m_b into its liquid and wall shares without a
    branch on the neighbour's phase, and the distance is not tested: W and its gradient are 0
    beyond the support by themselves (kernels.w).  ``all_liquid`` (a constant at each call, so
    that the compiled loop keeps one variant): every neighbour of a is liquid, so neither
    ``liquid_w`` is read nor the wall sums formed (the same D to round-off)."""
    start, nbr = P   # (locals: records.py)
    h, sigma, sigma_g, _, box = K
    rho_a = m[a] * w(0.0, h, sigma)
    gx = 0.0   # sum_b m_b grad W_ab, all neighbours
    gy = 0.0
    gz = 0.0
    wx = 0.0   # the same over wall (and solid) neighbours only
    wy = 0.0
    wz = 0.0
    g2 = 0.0   # sum over liquid neighbours of m_b |grad W_ab|^2
    for k in range(start[a], start[a + 1]):
        b = nbr[k]
        dx, dy, dz, r2 = separation(x, x, a, b, box)
        r = np.sqrt(r2)
        mb = m[b]
        if all_liquid:
            ml = mb
            mw = 0.0
        else:
            ml = mb * liquid_w[b]    # m_b if b is liquid, else 0
            mw = mb - ml             # m_b if b is a wall or solid particle, else 0
        rho_a += mb * w(r, h, sigma)
        f = dw_over_r(r, h, sigma_g)
        gx += mb * f * dx
        gy += mb * f * dy
        gz += mb * f * dz
        g2 += f * f * r2 * ml
        wx += mw * f * dx
        wy += mw * f * dy
        wz += mw * f * dz
    inv2 = 1.0 / (rho_a * rho_a)
    d = (gx * (gx * inv2 + wx * inv_rho0_2) + gy * (gy * inv2 + wy * inv_rho0_2)
         + gz * (gz * inv2 + wz * inv_rho0_2) + m[a] * inv2 * g2)
    return rho_a, d


@njit(inline="always", fastmath=True, cache=True)
def pressure_gradient_pair(c_a, c_b, m_b, f):
    """Factor g with m_b (P_a/rho_a^2 + P_b/rho_b^2) grad_a W_ab = g (x_a - x_b) for one pair, from
    the two coefficients c = P / rho^2 (:func:`pressure_coefficient`) and f = (dW/dr)/r: the
    pressure-gradient term of eq. (2), for increments (the correction) or the whole pressure (the
    predictor)."""
    return (c_a + c_b) * m_b * f


@njit(inline="always", cache=True)
def inactive(excess, p_a, floor):
    """A particle that is not compressed (rho <= rho0) and carries no pressure above its floor
    gets no increment: P >= floor, a truncated support never pulls particles together."""
    return excess <= 0.0 and p_a <= floor


@njit(inline="always", fastmath=True, cache=True)
def jacobi_increment(excess, p_a, floor, omega, dt2, d):
    """The relaxed Jacobi increment dp_a = omega (rho_a - rho0) / (dt^2 D_a) (module docstring),
    kept at P_a + dp_a >= floor: no attraction from a truncated support."""
    inc = omega * excess / (dt2 * d) if d > 0.0 else 0.0
    if p_a + inc < floor:
        inc = floor - p_a
    return inc


@njit(parallel=True, fastmath=True, cache=True)
def density_and_increment(F, P, S, K, sv, ws, dt2, omega, fresh):
    """Fused pass: summation density (eq. 1), convergence measure and Jacobi pressure increment
    of the liquid particles ``S.liquid`` (records.Fields, Pairs, Sets, Kernel; ``sv``:
    :class:`Solver`, ``ws``: :class:`Scratch`).

    With ``fresh`` the per-particle diagonal D_a is formed in the same neighbour loop and kept
    in ``ws.diag``; otherwise the kept one is used and the loop sums the density alone (within
    the iteration the particles move by a small fraction of dx, and D only scales the
    increment, so the fixed point rho = rho0 is unchanged).  The rows of the particles not
    ``S.beside_walls`` skip the liquid/wall split of :func:`density_row`.
    err_a = |rho_a - rho0| / rho0 where the particle is compressed or pressurised, else 0.  The
    pass runs over an index list, not over all particles skipping the walls, so that the threads
    share the work even where the liquid is a small, contiguous part of a large wall set."""
    rho0 = sv.rho0
    particle_diagonal = sv.particle_diagonal
    d_uniform = sv.d_uniform
    inv_rho0_2 = 1.0 / (rho0 * rho0)
    x = F.x   # (locals: records.py)
    m = F.m
    rho = F.rho
    p = F.p
    idx = S.liquid
    liquid_w = S.liquid_w
    beside_walls = S.beside_walls
    diag = ws.diag
    err = ws.err
    dp = ws.dp
    p_floor = ws.p_floor
    for i in prange(idx.shape[0]):
        a = idx[i]
        if not particle_diagonal:
            rho_a = density_at(x, m, P, K, a)
            d = d_uniform
        elif fresh:
            if beside_walls[a]:
                rho_a, d = density_row(x, m, P, K, liquid_w, a, inv_rho0_2, False)
            else:
                rho_a, d = density_row(x, m, P, K, liquid_w, a, inv_rho0_2, True)
            diag[a] = d
        else:
            rho_a = density_at(x, m, P, K, a)
            d = diag[a]
        rho[a] = rho_a
        excess = rho_a - rho0
        floor = p_floor[a]
        if inactive(excess, p[a], floor):
            err[a] = 0.0
            dp[a] = 0.0
            continue
        err[a] = abs(excess / rho0)
        dp[a] = jacobi_increment(excess, p[a], floor, omega, dt2, d)


@njit(cache=True)
def uniform_value(m):
    """m[0] where every entry of ``m`` equals it (and is > 0), else 0.0: the particles' common mass
    (geometry.build_state gives every particle rho0 dx^3), read once per pass by
    :func:`shift_vectors`."""
    if m.shape[0] == 0 or not m[0] > 0.0:
        return 0.0
    m0 = m[0]
    for a in range(1, m.shape[0]):
        if m[a] != m0:
            return 0.0
    return m0


@njit(inline="always", fastmath=True, cache=True)
def shift_sum(x, m, P, K, a, coef, equal_masses):
    """sum_b m_b (c_a + c_b) (dW/dr)/r (x_a - x_b) over the row of a (:func:`shift_vectors`);
    ``equal_masses`` (a constant in each compiled loop): the sum without m_b, which the caller
    multiplies by the common mass."""
    start, nbr = P   # (locals: records.py)
    h, _, sigma_g, _, box = K
    sx = 0.0
    sy = 0.0
    sz = 0.0
    ca = coef[a]
    for k in range(start[a], start[a + 1]):
        b = nbr[k]
        dx, dy, dz, r2 = separation(x, x, a, b, box)
        mb = 1.0 if equal_masses else m[b]
        c = pressure_gradient_pair(ca, coef[b], mb, dw_over_r(np.sqrt(r2), h, sigma_g))
        sx += c * dx
        sy += c * dy
        sz += c * dz
    return sx, sy, sz


def _shift_pass(equal_masses: bool):
    """The parallel loop of :func:`shift_vectors` for one variant: ``equal_masses`` does not
    gather m_b but multiplies each row's sum by the common mass ``scale`` (-dt^2 m), the other
    takes ``scale`` = -dt^2.  One compiled loop per variant, as a choice per row inside one loop
    keeps the pair loop from vectorising."""

    @njit(parallel=True, fastmath=True, cache=True)
    def run(F, P, K, idx, scale, coef, out):
        x = F.x   # (locals: records.py)
        m = F.m
        for i in prange(idx.shape[0]):
            a = idx[i]
            sx, sy, sz = shift_sum(x, m, P, K, a, coef, equal_masses)
            out[a, 0] = scale * sx
            out[a, 1] = scale * sy
            out[a, 2] = scale * sz

    return run


_shift_equal_masses = _shift_pass(True)
_shift_any_masses = _shift_pass(False)


@njit(cache=True)
def shift_vectors(F, P, K, idx, dt2, coef, out):
    """out_a = -dt^2 sum_b m_b (c_a + c_b) grad_a W_ab  for the particles ``idx``, with
    c = dp / rho^2 per particle (:func:`shift_coefficients`): the eq. (2) pressure-gradient
    term, 1st term, with the pair factor (dp_a/rho_a^2 + dp_b/rho_b^2)
    (:func:`pressure_coefficient`).  (No test of the distance: the gradient is 0 beyond the
    support, kernels.dw_over_r.)  Where every particle has the same mass (:func:`uniform_value`;
    every case built by geometry.build_state) the loop does not gather m_b."""
    mu = uniform_value(F.m)
    if mu > 0.0:
        _shift_equal_masses(F, P, K, idx, -dt2 * mu, coef, out)
    else:
        _shift_any_masses(F, P, K, idx, -dt2, coef, out)


@njit(parallel=True, fastmath=True, cache=True)
def shift_coefficients(F, S, rho0, dp, coef):
    """coef_a = dp_a / rho_a^2 for the liquid ``S.liquid`` and dp_w / rho0^2 for the walls
    ``S.near_walls`` (their own sums are not kept: density.neighbour_density), once per sweep
    instead of per pair."""
    idx = S.liquid   # (locals: records.py)
    widx = S.near_walls
    rho = F.rho
    phase = F.phase
    for i in prange(idx.shape[0]):
        a = idx[i]
        coef[a] = pressure_coefficient(dp[a], rho[a])
    for i in prange(widx.shape[0]):
        a = widx[i]
        coef[a] = pressure_coefficient(dp[a], neighbour_density(rho, phase, a, rho0))


@njit(parallel=True, fastmath=True, cache=True)
def shift(F, P, S, K, rho0, dt2, ws):
    """ws.disp = the shift of :func:`shift_vectors` for the increments ws.dp;  P_a += dp_a on the
    liquid particles ``S.liquid``."""
    idx = S.liquid
    p = F.p
    dp = ws.dp
    shift_coefficients(F, S, rho0, dp, ws.coef)
    shift_vectors(F, P, K, idx, dt2, ws.coef, ws.disp)
    for i in prange(idx.shape[0]):
        p[idx[i]] += dp[idx[i]]


@njit(cache=True)
def wall_increment(x, P, S, K, body, dp, p):
    """Extrapolated wall pressure increment (Adami et al. 2012, eq. 27) for the wall particles
    ``S.near_walls`` (those with liquid nearby); ``body`` = rho0 g where the body-force term
    enters (once, with the whole pressure), else 0.  P_w += dp_w."""
    d2 = dp.reshape((dp.shape[0], 1))
    extrapolate_from_liquid(x, P, S, K, d2, body, d2)
    widx = S.near_walls
    for i in range(widx.shape[0]):
        p[widx[i]] += dp[widx[i]]


@njit(parallel=True, fastmath=True, cache=True)
def apply_shift(x, idx, s):
    """x_a += s_a for the particles ``idx``."""
    for i in prange(idx.shape[0]):
        a = idx[i]
        x[a, 0] += s[a, 0]
        x[a, 1] += s[a, 1]
        x[a, 2] += s[a, 2]


@njit(parallel=True, fastmath=True, cache=True)
def chebyshev_increments(F, idx, ws, rho0, om):
    """dp_a <- om dp_a + (om - 1) prev_a, kept at P_a + dp_a >= floor_a;  prev_a <- dp_a, for the
    liquid particles ``idx`` (om = 1: the plain relaxed Jacobi increment, only kept in ``prev``).
    An :func:`inactive` particle keeps its increment 0 (and no momentum), as without acceleration.

    The Chebyshev semi-iterative step (Golub & Varga 1961, Numer. Math. 3, 147; applied to
    position-based dynamics by Wang 2015, ACM TOG 34(6) 246, eq. 11) in increments:
    x_{k+1} = om_{k+1} (x_k + dx_k - x_{k-1}) + x_{k-1}, x = P (the positions move by the shift of
    the increment, which is linear in it).  :func:`chebyshev_weight` gives om."""
    dp = ws.dp   # (written; one a statement: records.py)
    prev = ws.prev
    _, _, _, rho, p, _, _ = F   # (read only)
    p_floor = ws.p_floor
    for i in prange(idx.shape[0]):
        a = idx[i]
        if om == 1.0 or inactive(rho[a] - rho0, p[a], p_floor[a]):
            d = dp[a]
        else:
            d = om * dp[a] + (om - 1.0) * prev[a]
            if p[a] + d < p_floor[a]:   # the pressure floor, as for the plain increment
                d = p_floor[a] - p[a]
        dp[a] = d
        prev[a] = d


@njit(inline="always", cache=True)
def chebyshev_weight(k, radius, om):
    """The Chebyshev weight om of accelerated sweep ``k`` (counted from 0 where the acceleration
    starts; ``om``: the previous sweep's) for an iteration whose error contracts by ``radius``
    (its spectral radius) per sweep: om_0 = 1, om_1 = 2 / (2 - radius^2),
    om_{k+1} = 4 / (4 - radius^2 om_k) (Wang 2015, eq. 12; radius 0: no acceleration)."""
    if k <= 0 or radius <= 0.0:
        return 1.0
    if k == 1:
        return 2.0 / (2.0 - radius * radius)
    return 4.0 / (4.0 - radius * radius * om)


# divergence safeguard of the Jacobi iteration (correction_loop)
OMEGA_PATIENCE = 3    # sweeps without a new lowest max error before omega is lowered
OMEGA_BACKOFF = 0.7   # factor omega is lowered by
OMEGA_MIN = 0.05      # and never goes below this
OMEGA_RECOVER = 1.003 # per step, the next step's start relaxation regrows by this factor (step.advance)
DIAG_MOVE = 0.02      # the Jacobi diagonal is formed again once the particles moved this many h since
TRIM_MARGIN = 0.05    # the sweeps run over lists cut to (2 + TRIM_MARGIN) h, cut again once the particles moved half that
CHEBYSHEV_DELAY = 1   # plain sweeps before the Chebyshev acceleration starts (after a lowered omega, too)


@njit(parallel=True, fastmath=True, cache=True)
def scale_increments(dp, f):
    for a in prange(dp.shape[0]):
        dp[a] *= f


@njit(cache=True)
def max_norm(s, idx):
    """max |s_a| over the particles idx."""
    e = 0.0
    for i in range(idx.shape[0]):
        a = idx[i]
        q = s[a, 0] * s[a, 0] + s[a, 1] * s[a, 1] + s[a, 2] * s[a, 2]
        if q > e:
            e = q
    return np.sqrt(e)


@njit(cache=True)
def _max_over(err, idx):
    e = 0.0
    for i in range(idx.shape[0]):
        if err[idx[i]] > e:
            e = err[idx[i]]
    return e


@njit(cache=True)
def correction_loop(F, full, cut, S, K, sv, ws, dt, omega, drift0):
    """The whole iteration, compiled (no Python inside the loop).

    ``F``, ``S``, ``K``: records.Fields, Sets, Kernel; ``sv``: :class:`Solver`; ``ws``:
    :class:`Scratch`.  With ``sv.warm_start`` the increments add to the pressure already in
    ``F.p`` (the previous step's P, whose gradient the predictor has applied: see
    :func:`pressure_predictor`); otherwise P starts from zero.  ``omega`` is the relaxation to
    start from; it is lowered (by OMEGA_BACKOFF) whenever the max error has not improved for
    OMEGA_PATIENCE sweeps.  The Jacobi diagonal is formed again once the particles have moved
    ``sv.diag_move`` h since it was formed.  With ``sv.radius`` > 0 the sweeps are Chebyshev
    accelerated; the weights start over (a plain sweep, then :func:`chebyshev_weight` from 1)
    after CHEBYSHEV_DELAY plain sweeps, after a lowered omega, and wherever the max error rose
    since the previous sweep.

    The passes run over the lists cut to (2 + ``sv.trim_margin``) h (neighbors.trim_into; 0:
    over ``full`` as given): ``cut``, cut so by the caller at positions the particles have
    moved at most ``drift0`` from since (inf: not cut, ``cut`` being arrays as large as
    ``full`` to cut into; they are then cut after the first sweep, as a step that converges in
    one does not repay the cut), and cut again from the ``full`` records.Pairs, into the same
    arrays, once the particles may have moved trim_margin h / 2 since: no pair within 2h is
    then missing, so the sums have the same terms.

    Returns (sweeps, max density error, converged, the relaxation reached, the lists the last
    density pass ran over, the largest move of a particle since they were cut): they hold every
    pair within 2h at the returned positions while twice that move is below ``trim_margin`` h.
    On return ``F.rho`` is the summation density at the corrected positions and ``F.p`` the
    pressure P."""
    h = K.h
    x = F.x
    idx = S.liquid
    dt2 = dt * dt
    sweeps = 0
    trim_margin = sv.trim_margin
    trim = trim_margin > 0.0
    r_trim = (2.0 + trim_margin) * h
    lists = full
    cutting = trim and drift0 < np.inf
    drift = drift0 if cutting else 0.0   # largest move of a particle since the lists were cut (bound)
    if cutting:
        lists = cut
        if 2.0 * drift >= trim_margin * h:
            trim_into(x, full.start, full.nbr, r_trim, K.box, cut.start, cut.nbr)
            drift = 0.0
    if not sv.warm_start:
        F.p[:] = 0.0
    body = sv.rho0 * sv.g
    no_body = np.zeros(3)
    emax = 0.0
    w = omega
    best = np.inf
    stalled = 0
    moved = 0.0
    k0 = CHEBYSHEV_DELAY   # the sweep the acceleration starts from
    om = 1.0
    last = np.inf          # the previous sweep's max error
    while True:
        # the diagonal is formed on the first sweep and again once the particles have moved by
        # diag_move h since (a lagged diagonal only scales the increments: the fixed point is the same)
        fresh = sweeps == 0 or moved > sv.diag_move * h
        if fresh:
            moved = 0.0
        density_and_increment(F, lists, S, K, sv, ws, dt2, w, fresh)
        emax = _max_over(ws.err, idx)
        if emax <= sv.tol or sweeps >= sv.max_iter:
            break
        if emax < best:
            best = emax
            stalled = 0
        else:
            stalled += 1
        if stalled >= OMEGA_PATIENCE and w > OMEGA_MIN:
            # no progress for OMEGA_PATIENCE sweeps: omega is above the stability limit of the
            # Jacobi iteration here (the diagonal misses the off-diagonal coupling of a
            # disordered neighbourhood), so a local mode grows; relax less from now on
            w_new = max(w * OMEGA_BACKOFF, OMEGA_MIN)
            scale_increments(ws.dp, w_new / w)
            w = w_new
            stalled = 0
            k0 = sweeps + 1 + CHEBYSHEV_DELAY   # and the acceleration starts over
        if emax > last:
            # adaptive restart (O'Donoghue & Candes 2015, Found. Comput. Math. 15, 715): the max
            # error rose, so the momentum carries an overshoot (typically a large first increment
            # that resolved a compressed contact: re-applied at om - 1 it compresses the contact
            # again); this sweep's increment is the plain one and the weights start over
            k0 = sweeps + CHEBYSHEV_DELAY
        last = emax
        if sv.radius > 0.0:
            om = chebyshev_weight(sweeps - k0 + 1, sv.radius, om)
            chebyshev_increments(F, idx, ws, sv.rho0, om)
        wall_increment(x, lists, S, K, body if ((not sv.warm_start) and sweeps == 0) else no_body, ws.dp, F.p)
        shift(F, lists, S, K, sv.rho0, dt2, ws)
        apply_shift(x, idx, ws.disp)
        step_max = max_norm(ws.disp, idx)
        moved += step_max
        drift += step_max
        # cut after the first sweep unless cut already, and again once a pair may have closed in
        # by the margin
        if trim and (not cutting or 2.0 * drift >= trim_margin * h):
            trim_into(x, full.start, full.nbr, r_trim, K.box, cut.start, cut.nbr)
            lists = cut
            cutting = True
            drift = 0.0
        sweeps += 1
    return sweeps, emax, emax <= sv.tol, w, lists, drift


@njit(cache=True)
def predictor_coefficients(F, P, S, K, sv, ws):
    """The per-particle part of the predictor (:func:`pressure_predictor`): the walls
    ``S.near_walls`` take the pressure extrapolated from the liquid's P (eq. 27 of Adami et al.
    2012, clamped at >= 0, into ``F.p``), and ``ws.coef`` = P / rho^2 for the liquid and those
    walls (:func:`shift_coefficients`).  ``ws.dp`` and ``ws.p_wall`` are used as work arrays."""
    phase = F.phase
    p = F.p
    dp = ws.dp
    pw = ws.p_wall
    n = F.x.shape[0]
    for a in range(n):
        dp[a] = p[a] if phase[a] == LIQUID else 0.0
        pw[a] = 0.0
    wall_increment(F.x, P, S, K, sv.rho0 * sv.g, dp, pw)
    for a in range(n):
        if phase[a] != LIQUID:
            if dp[a] < 0.0:
                dp[a] = 0.0
            p[a] = dp[a]
    shift_coefficients(F, S, sv.rho0, dp, ws.coef)


@njit(parallel=True, fastmath=True, cache=True)
def add_pressure_velocity(v, idx, grad_sum, dt):
    """v_a -= dt grad_sum_a for the liquid ``idx``, grad_sum_a = sum_b m_b (P_a/rho_a^2 +
    P_b/rho_b^2) grad_a W_ab (the predictor's velocity, formed in the free-surface detection's
    pass where that runs: surface.renormalisation)."""
    for i in prange(idx.shape[0]):
        a = idx[i]
        for k in range(3):
            v[a, k] -= dt * grad_sum[a, k]


@njit(cache=True)
def pressure_predictor(F, P, S, K, sv, ws, dt, work):
    """v += -dt sum_b m_b (P_a/rho_a^2 + P_b/rho_b^2) grad_a W_ab  with the previous step's P
    (walls extrapolated, eq. 27 of Adami et al. 2012, clamped at >= 0), at the start positions,
    for the liquid particles ``S.liquid``; ``work``: (N, 3).  Where the free-surface detection
    runs at the same positions, step.advance calls :func:`predictor_coefficients`, has the
    detection's pass form the sum, and applies it with :func:`add_pressure_velocity` instead
    (one pass fewer)."""
    predictor_coefficients(F, P, S, K, sv, ws)
    idx = S.liquid
    shift_vectors(F, P, K, idx, dt, ws.coef, work)
    v = F.v
    for i in range(idx.shape[0]):
        a = idx[i]
        for k in range(3):
            v[a, k] += work[a, k]


def lattice_diagonal(h: float, dx: float, sigma_g: float, m: float, rho0: float) -> float:
    """D of a particle in a full lattice at rest (PCISPH's delta^-1 up to dt^2):
    (m / rho0^2) sum_b m |grad W_ab|^2 (the sum of grad W vanishes there)."""
    n = int(np.ceil(2 * h / dx)) + 1
    g = np.arange(-n, n + 1, dtype=float) * dx
    X, Y, Z = np.meshgrid(g, g, g, indexing="ij")
    r = np.sqrt(X ** 2 + Y ** 2 + Z ** 2).ravel()
    r = r[(r > 0) & (r < 2 * h)]
    q = r / h
    dwdr = sigma_g * dw_dr_shape(q, h)
    return float(m / rho0 ** 2 * np.sum(m * dwdr ** 2))


# registry: method -> whether the diagonal is per particle (Ihmsen et al. 2014, IISPH) or one for
# all (Solenthaler & Pajarola 2009, PCISPH)
METHODS = Registry("position-correction method", {"Ihmsen2014": True, "Solenthaler2009": False},
                   aliases={"particle-diagonal": "Ihmsen2014", "uniform-diagonal": "Solenthaler2009"})

# registry: acceleration -> whether the sweeps are Chebyshev-accelerated (chebyshev_increments;
# Golub & Varga 1961)
ACCELERATIONS = Registry("position-correction acceleration", {"Golub1961": True, "none": False},
                         aliases={"chebyshev": "Golub1961"})

# registry: warm-start region -> the deepest surface.surface_band value whose pressure restarts
# from zero each step (restart_near_surface), or None: every particle carries its P
WARM_START_REGIONS = Registry("warm-start region", {"all": None, "interior": 1})

# how the pressure is found: this module's iteration (the paper's), or one Poisson solve a step
# (projection.py)
SCHEMES = Registry("pressure scheme", {"position-correction": "correction", "Asai2012": "projection"},
                   aliases={"projection": "Asai2012"})


def restart_depth(region: str):
    """The band depth that :func:`restart_near_surface` clears for the registered ``region``."""
    return WARM_START_REGIONS[region]


def solver_settings(method: str, acceleration: str, *, rho0: float, g, tol: float, max_iter: int, d_uniform: float,
                    warm_start: bool, spectral_radius: float = 0.0) -> Solver:
    """The :class:`Solver` record of the registered ``method`` (METHODS) and ``acceleration``
    (ACCELERATIONS, with the Chebyshev weights' ``spectral_radius``)."""
    particle_diagonal = METHODS[method]
    accelerated = ACCELERATIONS[acceleration]
    return Solver(float(rho0), np.asarray(g, np.float64), float(tol), int(max_iter), bool(particle_diagonal),
                  float(d_uniform), bool(warm_start), float(spectral_radius) if accelerated else 0.0,
                  DIAG_MOVE, TRIM_MARGIN)


@njit(parallel=True, cache=True)
def restart_near_surface(p, idx, band, depth):
    """P_a = 0 for the liquid particles ``idx`` within ``depth`` kernel supports of the free
    surface (band_a <= depth, surface.surface_band): with the warm start, their correction starts
    from zero, as the paper's non-incremental scheme does everywhere (SPEC §1, step 3), while the
    deeper liquid carries its pressure (the ``interior`` warm-start region, WARM_START_REGIONS)."""
    for i in prange(idx.shape[0]):
        a = idx[i]
        if band[a] <= depth:
            p[a] = 0.0


def correct_positions(F, full, S, K, sv, ws, dt, omega, cut=None, drift=np.inf):
    """The position correction of one step (:func:`correction_loop`) from the full neighbour
    lists ``full`` (records.Pairs).  ``cut``: those lists cut to (2 + TRIM_MARGIN) h (a
    records.Pairs whose arrays are as large as ``full``'s: the correction cuts again into them,
    neighbors.trim_into) at positions the particles have moved at most ``drift`` [m] from since,
    or None.  Returns (sweeps, max density error, converged, the relaxation reached, the lists the
    last sweep ran over, the bound on the move since their cut [m]), for a pass that follows at
    these positions."""
    if cut is None:
        cut, drift = Pairs(*room_to_cut(full.start, full.nbr)), np.inf
    sweeps, err, ok, w_reached, lists, moved = correction_loop(F, full, cut, S, K, sv, ws, float(dt), float(omega),
                                                               float(drift))
    return int(sweeps), float(err), bool(ok), float(w_reached), lists, float(moved)
