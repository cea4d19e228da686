"""Validated case schema (TOML, SI units).

Every key has a default, a unit and a one-line meaning, kept next to it in ``Field``.
Unknown keys are errors (``extra="forbid"``).  Temperatures are in degrees Celsius
throughout the schema and every temperature key ends in ``_C``.

A case is read with :func:`load_case`; ``--set section.key=value`` overrides are applied
to the raw TOML tree before validation, so they obey exactly the same rules.
"""

from __future__ import annotations

import difflib
import math
import tomllib
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Literal, Union, get_args

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from .errors import CaseError
from . import analysis as _analysis
from . import inflow as _inflow
from . import mesh as _mesh
from .physics import heat as _heat
from .physics import pressure_correction as _correction
from .physics import projection as _projection
from .physics import shifting as _shifting
from .physics import surface_tension as _tension
from .physics import viscosity as _viscosity
from .physics import wetting as _wetting

Vec3 = tuple[float, float, float]

# the allowed names of each variant, from its registry (registry.py)
ViscousOperator = _viscosity.OPERATORS.literal()
CorrectionMethod = _correction.METHODS.literal()
Acceleration = _correction.ACCELERATIONS.literal()
WarmStartRegion = _correction.WARM_START_REGIONS.literal()
PressureScheme = _correction.SCHEMES.literal()
ProjectionPreconditioner = _projection.PRECONDITIONERS.literal()
ShiftingMethod = _shifting.METHODS.literal("none")
WettingMode = _wetting.MODES.literal()
TensionModel = _tension.MODELS.literal()
ConductionForm = _heat.FORMS.literal()
CaseAnalysisName = _analysis.ANALYSES.literal()


def _f(default, unit: str, doc: str, **kw):
    """A field with its unit and meaning attached (shown by ``shizuku check`` and the docs)."""
    return Field(default, description=doc, json_schema_extra={"unit": unit}, **kw)


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", validate_assignment=True)


class CaseSection(_Section):
    name: str = _f("unnamed", "-", "case name, used in messages and summary.json")
    description: str = _f("", "-", "one-line description of the case")
    analysis: CaseAnalysisName = _f(
        "none", "-", "case-specific metrics written to summary.json (registry name)")
    end_time: float = _f(1.0, "s", "simulated end time", gt=0.0)
    output_interval: float = _f(0.05, "s", "simulated time between frames, diagnostics rows and checkpoints", gt=0.0)


class NumericsSection(_Section):
    dx: float = _f(1.0e-3, "m", "initial particle spacing (cubic lattice)", gt=0.0)
    h_over_dx: float = _f(1.2, "-", "smoothing length h in units of dx; kernel support is 2h", ge=1.0, le=2.0)
    wall_layers: int = _f(0, "-", "wall particle layers; 0 = enough to fill the kernel support, ceil(2h/dx)", ge=0, le=8)
    viscous_operator: ViscousOperator = _f(
        "morris", "-", "viscous term: 'Morris1997' or 'morris' (the paper's eq. 2, Morris et al. 1997: a discrete mu "
        "lap v) or 'Cleary1998' or 'monaghan' (Monaghan-Cleary-Gingold, along the line of centres: the same inside the liquid, but it dissipates the "
        "physical 2 mu e:e where the flow is irrotational at a free surface, e.g. a drop's shape oscillation, which "
        "the Morris form damps at half the rate)")
    morris_fraction: float = _f(0.0, "-", "with viscous_operator = 'monaghan': the share of the Morris form blended in "
                                "(it damps the sideways relative motion of particle pairs, which the MCG form leaves "
                                "alone); 0 = pure MCG", ge=0.0, le=1.0)
    max_particles: int = _f(20_000_000, "-", "refuse a case whose particle count (liquid and walls, estimated from the geometry) exceeds this", ge=1)
    skin: float = _f(0.3, "h", "neighbour-list skin as a fraction of h (lists rebuilt when particles moved far enough)", gt=0.0, le=2.0)


class TimeSection(_Section):
    cfl: float = _f(0.25, "-", "advective limit: dt <= cfl * h / max|v| over the liquid particles with a neighbour", gt=0.0, le=1.0)
    ballistic_number: float = _f(0.5, "-", "limit for isolated liquid particles (no neighbour within the list radius, in free flight): dt <= ballistic_number * h / max|v| over them", gt=0.0, le=1.0)
    force_number: float = _f(0.25, "-", "body-force limit: dt <= force_number * sqrt(h / max|a|)", gt=0.0, le=1.0)
    viscous_number: float = _f(0.125, "-", "viscous limit: dt <= viscous_number * h^2 * rho / mu", gt=0.0, le=0.5)
    capillary_number: float = _f(0.5, "-", "capillary limit: dt <= capillary_number * sqrt(rho h^3 / (2 pi gamma))", gt=0.0, le=1.0)
    thermal_number: float = _f(0.1, "-", "thermal limit: dt <= thermal_number * h^2 * rho C / K", gt=0.0, le=0.5)
    dt_max: float = _f(1.0e-3, "s", "largest time step allowed", gt=0.0)
    dt_min: float = _f(1.0e-10, "s", "time-step floor; a step below it stops the run", gt=0.0)
    retries: int = _f(3, "-", "a step that fails (a NaN, a particle in a wall or out of the domain, the correction at "
                      "its cap for solver.max_nonconverged_steps steps, dt below dt_min) is taken again from the state "
                      "before it with dt halved (from the last output's state where that one is broken), up to this "
                      "many times before the run stops; dt then regrows by 1.25 per step. 0: stop at the first "
                      "failure", ge=0, le=30)


