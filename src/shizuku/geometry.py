"""Initial particle sets on cell-centred cubic lattices (points offset dx/2 from cell corners).

Liquid bodies: boxes and spheres.  Walls: containers (boxes with optional open faces and a
removable gate) and inclined planes, ``layers`` particles thick so that the kernel support of
a liquid particle next to a wall is full.  Each wall also answers ``inside(points)`` — whether a
point lies in the solid region the wall particles represent — for the wall-crossing check.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from . import config as C
from . import inflow
from .errors import CaseError
from .physics import phase_change
from .state import LIQUID, SOLID, WALL, ParticleState


def lattice_box(lo, hi, dx: float) -> np.ndarray:
    """Cell centres lo + (i + 1/2) dx filling the box [lo, hi] (whole cells only)."""
    lo = np.asarray(lo, float)
    hi = np.asarray(hi, float)
    n = np.floor((hi - lo) / dx + 1e-6).astype(int)
    if np.any(n <= 0):
        return np.zeros((0, 3))
    axes = [lo[k] + (np.arange(n[k]) + 0.5) * dx for k in range(3)]
    X, Y, Z = np.meshgrid(*axes, indexing="ij")
    return np.column_stack([X.ravel(), Y.ravel(), Z.ravel()])


def lattice_sphere(center, radius: float, dx: float) -> np.ndarray:
    """Lattice points centre + (i + 1/2) dx strictly inside the sphere.

    For radius 1.0 mm and dx 0.1 mm this gives exactly 4224 points (SPEC §2)."""
    c = np.asarray(center, float)
    n = int(math.ceil(radius / dx)) + 1
    g = (np.arange(-n, n) + 0.5) * dx
    X, Y, Z = np.meshgrid(g, g, g, indexing="ij")
    pts = np.column_stack([X.ravel(), Y.ravel(), Z.ravel()])
    return pts[np.einsum("ij,ij->i", pts, pts) < radius * radius] + c


def conform_sphere(x: np.ndarray, center, radius: float, dx: float) -> np.ndarray:
    """Move the points within dx of the sphere's surface radially onto r = radius - dx/2, where a
    cell-centred particle's centre sits below a flat face; the others are left alone."""
    c = np.asarray(center, float)
    d = x - c
    r = np.sqrt(np.einsum("ij,ij->i", d, d))
    shell = r > radius - dx
    out = x.copy()
    out[shell] = c + d[shell] * ((radius - 0.5 * dx) / r[shell])[:, None]
    return out


class Tilt:
    """World <-> local frame of a box tilted about the y axis through a pivot (config.tilt_matrix)."""

    def __init__(self, deg: float, pivot):
        self.R = C.tilt_matrix(deg)
        self.pivot = np.asarray(pivot, float)
        self.identity = deg == 0.0

    def world(self, p: np.ndarray) -> np.ndarray:
        return p if self.identity else self.pivot + (p - self.pivot) @ self.R.T

    def local(self, x: np.ndarray) -> np.ndarray:
        return x if self.identity else self.pivot + (x - self.pivot) @ self.R


def plane_exits(p: np.ndarray, planes) -> tuple[np.ndarray, np.ndarray]:
    """Exit candidates of points ``p`` (m, 3) inside a solid region bounded by axis-aligned
    planes: for each (axis k, value) in ``planes`` the point moved onto that plane along k.
    Returns (candidates (K, m, 3), distances (K, m))."""
    cands = np.repeat(p[None], len(planes), axis=0)
    dist = np.empty((len(planes), p.shape[0]))
    for i, (k, value) in enumerate(planes):
        cands[i, :, k] = value
        dist[i] = np.abs(value - p[:, k])
    return cands, dist


