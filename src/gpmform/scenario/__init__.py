"""Scenarios: the validated description of a planning job, loaded from TOML.

``load_scenario("seed")`` gives the built-in seed scenario; ``load_scenario(path)`` reads a
file. Unknown keys and bad values raise :class:`ScenarioError` with the key's path and the
fix, e.g. ``mission.duration_s must be > 0 (got -3); set the flight time in seconds``.
"""

from .schema import (
    BUILTIN_SCENARIOS,
    Formation,
    Limits,
    Mission,
    Scenario,
    ScenarioError,
    SolverSettings,
    Verification,
    load_scenario,
    scenario_from_dict,
    seed_toml_text,
)

__all__ = [
    "Scenario",
    "ScenarioError",
    "Mission",
    "Formation",
    "Limits",
    "SolverSettings",
    "Verification",
    "load_scenario",
    "scenario_from_dict",
    "BUILTIN_SCENARIOS",
    "seed_toml_text",
]
