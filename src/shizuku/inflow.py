"""Inlets and outlets: liquid that enters and leaves a run ([[inlet]], [[outlet]]).

An inlet is an opening, a disc or a rectangle, in a plane through ``center`` with the unit normal
n (the direction of the inflow).  Behind it (axial distance d = (x - c).n < 0) lies a *buffer*:
``layers`` layers of liquid particles at the lattice spacing dx, each layer the same pattern of
points over the opening, held kinematically (their ``held`` array names the inlet): after every step a held particle is put where the
inflow takes it, x = x_before + U n dt, with v = U n and the inlet's temperature (the inflow's
velocity and temperature as Dirichlet conditions).  The buffer gives the liquid in front of the
opening a full kernel support, as the inflow buffers of Vacondio et al. (2012) and Tafuni et al.
(2018, DualSPHysics) do.  A held particle whose d reaches 0 is released into the run as ordinary
liquid (held = -1).  Liquid that flows back into the buffer's space (behind the opening, over it)
is carried out again with the buffer, flagged held = -2 - k so that it is not counted as inflow
a second time: the buffer is a moving piston, not a sieve; a new layer is made at the back of the buffer each time the buffer has moved on by dx,
so the pattern stays a lattice along n.  After ``stop_time`` the buffer stays where it is, held at
rest: a closed valve.

Layer j of an inlet sits at d_j(t) = -(j + 1/2) dx + U tau(t), tau = min(max(t, start), stop) -
start, from the start of the run; it crosses the opening at U tau = (j + 1/2) dx.  The liquid
released by time t is therefore floor(U tau / dx + 1/2) layers of N particles of mass rho0 dx^3,
against the nominal rho0 U A tau: the pattern holds N = round(A / dx^2) points (A = pi R^2 or a b),
and the two differ by at most half a layer and the rounding of N.

An outlet is a box: liquid that enters it is removed and counted (summary ``outlet_mass``),
apart from the particles lost from the domain (``particles_removed``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .state import LIQUID

GOLDEN_ANGLE = math.pi * (3.0 - math.sqrt(5.0))


def in_plane_axes(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(u, w): unit vectors spanning the plane normal to the unit vector ``n``; u = z x n
    (x x n where n is along z), normalised, and w = n x u."""
    a = np.array([0.0, 0.0, 1.0]) if abs(n[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    u = np.cross(a, n)
    u /= np.linalg.norm(u)
    return u, np.cross(n, u)


def disc_pattern(radius: float, dx: float) -> np.ndarray:
    """(N, 2) points over a disc of ``radius`` with N = round(pi R^2 / dx^2), one per dx^2 of area:
    Vogel's spiral r_k = R sqrt((k + 1/2) / N), phi_k = k * (the golden angle) (Vogel 1979), whose
    points are spaced nearly evenly at about dx, the outermost within dx / 2 of the rim."""
    n = max(1, int(round(math.pi * radius ** 2 / dx ** 2)))
    k = np.arange(n)
    r = radius * np.sqrt((k + 0.5) / n)
    phi = k * GOLDEN_ANGLE
    return np.column_stack([r * np.cos(phi), r * np.sin(phi)])


def rectangle_pattern(a: float, b: float, dx: float) -> np.ndarray:
    """(N, 2) cell centres of a lattice of round(a/dx) x round(b/dx) cells over a rectangle of
    sides a, b centred on the origin (the cells stretched by less than dx/2 to fit it)."""
    na, nb = max(1, int(round(a / dx))), max(1, int(round(b / dx)))
    ua = (np.arange(na) + 0.5) * (a / na) - 0.5 * a
    wb = (np.arange(nb) + 0.5) * (b / nb) - 0.5 * b
    g = np.stack(np.meshgrid(ua, wb, indexing="ij"), axis=-1)
    return g.reshape(-1, 2)


@dataclass
class Inlet:
    """One [[inlet]] in the form the run uses (SI units)."""

    c: np.ndarray          # (3,) centre of the opening [m]
    n: np.ndarray          # (3,) unit normal, the inflow's direction
    u: np.ndarray          # (3,) in-plane axes
    w: np.ndarray
    pattern: np.ndarray    # (N, 2) in-plane offsets of one layer [m]
    speed: float           # U [m/s]
    area: float            # A of the opening [m^2]
    start: float           # [s]
    stop: float            # [s] (inf = never)
    layers: int            # buffer layers
    dx: float              # [m]
    T: float               # inflow temperature [degC]
    tag: int
    index: int             # its place in cfg.inlet (the particles' ``held`` value)
    disc: bool

    @classmethod
    def from_section(cls, sec, dx: float, h: float, fluid_T: float, index: int = 0) -> "Inlet":
        n = np.asarray(sec.normal, float)
        n = n / np.linalg.norm(n)
        u, w = in_plane_axes(n)
        if sec.shape == "disc":
            pattern, area = disc_pattern(sec.radius, dx), math.pi * sec.radius ** 2
        else:
            a, b = sec.size
            pattern, area = rectangle_pattern(a, b, dx), a * b
        layers = sec.buffer_layers or int(math.ceil(2.0 * h / dx - 1e-9)) + 1
        return cls(np.asarray(sec.center, float), n, u, w, pattern, float(sec.speed), float(area),
                   float(sec.start_time), math.inf if sec.stop_time is None else float(sec.stop_time), layers,
                   dx, fluid_T if sec.temperature_C is None else float(sec.temperature_C), int(sec.tag), index,
                   sec.shape == "disc")

    # -- where the layers are --------------------------------------------------------------
    def tau(self, t: float) -> float:
        """Time the inflow has run by ``t`` [s]: min(max(t, start), stop) - start."""
        return min(max(t, self.start), self.stop) - self.start

    def layer_offset(self, j: int, t: float) -> float:
        """d_j(t) = -(j + 1/2) dx + U tau(t): the axial position of layer j at time t [m]."""
        return -(j + 0.5) * self.dx + self.speed * self.tau(t)

    def layer_points(self, d: float) -> np.ndarray:
        """(N, 3) positions of one layer at axial distance ``d`` from the opening [m]."""
        p = self.pattern
        return self.c + d * self.n + p[:, :1] * self.u + p[:, 1:] * self.w

    def nominal_mass(self, rho0: float, t: float) -> float:
        """rho0 U A tau(t): the mass the inflow brings by ``t`` [kg]."""
        return rho0 * self.speed * self.area * self.tau(t)

    def open_at(self, t: float) -> bool:
        return self.start <= t < self.stop

    def velocity(self, t: float) -> np.ndarray:
        """(3,) velocity of the held buffer at ``t``: U n while the inflow runs, else 0."""
        return self.speed * self.n if self.open_at(t) else np.zeros(3)

    def behind(self, x: np.ndarray, phase: np.ndarray) -> np.ndarray:
        """Rows of the liquid in the buffer's space: behind the opening (-(layers + 1/2) dx <= d < 0)
        and over it (laterally within its outline plus dx/2)."""
        r = x - self.c
        d = r @ self.n
        rows = np.flatnonzero((d < 0.0) & (d >= -(self.layers + 0.5) * self.dx) & (phase == LIQUID))
        if rows.size == 0:
            return rows
        a, b = r[rows] @ self.u, r[rows] @ self.w
        half = np.abs(self.pattern).max(axis=0) + 0.5 * self.dx
        if self.disc:
            inside = a * a + b * b <= float(half.max()) ** 2
        else:
            inside = (np.abs(a) <= half[0]) & (np.abs(b) <= half[1])
        return rows[inside]

    def buffer_extent(self) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi) of the buffer at its start, the opening included [m]."""
        pts = np.concatenate([self.layer_points(0.0), self.layer_points(-self.layers * self.dx)])
        return pts.min(axis=0), pts.max(axis=0)


def make(cfg) -> list[Inlet]:
    """The case's [[inlet]] tables as :class:`Inlet` records."""
    return [Inlet.from_section(sec, cfg.numerics.dx, cfg.h, cfg.fluid.temperature_C, k) for k, sec in enumerate(cfg.inlet)]


def initial_layers(inlet: Inlet) -> list[tuple[int, np.ndarray]]:
    """(j, positions) of the layers an inlet holds at t = 0: j = 0 .. layers - 1."""
    return [(j, inlet.layer_points(inlet.layer_offset(j, 0.0))) for j in range(inlet.layers)]


def due_layers(inlet: Inlet, made: int, t: float) -> list[tuple[int, np.ndarray]]:
    """The layers to make at ``t`` after ``made`` have been: layer j is made once it would stand
    at the back of the buffer, d_j(t) >= -(layers - 1/2) dx, while the inflow runs."""
    out = []
    if t >= inlet.stop:
        return out
    back = -(inlet.layers - 0.5) * inlet.dx - 1e-9 * inlet.dx
    j = made
    while inlet.layer_offset(j, t) >= back:
        out.append((j, inlet.layer_points(inlet.layer_offset(j, t))))
        j += 1
    return out


def in_outlets(outlets, x: np.ndarray, phase: np.ndarray) -> np.ndarray:
    """Rows of the liquid particles inside any [[outlet]] box."""
    hit = np.zeros(x.shape[0], bool)
    for o in outlets:
        hit |= np.all((x >= np.asarray(o.lo)) & (x <= np.asarray(o.hi)), axis=1)
    return np.flatnonzero(hit & (phase == LIQUID))
