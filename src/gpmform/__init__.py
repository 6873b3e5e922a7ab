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

from .planfolder import Plan, PlanFolderError, read_plan  # noqa: E402
from .planning import PlanningError, plan  # noqa: E402
from .replan import Replanner  # noqa: E402
from .scenario import Scenario, ScenarioError, load_scenario  # noqa: E402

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