class SolverSection(_Section):
    scheme: PressureScheme = _f(
        "position-correction", "-",
        "how the pressure keeps the liquid incompressible: 'position-correction' (the paper's eqs. 1-2: the positions "
        "are corrected by relaxed Jacobi sweeps until the density is uniform; the keys method ... warm_start_region "
        "below) or 'Asai2012' or 'projection' (one pressure Poisson equation a step, div(grad P / rho) = "
        "(1 - density_relaxation) div v / dt + density_relaxation (rho0 - rho) / (rho0 dt^2), solved by conjugate "
        "gradients with the pressure beyond the free surface given: 0, or with surface tension its Laplace pressure "
        "gamma kappa (surface_tension.model = 'laplace-pressure' is then required); Cummins & Rudman 1999, Asai et al. "
        "2012; walls and solids at rest take the liquid's pressure continued hydrostatically, a Neumann condition; "
        "no phase change so far, and solver.warm_start = false; docs/method.md gives its measured figures)")
    density_relaxation: float = _f(
        0.1, "-", "with scheme = 'projection': the weight alpha of the density-invariance source (the summation "
        "density's error: both signs below the surface particles; on them, where the support is truncated, a "
        "compression only, corrected whole); 0 = divergence-free only, 1 = density invariance only", ge=0.0, le=1.0)
    projection_tolerance: float = _f(
        1.0e-8, "-", "with scheme = 'projection': relative residual at which the conjugate gradients stop", gt=0.0, lt=1.0)
    projection_preconditioner: ProjectionPreconditioner = _f(
        "Jacobi", "-", "with scheme = 'projection': the conjugate gradients' preconditioner: 'Jacobi' (the matrix's "
        "diagonal; its iterations grow with the liquid's depth) or 'Vanek1996' or 'amg' (a smoothed-aggregation "
        "algebraic multigrid V-cycle, pyamg: about 8 iterations at any size; the hierarchy is kept from step to step "
        "and built again when the unknowns change or the iterations grow, so a resumed run agrees with an "
        "uninterrupted one to the solver's tolerance, not bit for bit)")
    method: CorrectionMethod = _f(
        "particle-diagonal", "-",
        "position-correction iteration: 'Ihmsen2014' or 'particle-diagonal' (per-particle Jacobi diagonal, as IISPH, "
        "Ihmsen et al. 2014) or 'Solenthaler2009' or 'uniform-diagonal' (one lattice diagonal for all, as PCISPH, "
        "Solenthaler & Pajarola 2009; closest to the paper's plain iteration)")
    density_tolerance: float = _f(1.0e-3, "-", "converged when max |rho - rho0| / rho0 over compressed or pressurised liquid is below this", gt=0.0, lt=0.5)
    max_iterations: int = _f(100, "-", "iteration cap per step; reaching it is reported in diagnostics", ge=1, le=100000)
    relaxation: float = _f(0.5, "-", "Jacobi relaxation factor omega of the pressure increment (a ceiling: the loop lowers it where the iteration stalls)", gt=0.0, le=1.0)
    acceleration: Acceleration = _f(
        "none", "-", "acceleration of the relaxed Jacobi sweeps: 'Golub1961' or 'chebyshev' (Chebyshev semi-iteration on the "
        "pressure increments, Golub & Varga 1961, as Wang 2015 for position-based dynamics; the same fixed point in "
        "fewer sweeps) or 'none'")
    spectral_radius: float = _f(
        0.8, "-", "spectral radius of the relaxed Jacobi iteration assumed by the Chebyshev weights (the error's "
        "contraction per plain sweep; too low gives less acceleration, too high overshoots)", gt=0.0, lt=1.0)
    warm_start: bool = _f(False, "-", "incremental projection: apply the previous step's pressure in the predictor and solve only for the increment (fewer sweeps; in the hydrostatic tank the pressure error left inside the tolerance persists and drives slow spurious flow, while inside a drop it keeps the Laplace pressure: the drop cases turn it on; off = the paper's scheme, P rebuilt every step)")
    warm_start_region: WarmStartRegion = _f(
        "all", "-", "with warm_start, which liquid carries its pressure into the next step: 'all', or 'interior' "
        "(the free-surface particles and the liquid within one kernel support 2h of them start each step's "
        "correction from P = 0, the liquid deeper down from its previous pressure: the carried surface pressure "
        "feeds a drop's oscillation at a rate that grows with the step, but restarting it can let particle-scale "
        "motion grow instead, docs/method.md 'Known limitations'; needs the free-surface detection, i.e. surface "
        "tension or shifting on)")
    initial_pressure: Literal["zero", "hydrostatic"] = _f(
        "hydrostatic", "-", "pressure at t = 0: zero, or rho0 |g| times the depth below the top of each liquid column")
    max_nonconverged_steps: int = _f(50, "-", "stop the run after this many consecutive steps at the iteration cap", ge=1)


class ShiftingSection(_Section):
    method: ShiftingMethod = _f(
        "lind", "-", "particle shifting after each step: 'Lind2012' or 'lind' (Fickian shift down the concentration gradient with "
        "Monaghan's anti-clumping term, tangential near the free surface, with a dead zone so that a particle "
        "arrangement that is merely stratified within the density tolerance is left alone; Lind et al. 2012) or 'none'")
    coefficient: float = _f(0.1, "-", "A in the shift dr = -A h^2 grad C", ge=0.0, le=0.5)
    max_shift: float = _f(0.05, "dx", "largest shift of one particle in one step, in units of dx", gt=0.0, le=0.5)


class SurfaceTensionSection(_Section):
    coefficient: float = _f(0.0, "N/m", "surface tension gamma of the liquid against its surroundings; 0 = off", ge=0.0)
    wetting: WettingMode = _f(
        "perfect", "-", "'perfect': wall and solid particles count as liquid in the surface model (the paper's choice); "
        "'Huber2016' or 'contact-angle': the same, plus Young's unbalanced force gamma (cos theta_e - cos theta) at the contact line "
        "(Huber et al. 2016), which drives the angle theta between the liquid surface and the wall to contact_angle_deg")
    contact_angle_deg: float = _f(90.0, "deg", "static (equilibrium) contact angle theta_e measured through the liquid; "
                                  "used with wetting = 'contact-angle'", gt=0.0, lt=180.0)
    model: TensionModel = _f(
        "Brackbill1992", "-", "how the Laplace pressure gamma kappa acts: 'Brackbill1992' (or 'csf') spreads it over the "
        "surface layer as a volume force; 'laplace-pressure' imposes it as the pressure of the surface particles "
        "(with the position correction a lifting P = P_dyn + Pi, force -grad Pi / rho with a gradient exact for linear "
        "fields, so a uniform Pi exerts no force; with solver.scheme = 'projection' the pressure beyond the surface in "
        "the Poisson equation; docs/method.md gives its measured figures)")
    tension: bool = _f(True, "-", "let the pressure fall below ambient, down to the local Laplace pressure gamma kappa, under "
                       "concave parts of the surface (a liquid sustains that tension); false: P >= 0 everywhere")
    fit_radius: float = _f(3.5, "dx", "radius of the quadric fit of the surface around each surface particle", ge=2.0, le=6.0)


class PhysicsSection(_Section):
    gravity: Vec3 = _f((0.0, 0.0, -9.81), "m/s^2", "body acceleration (gravity or a driving body force)")