def push_out_of_walls(walls, x: np.ndarray, t: float) -> int:
    """The non-penetration guard: move every point of ``x`` that lies inside a wall's solid region
    to its nearest exit that lies in no wall (in place; a closest-point projection onto the free
    space).  Each wall a point is in offers its exits (``exits``: through each of its faces, and for
    a container into its inside); the nearest one inside none of ``walls`` is taken.  So a point
    leaves by the face it came through unless another wall closes that face: where the tank's side
    wall stands on the slope's top edge a point can be in both, and the tank's own nearest free exit
    is across its wall (1.5 mm, measured on the film) while the slope's surface is 0.04 mm away.
    A last resort after the velocity update (:func:`stop_into_walls` takes the velocity into the
    wall); returns the number of points moved."""
    inside = np.stack([w.inside(x, t) for w in walls]) if walls else np.zeros((0, x.shape[0]), bool)
    bad = np.flatnonzero(inside.any(axis=0))
    if bad.size == 0:
        return 0
    cands, dists = [], []
    for w, ins in zip(walls, inside[:, bad]):
        if ins.any():
            c, d = w.exits(x[bad])
            d[:, ~ins] = np.inf            # a wall offers exits only to the points it holds
            cands.append(c)
            dists.append(d)
    cands, dist = np.concatenate(cands), np.concatenate(dists)
    order = np.argsort(dist, axis=0)
    cols = np.arange(bad.size)
    chosen = order[0].copy()               # the nearest, should no exit be free of every wall
    open_ = np.ones(bad.size, bool)
    for rank in range(order.shape[0]):
        pick = cands[order[rank], cols]
        free = open_ & np.isfinite(dist[order[rank], cols])
        for w in walls:
            free &= ~w.inside(pick, t)
        chosen[free] = order[rank][free]
        open_ &= ~free
        if not open_.any():
            break
    x[bad] = cands[chosen, cols]
    return int(bad.size)


def stop_into_walls(v: np.ndarray, moved: np.ndarray) -> np.ndarray:
    """The velocities ``v`` of points the guard moved by ``moved`` (zero rows: not moved) without
    their component back into the wall: v - min(v.n, 0) n, n = moved/|moved| (the way out).  The
    particle keeps its tangential motion and any motion away from the wall; an inelastic stop."""
    d = np.linalg.norm(moved, axis=1)
    rows = np.flatnonzero(d > 0.0)
    if rows.size:
        n = moved[rows] / d[rows, None]
        vn = np.einsum("ij,ij->i", v[rows], n)
        v[rows] -= np.minimum(vn, 0.0)[:, None] * n
    return v


FACES = ("-x", "+x", "-y", "+y", "-z", "+z")   # face 2 k + side of axis k (side 0: below lo, 1: above hi)


@njit(cache=True)
def _in_box_shell(p, rows, lo, hi, th, closed, gate, out):
    """out_i: local point p_i lies in a container's solid shell (:meth:`BoxContainer.inside`):
    within the outer box [lo - th, hi + th], beyond some closed face of the inside box [lo, hi]
    (face f = FACES[f]; ``closed[f]``), beyond no open face, and not in the open gate's region
    (``gate``: its face, -1 for none or not yet open: beyond that face, strictly within the inside
    range of the other two axes).  ``rows``: only these points are tested (False elsewhere);
    empty: all.  The same comparisons as the numpy masks it replaces, so the same answer
    (tests/unit/test_geometry.py), compiled.  Serial: the guard calls it on small, freshly
    gathered arrays, where a parallel loop's start costs more than it saves."""
    every = rows.shape[0] == 0
    for i in range(p.shape[0]):
        if not (every or rows[i]):
            out[i] = False
            continue
        within = True
        beyond_closed = False
        beyond_open = False
        for k in range(3):
            v = p[i, k]
            if not (v > lo[k] - th and v < hi[k] + th):
                within = False
            for side in range(2):
                if (v < lo[k]) if side == 0 else (v > hi[k]):
                    if closed[2 * k + side]:
                        beyond_closed = True
                    else:
                        beyond_open = True
        in_gate = False
        if gate >= 0:
            ax = gate // 2
            v = p[i, ax]
            in_gate = (v < lo[ax]) if gate % 2 == 0 else (v > hi[ax])
            for j in range(3):
                if j != ax and not (p[i, j] > lo[j] and p[i, j] < hi[j]):
                    in_gate = False
        out[i] = within and beyond_closed and not beyond_open and not in_gate


_ALL_ROWS = np.zeros(0, np.bool_)


