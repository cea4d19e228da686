"""Case metrics for summary.json, diagnostics columns, plots and validation rows, by
``case.analysis``: each name is registered in :data:`ANALYSES` with everything it brings
(:class:`CaseAnalysis`), its functions in the module of its kind of case (tank, drops, thermal,
film).  Each metric function gets the configuration and the particle state and returns a flat
dict of JSON-serialisable numbers; the run loop adds the metrics common to every case.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from ..registry import Registry
from ..state import ParticleState
from .drops import (check_collision, check_oscillating_drop, check_sessile, check_static_drop, colour_grid,
                    colour_volume, damping_time, drop_monitor, droplet, droplet_initial, kernel_slice_moment,
                    level_set_area, oscillation_period, oscillation_start, sessile, sessile_monitor, spherical_cap,
                    total_mean_curvature)
from .film import film, film_monitor
from .tank import check_hydrostatic, check_poiseuille, dam_break, hydrostatic, poiseuille, poiseuille_velocity
from .thermal import (_slab_setup, check_conduction, check_energy, check_stefan, conduction_slab, enthalpy_budget,
                      neumann_lambda, slab_temperature, stefan, stefan_monitor, stefan_reference)

__all__ = ["ANALYSES", "CaseAnalysis", "analyse", "monitor", "initial_values", "colour_grid", "colour_volume",
           "damping_time", "drop_monitor", "kernel_slice_moment", "level_set_area", "oscillation_period",
           "oscillation_start", "spherical_cap", "total_mean_curvature", "film_monitor", "poiseuille_velocity",
           "neumann_lambda", "slab_temperature", "stefan_reference", "_slab_setup"]


@dataclass(frozen=True)
class CaseAnalysis:
    """Everything a case's ``case.analysis`` name brings, in one place: its summary.json metrics,
    diagnostics columns, values taken at t = 0, the plots of ``shizuku plot`` and the camera of
    ``shizuku render`` and the rows of ``shizuku validate`` that run its cases."""

    final: Callable                    # (cfg, state, t, diagnostics, initial) -> summary.json metrics
    monitor: Callable | None = None    # (cfg, state) -> diagnostics columns of one output row
    initial: Callable | None = None    # (cfg, state) -> values at t = 0 (kept in the checkpoint)
    plots: tuple = ()                  # (file stem, diagnostics columns, axis label) per plot
    view: str = "iso"                  # render's default camera (viz.VIEWS)
    checks: tuple = ()                 # validation rows (quick, out) -> rows.Check of its cases


def _now(fn):
    """An analysis of the final state alone, as (cfg, s, t, diag, initial) -> dict."""
    return lambda cfg, s, t, diag=None, initial=None: fn(cfg, s, t)


# registry: case.analysis -> CaseAnalysis
ANALYSES = Registry("case analysis", {
    "none": CaseAnalysis(_now(lambda cfg, s, t: {})),
    "hydrostatic": CaseAnalysis(_now(lambda cfg, s, t: hydrostatic(cfg, s)), hydrostatic, checks=(check_hydrostatic,),
                                plots=(("pressure_error", ["pressure_rms_error", "pressure_max_error"],
                                        "pressure error / rho g H [-]"),)),
    "poiseuille": CaseAnalysis(_now(poiseuille), view="xz", checks=(check_poiseuille,)),
    "dam-break": CaseAnalysis(_now(lambda cfg, s, t: dam_break(cfg, s))),
    "conduction-slab": CaseAnalysis(_now(conduction_slab), checks=(check_conduction,)),
    "droplet": CaseAnalysis(droplet, drop_monitor, droplet_initial, view="xz",
                            checks=(check_static_drop, check_oscillating_drop, check_collision), plots=(
        ("drop_axes", ["axis_a", "axis_b", "axis_c", "axis_x", "axis_yz"], "semi-axis [m]"),
        ("aspect_ratio", ["aspect_ratio"], "longest / shortest axis [-]"),
        ("spread", ["spread_diameter"], "spread diameter [m]"),
        ("pressure_inside", ["pressure_inside"], "mean P inside the drop [Pa]"))),
    "stefan": CaseAnalysis(stefan, stefan_monitor, plots=(("front", ["front_position"], "frozen depth [m]"),),
                           checks=(check_stefan,)),
    "enthalpy": CaseAnalysis(enthalpy_budget, checks=(check_energy,)),
    "film": CaseAnalysis(film, film_monitor, plots=(
        ("front", ["front_position"], "front position along the slope [m]"),
        ("front_width", ["front_width"], "front width across the slope [m]"),
        ("front_streams", ["front_streams"], "separate streams at the front [-]"))),
    "sessile": CaseAnalysis(sessile, sessile_monitor, view="xz", checks=(check_sessile,), plots=(
        ("contact_angle", ["contact_angle"], "contact angle, spherical-cap fit [deg]"),
        ("cap", ["cap_radius", "base_radius", "cap_height"], "cap radius, base radius, height [m]"))),
})


def analyse(cfg, s: ParticleState, t: float, diag: dict | None = None, initial: dict | None = None) -> dict:
    """The case's summary.json metrics (its registered CaseAnalysis.final)."""
    return ANALYSES[cfg.case.analysis].final(cfg, s, t, diag, initial)


def monitor(cfg, s: ParticleState) -> dict:
    """Case-specific diagnostics columns for one output row ({} for most cases)."""
    fn = ANALYSES[cfg.case.analysis].monitor
    return fn(cfg, s) if fn else {}


def initial_values(cfg, s: ParticleState) -> dict:
    """Reference values taken at t = 0 for the final analysis (stored in the checkpoint)."""
    fn = ANALYSES[cfg.case.analysis].initial
    return fn(cfg, s) if fn else {}