class FluidSection(_Section):
    density: float = _f(1000.0, "kg/m^3", "rest density rho0 of the liquid", gt=0.0)
    viscosity: float = _f(1.0e-3, "Pa s", "dynamic viscosity mu", ge=0.0)
    temperature_C: float = _f(20.0, "degC", "initial liquid temperature (a body may set its own)")
    conductivity: float = _f(0.6, "W/(m K)", "thermal conductivity K of the liquid (default: water at 20 degC)", gt=0.0)
    specific_heat: float = _f(4182.0, "J/(kg K)", "specific heat C of the liquid (default: water at 20 degC)", gt=0.0)


class HeatSection(_Section):
    enabled: bool = _f(False, "-", "solve heat conduction (the paper's eq. 3) between liquid, solid and fixed-temperature walls")
    conduction: ConductionForm = _f(
        "paper", "-", "pair conductance: 'paper' (eq. 3, the sum of the two diffusivities, times the pair's mean "
        "volumetric heat capacity so the exchange conserves energy) or 'Cleary1999' or 'harmonic' (4 K_a K_b / (K_a + K_b), "
        "Cleary & Monaghan 1999, for contacts of different materials)")


class PhaseChangeSection(_Section):
    enabled: bool = _f(False, "-", "solidification (and melting) by the enthalpy method; needs heat.enabled")
    melting_point_C: float = _f(0.0, "degC", "melting point T_m")
    latent_heat: float = _f(3.34e5, "J/kg", "latent heat of fusion L (default: water)", gt=0.0)
    solid_conductivity: float = _f(2.2, "W/(m K)", "thermal conductivity of the solid phase (default: ice)", gt=0.0)
    solid_specific_heat: float = _f(2050.0, "J/(kg K)", "specific heat of the solid phase (default: ice)", gt=0.0)
    melting: bool = _f(True, "-", "let a solid that has absorbed its latent heat melt back (beyond the paper); false: solid stays solid")


class DomainSection(_Section):
    lo: Vec3 | None = _f(None, "m", "lower corner of the simulation domain; default: bounding box of all particles padded by 2h")
    hi: Vec3 | None = _f(None, "m", "upper corner of the simulation domain; default as lo")
    periodic: tuple[bool, bool, bool] = _f((False, False, False), "-", "periodic axes (x, y, z); a periodic axis needs lo and hi")
    on_exit: Literal["stop", "remove"] = _f("stop", "-", "a liquid particle that leaves the domain: 'stop' ends the run "
                                            "with an error (the last good state kept); 'remove' deletes it (spray), "
                                            "counted in summary.json `particles_removed`, its mass lost (mass_change)")


class BoxBody(_Section):
    shape: Literal["box"] = "box"
    lo: Vec3 = _f(..., "m", "lower corner of the liquid block")
    hi: Vec3 = _f(..., "m", "upper corner of the liquid block")
    velocity: Vec3 = _f((0.0, 0.0, 0.0), "m/s", "initial velocity")
    tag: int = _f(0, "-", "integer written to the Tag point array (body of origin, colouring)")
    temperature_C: float | None = _f(None, "degC", "initial temperature of this body; unset = fluid.temperature_C")
    phase: Literal["liquid", "solid"] = _f("liquid", "-", "initial phase: 'solid' particles are fixed and act as a wall "
                                           "until they melt (phase_change)")
    stripes: float = _f(0.0, "m", "if > 0, Tag = tag + the index of the band of this width along x that a particle starts "
                        "in (stripe colouring)", ge=0.0)
    tilt_deg: float = _f(0.0, "deg", "rotation about the y axis through `pivot`; positive turns the +x side downward "
                         "(the sense of an inclined plane)", ge=-90.0, le=90.0)
    pivot: Vec3 = _f((0.0, 0.0, 0.0), "m", "a point on the tilt axis (parallel to y)")


class SphereBody(_Section):
    shape: Literal["sphere"] = "sphere"
    center: Vec3 = _f(..., "m", "centre of the liquid sphere")
    radius: float = _f(..., "m", "radius of the liquid sphere", gt=0.0)
    velocity: Vec3 = _f((0.0, 0.0, 0.0), "m/s", "initial velocity")
    tag: int = _f(0, "-", "integer written to the Tag point array")
    temperature_C: float | None = _f(None, "degC", "initial temperature of this body; unset = fluid.temperature_C")
    phase: Literal["liquid", "solid"] = _f("liquid", "-", "initial phase (see the box body)")
    surface: Literal["conformed", "lattice"] = _f(
        "conformed", "-", "'conformed': the lattice points within dx of the sphere are moved radially onto r = radius - dx/2 "
        "(a smooth surface for the curvature fit, particle count unchanged); 'lattice': all left on the lattice")
    z_min: float | None = _f(None, "m", "keep only the lattice points above this height: a spherical cap standing on a "
                             "floor whose surface is at z = z_min; unset = the whole sphere")
    mode2_speed: float = _f(0.0, "m/s", "adds the l = 2 potential-flow mode about the x axis, v = (U/R) (x, -y/2, -z/2) "
                            "relative to the centre (U: the speed at the poles), to start a shape oscillation")


def _as_value_error(fn, *args):
    """fn(*args), its CaseError (a mesh file's) as the ValueError that validation reports."""
    try:
        return fn(*args)
    except CaseError as exc:
        raise ValueError(str(exc).rstrip(".")) from None


class _MeshPlacement(_Section):
    """The keys that place a mesh file in the case (mesh.py)."""

    file: str = _f(..., "-", "closed triangle mesh, .stl, .obj or .ply; a relative path is taken from the case "
                   "file's folder (needs the mesh extra: pip install 'shizuku[mesh]')")
    scale: float = _f(1.0, "-", "factor on the file's coordinates, applied first (1e-3 for a file in millimetres)",
                      gt=0.0)
    rotate_deg: Vec3 = _f((0.0, 0.0, 0.0), "deg", "rotations about the x, y and z axes through the origin, in that "
                          "order, after scaling")
    translate: Vec3 = _f((0.0, 0.0, 0.0), "m", "translation, applied last")


class MeshBody(_MeshPlacement):
    shape: Literal["mesh"] = "mesh"
    velocity: Vec3 = _f((0.0, 0.0, 0.0), "m/s", "initial velocity")
    tag: int = _f(0, "-", "integer written to the Tag point array")
    temperature_C: float | None = _f(None, "degC", "initial temperature of this body; unset = fluid.temperature_C")
    phase: Literal["liquid", "solid"] = _f("liquid", "-", "initial phase (see the box body)")


