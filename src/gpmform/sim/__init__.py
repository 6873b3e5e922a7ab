"""Flying the plan: open-loop propagation checks, closed-loop flight in a perturbed wind,
Monte Carlo robustness and scenario sweeps on Dask.

Takes the plan record (:class:`gpmform.Plan`, fresh or read with :func:`gpmform.read_plan`);
sits above the planner and below the CLI; nothing below imports it.
"""

from .cluster import dask_client, map_tasks
from .controller import TrackingController, TrackingGains, control_law
from .flight import Flight, fly
from .flight_wind import SuperposedWind, WindPerturbation, flight_wind
from .montecarlo import MonteCarloSettings, monte_carlo, run_one, write_monte_carlo
from .propagation import PropagationReport, phase_rhs, propagation_check
from .sweep import SweepError, parse_vary, sweep

__all__ = [
    "MonteCarloSettings",
    "SweepError",
    "control_law",
    "dask_client",
    "map_tasks",
    "monte_carlo",
    "parse_vary",
    "run_one",
    "sweep",
    "write_monte_carlo",
    "Flight",
    "PropagationReport",
    "SuperposedWind",
    "TrackingController",
    "TrackingGains",
    "WindPerturbation",
    "flight_wind",
    "fly",
    "phase_rhs",
    "propagation_check",
]
