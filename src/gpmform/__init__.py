"""gpmform: energy-optimal formation trajectories with the Gauss pseudospectral method.

The optimal-control engine lives in :mod:`gpmform.ocp`; it knows nothing about quadrotors.
The public face of the planner::

    import gpmform
    plan = gpmform.plan("seed")          # or a Scenario, or a TOML path
    plan.summary["status"]               # "verified", "unverified" or "failed"
    plan.write("out/seed")               # the plan folder (data files)
    gpmform.read_plan("out/seed")        # the same record, read back
"""

__version__ = "0.1.0"

#: public names and the module each comes from, imported on first use (so that
#: ``gpmform --version`` and Ctrl-C during start-up do not wait for CasADi)
_LAZY = {
    "plan": "planning",
    "Plan": "planfolder",
    "PlanFolderError": "planfolder",
    "read_plan": "planfolder",
    "PlanningError": "planning",
    "Replanner": "replan",
    "Scenario": "scenario",
    "ScenarioError": "scenario",
    "load_scenario": "scenario",
}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module 'gpmform' has no attribute {name!r}")


__all__ = [
    "__version__",
    "plan",
    "Plan",
    "PlanFolderError",
    "PlanningError",
    "read_plan",
    "Replanner",
    "load_scenario",
    "Scenario",
    "ScenarioError",
]