Body = Annotated[Union[BoxBody, SphereBody, MeshBody], Field(discriminator="shape")]


def tilt_matrix(deg: float) -> np.ndarray:
    """Rotation about y that turns +x toward -z by ``deg`` (x -> (cos, 0, -sin))."""
    a = math.radians(deg)
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def box_extent(b) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned bounds of a (possibly tilted) box body or wall inside [m]."""
    lo, hi = np.asarray(b.lo, float), np.asarray(b.hi, float)
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    piv = np.asarray(b.pivot, float)
    w = piv + (corners - piv) @ tilt_matrix(b.tilt_deg).T
    return w.min(axis=0), w.max(axis=0)


def sphere_extent(b) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned bounds of a sphere body (cut at z_min where set) [m]."""
    c = np.asarray(b.center, float)
    lo, hi = c - b.radius, c + b.radius
    if b.z_min is not None:
        lo[2] = max(lo[2], b.z_min)
    return lo, hi


FACES = ("-x", "+x", "-y", "+y", "-z", "+z")


def _overlaps(extent, box, wall) -> bool:
    """Whether a body's axis-aligned extent overlaps the inside of a box wall (tilted walls: their
    axis-aligned bounds)."""
    lo, hi = extent
    wlo, whi = box_extent(wall) if wall.tilt_deg else (np.asarray(box[0], float), np.asarray(box[1], float))
    return bool(np.all(np.asarray(lo) < whi) and np.all(np.asarray(hi) > wlo))


class BoxWall(_Section):
    shape: Literal["box"] = "box"
    lo: Vec3 = _f(..., "m", "lower corner of the container's inside")
    hi: Vec3 = _f(..., "m", "upper corner of the container's inside")
    open: list[Literal["-x", "+x", "-y", "+y", "-z", "+z"]] = _f([], "-", "faces without a wall, e.g. ['+z'] for an open tank")
    gate: Literal["", "-x", "+x", "-y", "+y", "-z", "+z"] = _f("", "-", "face whose wall is removed at gate_open_time ('' = none)")
    gate_open_time: float = _f(0.0, "s", "time at which the gate wall is removed", ge=0.0)
    tilt_deg: float = _f(0.0, "deg", "rotation about the y axis through `pivot`; positive turns the +x side downward "
                         "(the sense of an inclined plane)", ge=-90.0, le=90.0)
    pivot: Vec3 = _f((0.0, 0.0, 0.0), "m", "a point on the tilt axis (parallel to y)")
    temperature_C: float = _f(20.0, "degC", "wall temperature (held fixed when thermal = 'fixed')")
    thermal: Literal["fixed", "adiabatic"] = _f("fixed", "-", "'fixed': the wall is a heat reservoir at temperature_C; "
                                               "'adiabatic': it exchanges no heat")
    conductivity: float | None = _f(None, "W/(m K)", "thermal conductivity of the wall particles; unset = the liquid's", gt=0.0)
    specific_heat: float | None = _f(None, "J/(kg K)", "specific heat of the wall particles; unset = the liquid's", gt=0.0)

    @model_validator(mode="after")
    def _check(self):
        if any(h <= l for l, h in zip(self.lo, self.hi)):
            raise ValueError("hi must exceed lo on every axis")
        if self.gate and self.gate in self.open:
            raise ValueError(f"gate face {self.gate!r} is also listed as open")
        return self


class PlaneWall(_Section):
    shape: Literal["plane"] = "plane"
    origin: Vec3 = _f(..., "m", "a point on the wall surface at its upper (uphill) edge, at the centre of its width")
    angle_deg: float = _f(0.0, "deg", "inclination about the y axis; the surface descends along +x", ge=0.0, lt=90.0)
    length: float = _f(..., "m", "extent along the slope (downhill)", gt=0.0)
    width: float = _f(..., "m", "extent across the slope (y)", gt=0.0)
    temperature_C: float = _f(20.0, "degC", "wall temperature (held fixed when thermal = 'fixed')")
    thermal: Literal["fixed", "adiabatic"] = _f("fixed", "-", "'fixed': the wall is a heat reservoir at temperature_C; "
                                               "'adiabatic': it exchanges no heat")
    conductivity: float | None = _f(None, "W/(m K)", "thermal conductivity of the wall particles; unset = the liquid's", gt=0.0)
    specific_heat: float | None = _f(None, "J/(kg K)", "specific heat of the wall particles; unset = the liquid's", gt=0.0)


class MeshWall(_MeshPlacement):
    shape: Literal["mesh"] = "mesh"
    liquid_side: Literal["outside", "inside"] = _f(
        "outside", "-", "where the liquid is: 'outside' the mesh (an object or substrate: the wall layers fill its "
        "skin) or 'inside' it (a container or mould: the layers surround it)")
    temperature_C: float = _f(20.0, "degC", "wall temperature (held fixed when thermal = 'fixed')")
    thermal: Literal["fixed", "adiabatic"] = _f("fixed", "-", "'fixed': the wall is a heat reservoir at temperature_C; "
                                               "'adiabatic': it exchanges no heat")
    conductivity: float | None = _f(None, "W/(m K)", "thermal conductivity of the wall particles; unset = the liquid's", gt=0.0)
    specific_heat: float | None = _f(None, "J/(kg K)", "specific heat of the wall particles; unset = the liquid's", gt=0.0)


Wall = Annotated[Union[BoxWall, PlaneWall, MeshWall], Field(discriminator="shape")]


