"""shizuku — 3D incompressible SPH for free-surface liquids with surface tension, heat transfer
and solidification (after Shigeta, Agawa, Hongo, Izawa & Fukunishi, Tohoku University).

    import shizuku
    cfg = shizuku.load_case("hydrostatic", overrides={"case.end_time": 0.2})
    res = shizuku.run(cfg, out="runs/hydro")
    res.summary["pressure_rms_error"], res.diagnostics["density_error_max"]
"""

from .kernel_cache import drop_stale as _drop_stale

_drop_stale()   # before any kernel is loaded: numba would reuse one compiled from older sources

from .config import Config, builtin_cases, config_to_toml, load_case  # noqa: E402
from .errors import CaseError, ShizukuError, SimulationError  # noqa: E402
from .run import Interrupted, Result, resume, run  # noqa: E402
from .state import FIELDS, ParticleState  # noqa: E402

__version__ = "0.1.0"
__all__ = ["load_case", "Config", "config_to_toml", "builtin_cases", "run", "resume", "Result",
           "ParticleState", "FIELDS", "ShizukuError", "CaseError", "SimulationError", "Interrupted",
           "__version__"]
