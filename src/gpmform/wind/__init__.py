"""Wind models: the :class:`WindField` protocol, components and the hybrid field.

Every component except :class:`DrydenTurbulence` works on CasADi symbols (for the
optimiser) and NumPy values (for simulation). Imports nothing from :mod:`gpmform.ocp` or
any higher layer. Equations: ``docs/model.md``.
"""

from .base import WindField, direction_world, wind_at, wind_function, wind_rate
from .correlated import CorrelatedWind
from .dryden import DrydenTurbulence, low_altitude_intensities, low_altitude_scales
from .forecast import ForecastWind
from .gridded import GriddedWind, absolute_field, field_file, read_wind_field, resolve_field_path
from .gust import GustWind
from .hybrid import COMPONENT_ORDER, PROFILED, SEED_WIND, HybridWind, wind_from_dict
from .ramp import RampWind
from .random_wind import RandomWind, spectrum_one_sided
from .shear import LogProfile, LogWind, PowerProfile, ProfiledWind, ShearWind, height_above
from .steady import SteadyWind

__all__ = [
    "COMPONENT_ORDER",
    "PROFILED",
    "SEED_WIND",
    "CorrelatedWind",
    "DrydenTurbulence",
    "ForecastWind",
    "GriddedWind",
    "GustWind",
    "HybridWind",
    "LogProfile",
    "LogWind",
    "PowerProfile",
    "ProfiledWind",
    "RampWind",
    "RandomWind",
    "ShearWind",
    "SteadyWind",
    "WindField",
    "absolute_field",
    "direction_world",
    "field_file",
    "height_above",
    "low_altitude_intensities",
    "low_altitude_scales",
    "read_wind_field",
    "resolve_field_path",
    "spectrum_one_sided",
    "wind_at",
    "wind_from_dict",
    "wind_function",
    "wind_rate",
]