class Inlet(_Section):
    shape: Literal["disc", "rectangle"] = _f("disc", "-", "the opening: a 'disc' of `radius` or a 'rectangle' of `size`")
    center: Vec3 = _f(..., "m", "centre of the opening: the plane where the liquid enters the run")
    normal: Vec3 = _f(..., "-", "direction of the inflow (normalised here); the held buffer of particles lies behind "
                      "the opening, against it")
    radius: float | None = _f(None, "m", "radius of a disc opening", gt=0.0)
    size: tuple[float, float] | None = _f(None, "m", "sides of a rectangle opening along u and w: u = z x normal "
                                          "(x x normal where the normal is along z), normalised, and w = normal x u")
    speed: float = _f(..., "m/s", "inflow speed U along the normal; the mass flow is rho U A", gt=0.0)
    temperature_C: float | None = _f(None, "degC", "temperature of the inflowing liquid; unset = fluid.temperature_C")
    start_time: float = _f(0.0, "s", "time the inflow starts (before it the buffer is held at rest)", ge=0.0)
    stop_time: float | None = _f(None, "s", "time the inflow stops: its buffer stays, held at rest (a closed valve); "
                                 "unset = never", gt=0.0)
    buffer_layers: int = _f(0, "-", "layers of held particles behind the opening (they give the liquid in front of "
                            "it a full kernel support); 0 = enough to fill 2h", ge=0)
    tag: int = _f(0, "-", "integer written to the Tag point array of the particles it brings")

    @model_validator(mode="after")
    def _check(self):
        if self.shape == "disc" and (self.radius is None or self.size is not None):
            raise ValueError("a disc inlet needs `radius` (and no `size`)")
        if self.shape == "rectangle" and (self.size is None or self.radius is not None or min(self.size) <= 0):
            raise ValueError("a rectangle inlet needs `size` = [a, b] > 0 (and no `radius`)")
        if float(np.linalg.norm(self.normal)) == 0.0:
            raise ValueError("the inlet's normal is the zero vector")
        if self.stop_time is not None and self.stop_time <= self.start_time:
            raise ValueError("stop_time must be after start_time")
        return self


class Outlet(_Section):
    shape: Literal["box"] = "box"
    lo: Vec3 = _f(..., "m", "lower corner of the region that removes the liquid entering it")
    hi: Vec3 = _f(..., "m", "upper corner of that region")

    @model_validator(mode="after")
    def _check(self):
        if any(h <= l for l, h in zip(self.lo, self.hi)):
            raise ValueError("hi must exceed lo on every axis")
        return self


class RelaxationSection(_Section):
    time: float = _f(0.0, "s", "damped relaxation before t = 0: the particles settle under every force of the case "
                     "(velocities zeroed after each step) for this long, count unchanged; then the bodies get their "
                     "initial velocities and t = 0 starts", ge=0.0)


class OutputSection(_Section):
    frames: bool = _f(True, "-", "write frames/*.vtu and particles.pvd")
    include_walls: bool = _f(True, "-", "write wall particles into the frames")
    checkpoint: bool = _f(True, "-", "write checkpoint.h5 at every output interval")