class BoxContainer:
    """A container whose inside is [lo, hi] (in its own frame, tilted by ``tilt_deg`` about y);
    wall layers fill the shell around it except on open faces."""

    def __init__(self, spec: C.BoxWall, dx: float, layers: int):
        self.tilt = Tilt(spec.tilt_deg, spec.pivot)
        self.lo = np.asarray(spec.lo, float)
        self.hi = np.asarray(spec.hi, float)
        self.open = set(spec.open)
        self.gate = spec.gate
        self.gate_open_time = spec.gate_open_time
        self.T = spec.temperature_C
        self.dx = dx
        self.layers = layers
        self._closed = np.array([f not in self.open for f in FACES], np.bool_)

    def _shell_mask(self, p: np.ndarray, gate: int, rows: np.ndarray | None = None) -> np.ndarray:
        """Local points ``p`` in the solid shell (:func:`_in_box_shell`), with the region of face
        ``gate`` (an index into FACES) free, or none for -1."""
        out = np.empty(p.shape[0], np.bool_)
        _in_box_shell(p, _ALL_ROWS if rows is None else rows, self.lo, self.hi, self.layers * self.dx, self._closed,
                      gate, out)
        return out

    def particles(self) -> tuple[np.ndarray, np.ndarray]:
        """Wall points and, per point, the time it is released (gate) or inf.  The gate is the
        face's wall only: the points beyond the gate face but within the inside range of the other
        two axes (floor, side walls and their edges stay), i.e. those that leave the shell when the
        gate opens."""
        t = self.layers * self.dx
        # lattice aligned with the inside box so that wall and liquid lattices continue each other
        n_in = np.floor((self.hi - self.lo) / self.dx + 1e-6).astype(int)
        p = lattice_box(self.lo - t, self.lo + n_in * self.dx + t, self.dx)
        p = p[self._shell_mask(p, -1)]
        release = np.full(p.shape[0], np.inf)
        if self.gate:
            release[~self._shell_mask(p, FACES.index(self.gate))] = self.gate_open_time
        return self.tilt.world(p), release

    def inside(self, x: np.ndarray, t: float, rows: np.ndarray | None = None) -> np.ndarray:
        """Points inside this container's solid shell (the region its wall particles fill), at time
        ``t`` (an open gate's region is free).  ``rows``: a mask; only those points are tested,
        the others are False (:func:`_in_box_shell`)."""
        if rows is not None and rows.shape != (x.shape[0],):
            raise ValueError(f"rows has shape {rows.shape}, the points {x.shape}: one flag per point expected")
        gate = FACES.index(self.gate) if self.gate and t >= self.gate_open_time else -1
        return self._shell_mask(self.tilt.local(x), gate, rows)

    def exits(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Exit candidates (world, (K, m, 3)) and distances (K, m) of points ``x`` in the shell:
        into the inside box (closed faces clamped; an open face has no wall), out through an outer
        face of the shell, or past the plane of an open face.  A point that slipped into the end
        of a side wall from beyond an open face (liquid flowing round the gate's edge) thus goes
        back out the way it came, instead of across the wall's thickness into the inside
        (measured on the film: a 1.35 mm jump, i.e. 6 m/s through the velocity update, before)."""
        p = self.tilt.local(x)
        eps = 1e-6 * self.dx   # a hair beyond, so the frame round trip cannot leave it in the wall
        th = self.layers * self.dx
        planes = []
        for k in range(3):
            planes += [(k, self.lo[k] - th - eps), (k, self.hi[k] + th + eps)]
            if f"-{'xyz'[k]}" in self.open:
                planes.append((k, self.lo[k] - eps))
            if f"+{'xyz'[k]}" in self.open:
                planes.append((k, self.hi[k] + eps))
        cands, dist = plane_exits(p, planes)
        inner = np.clip(p, self.lo + eps, self.hi - eps)
        cands = np.concatenate([inner[None], cands])
        dist = np.concatenate([np.linalg.norm(inner - p, axis=1)[None], dist])
        world = self.tilt.world(cands.reshape(-1, 3)).reshape(cands.shape)
        return world, dist

    def push_out(self, x: np.ndarray, t: float) -> int:
        """This wall alone as the guard (:func:`push_out_of_walls`)."""
        return push_out_of_walls([self], x, t)


class InclinedPlane:
    """A plane wall descending along +x at ``angle`` about the y axis, ``layers`` thick below its surface."""

    def __init__(self, spec: C.PlaneWall, dx: float, layers: int):
        a = math.radians(spec.angle_deg)
        self.origin = np.asarray(spec.origin, float)
        self.down = np.array([math.cos(a), 0.0, -math.sin(a)])   # downhill direction in the surface
        self.normal = np.array([math.sin(a), 0.0, math.cos(a)])  # outward (upward) surface normal
        self.ey = np.array([0.0, 1.0, 0.0])
        self.length, self.width = spec.length, spec.width
        self.T = spec.temperature_C
        self.dx, self.layers = dx, layers

    def particles(self) -> tuple[np.ndarray, np.ndarray]:
        loc = lattice_box((0.0, -self.width / 2, -self.layers * self.dx), (self.length, self.width / 2, 0.0), self.dx)
        p = self.origin + loc[:, :1] * self.down + loc[:, 1:2] * self.ey + loc[:, 2:3] * self.normal
        return p, np.full(p.shape[0], np.inf)

    def inside(self, x: np.ndarray, t: float, rows: np.ndarray | None = None) -> np.ndarray:
        """Points inside the slab below the plane's surface; ``rows``: a mask, as for
        :meth:`BoxContainer.inside`."""
        if rows is not None:
            out = np.zeros(x.shape[0], np.bool_)
            out[rows] = self.inside(x[rows], t)
            return out
        d = x - self.origin
        s, y, n = d @ self.down, d @ self.ey, d @ self.normal
        return (s > 0) & (s < self.length) & (np.abs(y) < self.width / 2) & (n < 0) & (n > -self.layers * self.dx)


    def exits(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Exit candidates (world, (K, m, 3)) and distances (K, m) of points ``x`` in the slab:
        through its surface, underside, uphill or downhill end, or a side edge (in the slab's frame
        s, y, n).  Liquid running round the slope's uphill end (beside the tank, below the slope's
        top edge) meets that end face first; projected onto the surface instead it was lifted by
        the depth it had reached — measured on the film: 0.54 mm in one step, 3.7 m/s through the
        velocity update, spray that left the domain."""
        frame = np.stack([self.down, self.ey, self.normal])        # rows: the s, y, n axes
        p = (x - self.origin) @ frame.T
        eps = 1e-6 * self.dx   # a hair beyond, so rounding cannot leave it in the slab
        th = self.layers * self.dx
        cands, dist = plane_exits(p, [(2, eps), (2, -th - eps), (0, -eps), (0, self.length + eps),
                                      (1, -self.width / 2 - eps), (1, self.width / 2 + eps)])
        return self.origin + cands @ frame, dist

    def push_out(self, x: np.ndarray, t: float) -> int:
        """This wall alone as the guard (:func:`push_out_of_walls`)."""
        return push_out_of_walls([self], x, t)


WALL_BUILDERS = {"box": BoxContainer, "plane": InclinedPlane}


def build_walls(cfg: C.Config) -> list:
    """The walls of a case (mesh walls from their files, mesh.py)."""
    walls = []
    for i, w in enumerate(cfg.wall):
        if w.shape == "mesh":
            from .mesh import MeshWall

            walls.append(MeshWall(w, cfg.numerics.dx, cfg.wall_layers, f"wall[{i}].file"))
        else:
            walls.append(WALL_BUILDERS[w.shape](w, cfg.numerics.dx, cfg.wall_layers))
    return walls


def body_points(b, dx: float, key: str = "body.file") -> np.ndarray:
    if isinstance(b, C.MeshBody):
        from .mesh import body_points as mesh_points

        return mesh_points(b, dx, key)
    if isinstance(b, C.SphereBody):
        pts = lattice_sphere(b.center, b.radius, dx)
        if b.z_min is not None:
            pts = pts[pts[:, 2] > b.z_min]
        if b.surface == "conformed":
            pts = conform_sphere(pts, b.center, b.radius, dx)
            if b.z_min is not None:   # a centre below the floor would pull the rim into it
                pts[:, 2] = np.maximum(pts[:, 2], b.z_min + 0.5 * dx)
        return pts
    return Tilt(b.tilt_deg, b.pivot).world(lattice_box(b.lo, b.hi, dx))


def mode2_velocity(x: np.ndarray, center, radius: float, speed: float) -> np.ndarray:
    """Potential flow of the l = 2 shape mode about the x axis: phi = (U / 4R) (2x^2 - y^2 - z^2),
    v = grad phi = (U / R) (x, -y/2, -z/2) relative to the centre, U at the poles (divergence-free;
    Lamb 1932, §275)."""
    d = x - np.asarray(center, float)
    return (speed / radius) * d * np.array([1.0, -0.5, -0.5])


def material(cfg: C.Config, phase) -> tuple[float, float]:
    """(conductivity [W/(m K)], specific heat [J/(kg K)]) of a liquid or solid particle."""
    if phase == SOLID:
        return cfg.phase_change.solid_conductivity, cfg.phase_change.solid_specific_heat
    return cfg.fluid.conductivity, cfg.fluid.specific_heat


def initial_enthalpy(cfg: C.Config, T: np.ndarray, phase: np.ndarray, cp: np.ndarray) -> np.ndarray:
    """Specific enthalpy [J/kg] of liquid/solid particles at temperature T (phase_change.py's
    reference, the solid at T_m, with phase change; h = C T otherwise)."""
    pc = cfg.phase_change
    if pc.enabled:
        return phase_change.enthalpy_from_temperature(T, phase, pc.melting_point_C, pc.latent_heat,
                                                      pc.solid_specific_heat, cfg.fluid.specific_heat)
    return cp * np.asarray(T, float)


def stripe_tags(x: np.ndarray, b, dx: float) -> np.ndarray:
    """tag + index of the band of width ``b.stripes`` along the body's own x a point starts in
    (0-based from the body's lo)."""
    xl = Tilt(b.tilt_deg, b.pivot).local(x)
    return (b.tag + np.floor((xl[:, 0] - b.lo[0]) / b.stripes + 1e-9)).astype(np.int32)


def build_state(cfg: C.Config, walls: list) -> ParticleState:
    """All particles of a case at t = 0: liquid bodies first, then walls; ids 0..N-1 in that order."""
    dx = cfg.numerics.dx
    rho0 = cfg.fluid.density
    m = rho0 * dx ** 3
    parts = []
    for i, b in enumerate(cfg.body):
        pts = body_points(b, dx, f"body[{i}].file")
        if pts.shape[0] == 0:
            raise CaseError(f"body[{i}] holds no particle at numerics.dx = {dx:g} m.")
        ph = SOLID if b.phase == "solid" else LIQUID
        k, cp = material(cfg, ph)
        T = cfg.fluid.temperature_C if b.temperature_C is None else b.temperature_C
        blk = ParticleState.block(pts, {"phase": ph, "m": m, "rho": rho0, "mu": cfg.fluid.viscosity, "T": T,
                                        "tag": b.tag, "k": k, "cp": cp}, v=b.velocity if ph == LIQUID else None)
        blk.enthalpy = initial_enthalpy(cfg, blk.T, blk.phase, blk.cp)
        if isinstance(b, C.BoxBody) and b.stripes > 0:
            blk.tag = stripe_tags(pts, b, dx)
        if isinstance(b, C.SphereBody) and b.mode2_speed != 0.0 and ph == LIQUID:
            blk.v += mode2_velocity(pts, b.center, b.radius, b.mode2_speed)
        parts.append(blk)
    for inlet in inflow.make(cfg):
        parts.append(inlet_block(cfg, inlet, inflow.initial_layers(inlet), 0.0))
    liquid = np.concatenate([p.x for p in parts])
    for i, (w, spec) in enumerate(zip(walls, cfg.wall)):
        inside = w.inside(liquid, 0.0)
        if inside.any():
            k = int(np.argmax(inside))
            raise CaseError(f"wall[{i}] overlaps the liquid: {int(inside.sum())} liquid particles lie inside it "
                            f"(first at {tuple(np.round(liquid[k], 9))} m); move the body or the wall.")
        pts, release = w.particles()
        kw = spec.conductivity if spec.conductivity is not None else cfg.fluid.conductivity
        cw = spec.specific_heat if spec.specific_heat is not None else cfg.fluid.specific_heat
        blk = ParticleState.block(pts, {"phase": WALL, "m": m, "rho": rho0, "mu": cfg.fluid.viscosity, "T": w.T,
                                        "tag": -1 - i, "k": kw, "cp": cw})
        blk.release = release
        parts.append(blk)
    s = ParticleState.concatenate(parts)
    _drop_duplicate_walls(s, dx)
    s.id = np.arange(s.n, dtype=np.int64)
    return s


def inlet_block(cfg: C.Config, inlet: inflow.Inlet, layers: list, t: float) -> ParticleState:
    """The liquid particles of an inlet's buffer layers ``layers`` ((j, (N, 3) positions) pairs,
    inflow.initial_layers / due_layers) at time ``t``: the lattice mass rho0 dx^3, the inflow's
    velocity, temperature and tag; ids are given by the caller."""
    dx, rho0 = cfg.numerics.dx, cfg.fluid.density
    pts = np.concatenate([x for _, x in layers])
    k, cp = material(cfg, LIQUID)
    blk = ParticleState.block(pts, {"phase": LIQUID, "m": rho0 * dx ** 3, "rho": rho0, "mu": cfg.fluid.viscosity,
                                    "T": inlet.T, "tag": inlet.tag, "k": k, "cp": cp}, v=inlet.velocity(t))
    blk.enthalpy = initial_enthalpy(cfg, blk.T, blk.phase, blk.cp)
    blk.held[:] = inlet.index
    return blk


def _drop_duplicate_walls(s: ParticleState, dx: float) -> None:
    """Where two walls' particles coincide (within dx/4) keep one, so density is not doubled."""
    wall = np.flatnonzero(s.phase == WALL)
    if wall.size == 0:
        return
    key = np.round(s.x[wall] / (0.25 * dx)).astype(np.int64)
    _, first = np.unique(key, axis=0, return_index=True)
    keep = np.ones(s.n, bool)
    keep[wall] = False
    keep[wall[first]] = True
    if not keep.all():
        s.keep(keep)