class Config(_Section):
    """A whole case, validated: one attribute per TOML section (``cfg.case``, ``cfg.numerics``,
    ``cfg.fluid``, ...), each a pydantic model (an unknown key is an error) whose fields carry their default,
    unit and meaning (``docs/case-reference.md`` is generated from them), and the lists
    ``cfg.body`` and ``cfg.wall`` of the ``[[body]]`` and ``[[wall]]`` tables.  All values are SI
    (temperatures in degC).

    Build one with :func:`load_case`; change one with pydantic's ``model_copy(update=...)`` (the
    changed section validated again) or, simpler, with ``load_case(case, overrides)``.
    ``cfg.h`` is the smoothing length [m] (``numerics.h_over_dx * numerics.dx``).
    :func:`config_to_toml` writes it back as TOML (what ``config.toml`` of a run holds).
    """

    case: CaseSection = CaseSection()
    # the discretisation and its solver
    numerics: NumericsSection = NumericsSection()
    time: TimeSection = TimeSection()
    solver: SolverSection = SolverSection()
    shifting: ShiftingSection = ShiftingSection()
    # the physics and the material
    surface_tension: SurfaceTensionSection = SurfaceTensionSection()
    physics: PhysicsSection = PhysicsSection()
    fluid: FluidSection = FluidSection()
    heat: HeatSection = HeatSection()
    phase_change: PhaseChangeSection = PhaseChangeSection()
    # the geometry, its start and what is written
    domain: DomainSection = DomainSection()
    relaxation: RelaxationSection = RelaxationSection()
    output: OutputSection = OutputSection()
    body: list[Body] = _f([], "-", "liquid bodies ([[body]] tables)", validate_default=True)
    wall: list[Wall] = _f([], "-", "wall bodies ([[wall]] tables)")
    inlet: list[Inlet] = _f([], "-", "openings that bring liquid in ([[inlet]] tables)")
    outlet: list[Outlet] = _f([], "-", "regions that take liquid out ([[outlet]] tables)")

    @model_validator(mode="after")
    def _need_liquid(self):
        if not self.body and not self.inlet:
            raise ValueError("body: a case needs at least one [[body]] of liquid or an [[inlet]]")
        return self

    @model_validator(mode="after")
    def _consistency(self):
        dx = self.numerics.dx
        domain = (self.domain.lo, self.domain.hi) if self.domain.lo is not None else None
        for i, w in enumerate(self.wall):
            if isinstance(w, MeshWall):
                _as_value_error(_mesh.check_units, w, f"wall[{i}].file", dx, domain)
        for i, b in enumerate(self.body):
            if isinstance(b, MeshBody):
                _as_value_error(_mesh.check_units, b, f"body[{i}].file", dx, domain)
                continue
            size = b.radius * 2 if isinstance(b, SphereBody) else min(h - l for l, h in zip(b.lo, b.hi))
            if isinstance(b, BoxBody) and any(h <= l for l, h in zip(b.lo, b.hi)):
                raise ValueError(f"body[{i}]: hi must exceed lo on every axis")
            if size < dx:
                raise ValueError(f"body[{i}]: numerics.dx = {dx:g} m is larger than the body ({size:g} m); no particle would fit")
        if self.case.analysis == "hydrostatic" and not any(self.physics.gravity):
            raise ValueError("case.analysis = 'hydrostatic' compares the pressure with rho g (H - z), which needs "
                             "gravity: physics.gravity is zero (set it, or case.analysis = 'none')")
        d = self.domain
        for ax, per in enumerate(d.periodic):
            if per and (d.lo is None or d.hi is None):
                raise ValueError(f"domain.periodic[{ax}] is true but domain.lo/domain.hi are not given")
        if d.lo is not None and d.hi is not None and any(h <= l for l, h in zip(d.lo, d.hi)):
            raise ValueError("domain.hi must exceed domain.lo on every axis")
        if (d.lo is None) != (d.hi is None):
            raise ValueError("give both domain.lo and domain.hi, or neither")
        if self.solver.warm_start_region != "all" and not self.solver.warm_start:
            raise ValueError(f"solver.warm_start_region = {self.solver.warm_start_region!r} needs solver.warm_start = true "
                             "(without it no pressure is carried from step to step)")
        if (self.solver.warm_start_region != "all" and self.surface_tension.coefficient == 0.0
                and self.shifting.method == "none"):
            raise ValueError(f"solver.warm_start_region = {self.solver.warm_start_region!r} needs the free-surface "
                             "detection, which runs only with surface tension (surface_tension.coefficient > 0) or "
                             "shifting (shifting.method != 'none')")
        if _correction.SCHEMES.name(self.solver.scheme) == "Asai2012":
            if self.phase_change.enabled:
                raise ValueError("solver.scheme = 'projection' runs liquid and walls without phase change so far: "
                                 "use scheme = 'position-correction' with phase change")
            if self.surface_tension.coefficient == 0.0 and self.shifting.method == "none":
                raise ValueError("solver.scheme = 'projection' gives the free-surface particles their pressure, so it "
                                 "needs the free-surface detection, which runs only with surface tension "
                                 "(surface_tension.coefficient > 0) or shifting (shifting.method != 'none')")
            if (self.surface_tension.coefficient > 0.0
                    and _tension.MODELS.name(self.surface_tension.model) != "laplace-pressure"):
                raise ValueError("solver.scheme = 'projection' takes surface tension as the pressure of the free "
                                 "surface: set surface_tension.model = 'laplace-pressure' (with the CSF force the "
                                 "projection builds 3.4 times the Laplace pressure inside a drop)")
            if self.solver.warm_start:
                raise ValueError("solver.scheme = 'projection' solves the whole pressure every step: set "
                                 "solver.warm_start = false (it belongs to the position correction)")
        if self.phase_change.enabled and not self.heat.enabled:
            raise ValueError("phase_change.enabled needs heat.enabled = true (the enthalpy changes by conduction)")
        if self.time.dt_min >= self.time.dt_max:
            raise ValueError("time.dt_min must be below time.dt_max")
        if d.lo is not None and d.hi is not None:
            for i, b in enumerate(self.body):
                blo, bhi = self._body_extent(b)
                for ax in range(3):
                    if not d.periodic[ax] and (blo[ax] < d.lo[ax] - 1e-12 or bhi[ax] > d.hi[ax] + 1e-12):
                        raise ValueError(f"body[{i}] reaches outside the domain on the {'xyz'[ax]} axis "
                                         f"([{blo[ax]:g}, {bhi[ax]:g}] m against domain [{d.lo[ax]:g}, {d.hi[ax]:g}] m)")
        inlets = []
        if self.inlet and self.relaxation.time > 0:
            raise ValueError("relaxation.time > 0 with an [[inlet]]: the settling before t = 0 would move the "
                             "inlet's held buffer; relax a case without inlets")
        for i, sec in enumerate(self.inlet):
            if d.lo is None:
                raise ValueError(f"inlet[{i}] needs domain.lo and domain.hi (the liquid it brings must stay in a "
                                 "domain given beforehand)")
            ilo, ihi = _inflow.Inlet.from_section(sec, dx, self.h, self.fluid.temperature_C).buffer_extent()
            for ax in range(3):
                if not d.periodic[ax] and (ilo[ax] < d.lo[ax] - 1e-12 or ihi[ax] > d.hi[ax] + 1e-12):
                    raise ValueError(f"inlet[{i}]'s buffer (the held layers behind the opening) reaches outside the "
                                     f"domain on the {'xyz'[ax]} axis ([{ilo[ax]:g}, {ihi[ax]:g}] m against domain "
                                     f"[{d.lo[ax]:g}, {d.hi[ax]:g}] m)")
            inlets.append((ilo, ihi))
        for i, w in enumerate(self.wall):
            if isinstance(w, BoxWall) and not any(_overlaps(e, (w.lo, w.hi), w)
                                                  for e in [self._body_extent(b) for b in self.body] + inlets):
                raise ValueError(f"wall[{i}] (a box from {list(w.lo)} to {list(w.hi)} m) holds none of the liquid "
                                 "bodies: a box wall is a container, and its inside must overlap a [[body]] or "
                                 "an [[inlet]]")
        n_est = self.estimated_particles()
        if n_est > self.numerics.max_particles:
            raise ValueError(f"about {n_est:.3g} particles at numerics.dx = {dx:g} m, more than numerics.max_particles = "
                             f"{self.numerics.max_particles}; use a coarser spacing or raise the limit")
        return self

    def estimated_particles(self) -> float:
        """Liquid plus wall particles from the geometry, before any array is allocated."""
        dx = self.numerics.dx
        layers = self.wall_layers
        n = 0.0
        for i, b in enumerate(self.body):
            if isinstance(b, MeshBody):
                lo, hi = _as_value_error(_mesh.extent, b, f"body[{i}].file")
                vol = float(np.prod(hi - lo))
            else:
                vol = (4.0 / 3.0 * math.pi * b.radius ** 3 if isinstance(b, SphereBody)
                       else float(np.prod(np.asarray(b.hi) - np.asarray(b.lo))))
            n += vol / dx ** 3
        for sec in self.inlet:
            inlet = _inflow.Inlet.from_section(sec, dx, self.h, 0.0)
            n += inlet.layers * inlet.pattern.shape[0]   # its buffer at the start
        for i, w in enumerate(self.wall):
            if isinstance(w, MeshWall):
                lo, hi = _as_value_error(_mesh.extent, w, f"wall[{i}].file")
                size = hi - lo + 2 * layers * dx
                n += float(np.prod(size) - np.prod(np.maximum(hi - lo - 2 * layers * dx, 0.0))) / dx ** 3
            elif isinstance(w, BoxWall):
                size = np.asarray(w.hi) - np.asarray(w.lo) + 2 * layers * dx
                n += float(np.prod(size) - np.prod(np.asarray(w.hi) - np.asarray(w.lo))) / dx ** 3
            else:
                n += (w.length + 2 * layers * dx) * (w.width + 2 * layers * dx) * layers * dx / dx ** 3
        return n

    @staticmethod
    def _body_extent(b):
        if isinstance(b, MeshBody):
            return _as_value_error(_mesh.extent, b, "body.file")
        return sphere_extent(b) if isinstance(b, SphereBody) else box_extent(b)

    # derived quantities -------------------------------------------------------------
    @property
    def h(self) -> float:
        """The smoothing length h [m]: ``numerics.h_over_dx * numerics.dx`` (kernel support 2h)."""
        return self.numerics.h_over_dx * self.numerics.dx

    @property
    def wall_layers(self) -> int:
        """Layers of wall particles [-]: ``numerics.wall_layers``, or enough to fill 2h where 0."""
        n = self.numerics.wall_layers
        return n if n > 0 else int(math.ceil(2.0 * self.numerics.h_over_dx - 1e-9))


# ------------------------------------------------------------------------------------
# loading, overrides, errors


def builtin_cases() -> dict[str, Path]:
    """The built-in cases: name -> path of its TOML file (inside the installed package).

    ``shizuku cases`` lists them with their descriptions; ``load_case(name)`` reads one and
    ``shizuku new NAME --from CASE`` copies one, commented, to start a case of your own."""
    root = resources.files("shizuku") / "cases"
    return {Path(p.name).stem: Path(str(p)) for p in root.iterdir() if p.name.endswith(".toml")}


def resolve_case_path(case: str | Path) -> Path:
    p = Path(case)
    if p.suffix == ".toml" or p.exists() or "/" in str(case):
        if not p.exists():
            raise CaseError(f"case file {str(p)!r} does not exist.")
        if p.is_dir():
            raise CaseError(f"{str(p)!r} is a directory, not a TOML case file.")
        return p
    cases = builtin_cases()
    if str(case) not in cases:
        raise CaseError(f"unknown case {str(case)!r}{did_you_mean(case, cases)}: it is neither a built-in case "
                        f"({', '.join(sorted(cases))}) nor an existing TOML file.")
    return cases[str(case)]


def _parse_value(text: str) -> Any:
    """Parse the right-hand side of --set as a TOML value; bare words are strings."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def apply_overrides(tree: dict, overrides: list[str] | dict | None, source: str) -> dict:
    if not overrides:
        return tree
    items = overrides.items() if isinstance(overrides, dict) else [split_override(o, source) for o in overrides]
    for key, value in items:
        if isinstance(value, str) and not isinstance(overrides, dict):
            value = _parse_value(value)
        parts = key.split(".")
        node: Any = tree
        for i, part in enumerate(parts[:-1]):
            if isinstance(node, list):
                try:
                    node = node[int(part)]
                except (ValueError, IndexError):
                    raise CaseError(f"{source}: override {key!r}: {part!r} is not a valid index into "
                                    f"{'.'.join(parts[:i])!r}.") from None
            else:
                node = node.setdefault(part, {})
                if not isinstance(node, (dict, list)):
                    raise CaseError(f"{source}: override {key!r}: {'.'.join(parts[:i + 1])!r} is a value, not a section.")
        last = parts[-1]
        if isinstance(node, list):
            try:
                node[int(last)] = value
            except (ValueError, IndexError):
                raise CaseError(f"{source}: override {key!r}: bad index {last!r}.") from None
        else:
            node[last] = value
    return tree


def split_override(text: str, source: str = "--set") -> tuple[str, str]:
    """(section.key, value text) of one --set override, or a CaseError naming ``source``."""
    if "=" not in text:
        raise CaseError(f"{source}: override {text!r} must have the form section.key=value.")
    k, v = text.split("=", 1)
    k = k.strip()
    if not k or "." not in k:
        raise CaseError(f"{source}: override {text!r} must name a section and a key, e.g. fluid.viscosity=1e-3.")
    return k, v.strip()


_SHAPE_TAGS = ("box", "sphere", "plane")   # the tags pydantic puts in the location of a body or wall


def _models_in(annotation) -> list[type[BaseModel]]:
    """The pydantic models an annotation holds (itself, a list's items, a union's members)."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    return [m for a in get_args(annotation) for m in _models_in(a)]


def known_keys(loc: tuple) -> list[str]:
    """The keys the schema allows beside the last part of ``loc`` (a pydantic error location,
    e.g. ('fluid', 'viscosty') or ('body', 0, 'sphere', 'radiuss'))."""
    models: list[type[BaseModel]] = [Config]
    for part in loc[:-1]:
        if isinstance(part, int):
            continue
        if part in _SHAPE_TAGS:
            models = [m for m in models if m.model_fields.get("shape") and m.model_fields["shape"].default == part]
            continue
        models = [n for m in models if part in m.model_fields for n in _models_in(m.model_fields[part].annotation)]
    return sorted({k for m in models for k in m.model_fields})


def did_you_mean(word: str, choices) -> str:
    """' (did you mean 'x'?)' for the closest of ``choices`` to ``word``, or ''."""
    close = difflib.get_close_matches(str(word), list(choices), n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def format_validation_error(err: ValidationError, source: str, overridden: tuple[str, ...] = ()) -> str:
    """One paragraph for all of a validation's errors.  ``overridden``: the keys set from the
    command line (--set); an error at one of them names the command line, not the file."""
    msgs = []
    from_command_line = []
    for e in err.errors():
        loc = ".".join(str(p) for p in e["loc"] if not (isinstance(p, str) and p in _SHAPE_TAGS))
        from_command_line.append(any(loc == k or loc.startswith(k + ".") for k in overridden))
        msg = e["msg"]
        if e["type"] == "extra_forbidden":
            what = "section" if len(e["loc"]) == 1 else "key"
            msg = (f"unknown {what}{did_you_mean(e['loc'][-1], known_keys(tuple(e['loc'])))} (not part of the case "
                   "schema; see `shizuku check` or docs/case-reference.md)")
        elif e["type"] in ("union_tag_not_found", "union_tag_invalid"):
            tags = e.get("ctx", {}).get("expected_tags") or "'box', 'sphere'"
            msg = (f"needs a shape key, one of {tags}" if e["type"] == "union_tag_not_found"
                   else f"shape must be one of {tags} (got {e['ctx'].get('tag')!r})")
            e = {**e, "input": None}
        elif e["type"] == "model_type" and isinstance(e.get("input"), (str, int, float, bool, list)):
            msg = "must be a table (a [section] of keys), not a value"
        elif e["type"] == "list_type" and loc in ("body", "wall"):
            msg = f"must be an array of tables ([[{loc}]] blocks of keys), not a value"
        elif msg.startswith("Value error, "):
            msg = msg[len("Value error, "):]
        inp = e.get("input")
        shown = f" (got {inp!r})" if e["type"] != "extra_forbidden" and not isinstance(inp, (dict, list)) and inp is not None else ""
        where = "--set " if from_command_line[-1] else ""
        msgs.append(f"{where}key '{loc}': {msg}{shown}" if loc else msg)
    if from_command_line and all(from_command_line):
        return f"invalid override on the command line (case file {source}): " + "; ".join(msgs) + "."
    return f"invalid case file {source}: " + "; ".join(msgs) + "."


def config_from_tree(tree: dict, source: str, overridden: tuple[str, ...] = ()) -> Config:
    """Validate a case tree; ``overridden``: the keys that came from --set (for the message)."""
    try:
        return Config.model_validate(tree)
    except ValidationError as err:
        raise CaseError(format_validation_error(err, source, overridden)) from None


def load_case(case: str | Path, overrides: list[str] | dict | None = None) -> Config:
    """Read, override and validate a case and return its :class:`Config`.

    Args:
        case: a built-in case name (:func:`builtin_cases`) or the path of a TOML case file.
        overrides: changes applied before validation, as a mapping ``{"section.key": value}``
            (``{"numerics.dx": 2e-4, "body.0.radius": 1e-3}``: array-of-table entries by index)
            or as ``["section.key=value", ...]`` strings with TOML values, as ``--set`` takes them.
            Values are in the keys' units (``docs/case-reference.md``).

    Raises:
        CaseError: a missing or unreadable file, TOML syntax (with its line and column), an
            unknown section or key (with the nearest known name), a value of the wrong type or out
            of range, or an inconsistent case; the message names the file and the key.
    """
    path = resolve_case_path(case)
    try:
        tree = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as err:
        raise CaseError(f"case file {str(path)!r} is not valid TOML: {err}.") from None
    except OSError as err:
        raise CaseError(f"case file {str(path)!r} cannot be read: {err.strerror}.") from None
    tree = apply_overrides(tree, overrides, str(path))
    _resolve_mesh_files(tree, path.parent)
    return config_from_tree(tree, str(path), override_keys(overrides))


def _resolve_mesh_files(tree: dict, folder: Path) -> None:
    """A mesh ``file`` given relative to the case file becomes an absolute path (so a run's
    config.toml, written elsewhere, still finds it)."""
    for section in ("body", "wall"):
        entries = tree.get(section)
        if not isinstance(entries, list):
            continue
        for e in entries:
            if isinstance(e, dict) and isinstance(e.get("file"), str) and not Path(e["file"]).is_absolute():
                e["file"] = str((folder / e["file"]).resolve())


def override_keys(overrides: list[str] | dict | None) -> tuple[str, ...]:
    """The section.key paths an override list or mapping sets."""
    if not overrides:
        return ()
    if isinstance(overrides, dict):
        return tuple(overrides)
    return tuple(split_override(o)[0] for o in overrides)


def config_to_toml(cfg: Config) -> str:
    """The case as TOML text (every key, resolved; unset optional keys left out): what a run
    writes as ``config.toml`` and what :func:`load_case` reads back to the same :class:`Config`."""
    import tomli_w

    data = cfg.model_dump(mode="json", exclude_none=True)
    return tomli_w.dumps(data)


def _toml_value(value) -> str:
    """``value`` as a TOML value (tomli_w's spelling: true/false, quoted strings, lists, inf)."""
    import tomli_w

    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    return tomli_w.dumps({"v": value}).split("=", 1)[1].strip()


def describe(cfg: Config) -> str:
    """The fully resolved configuration as a valid TOML case file that runs unchanged: every key
    with its value, and as a comment its unit, default and meaning (a key without a value, whose
    default is derived, is commented out)."""
    lines: list[str] = []

    def emit(model: BaseModel, header: str):
        lines.append(header)
        for name, field in type(model).model_fields.items():
            val = getattr(model, name)
            if isinstance(val, BaseModel) or (isinstance(val, list) and val and isinstance(val[0], BaseModel)):
                continue
            extra = field.json_schema_extra if isinstance(field.json_schema_extra, dict) else {}
            unit = extra.get("unit", "-")
            default = ("required" if field.is_required() else "unset" if field.default is None
                       else _toml_value(field.default))
            note = f"# [{unit}] default {default}: {field.description or ''}"
            if val is None:
                lines.append(f"# {name} = (unset){'':<19} {note}")
            else:
                lines.append(f"{name:<24} = {_toml_value(val):<28} {note}")
        lines.append("")

    for name in ("case", "numerics", "time", "solver", "shifting", "surface_tension", "physics", "fluid", "heat",
                 "phase_change", "domain", "relaxation", "output"):
        emit(getattr(cfg, name), f"[{name}]")
    for i, b in enumerate(cfg.body):
        emit(b, f"[[body]]  # {i}")
    for i, w in enumerate(cfg.wall):
        emit(w, f"[[wall]]  # {i}")
    for i, o in enumerate(cfg.inlet):
        emit(o, f"[[inlet]]  # {i}")
    for i, o in enumerate(cfg.outlet):
        emit(o, f"[[outlet]]  # {i}")
    lines.append(f"# derived: h = {cfg.h:.6g} m, kernel support 2h = {2 * cfg.h:.6g} m, wall layers = {cfg.wall_layers}")
    return "\n".join(lines)


def reference_markdown() -> str:
    """The case-file reference (every key, default, unit, meaning), generated from the schema."""
    out = ["# Case file reference", "",
           "Generated from `shizuku.config` (`python -m shizuku.config > docs/case-reference.md`). "
           "SI units; temperatures in degrees Celsius (keys ending in `_C`). Unknown keys are errors.", ""]
    sections = [("case", CaseSection), ("numerics", NumericsSection), ("time", TimeSection),
                ("solver", SolverSection), ("shifting", ShiftingSection), ("surface_tension", SurfaceTensionSection),
                ("physics", PhysicsSection), ("fluid", FluidSection), ("heat", HeatSection),
                ("phase_change", PhaseChangeSection), ("domain", DomainSection), ("relaxation", RelaxationSection),
                ("output", OutputSection),
                ("[body] shape = \"box\"", BoxBody), ("[body] shape = \"sphere\"", SphereBody),
                ("[body] shape = \"mesh\"", MeshBody),
                ("[wall] shape = \"box\"", BoxWall), ("[wall] shape = \"plane\"", PlaneWall),
                ("[wall] shape = \"mesh\"", MeshWall), ("[inlet]", Inlet), ("[outlet] shape = \"box\"", Outlet)]
    for title, model in sections:
        out += [f"## [{title}]", "", "| key | default | unit | meaning |", "|---|---|---|---|"]
        for name, f in model.model_fields.items():
            if name == "shape" and model is not Inlet:
                continue
            unit = (f.json_schema_extra or {}).get("unit", "-") if isinstance(f.json_schema_extra, dict) else "-"
            default = "required" if f.is_required() else repr(f.default)
            out.append(f"| `{name}` | `{default}` | {unit} | {f.description or ''} |")
        out.append("")
    return "\n".join(out)


if __name__ == "__main__":
    print(reference_markdown())
