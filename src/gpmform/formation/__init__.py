"""Formation layer: geometry, the shared model, the transformed and joint formulations, the
obstacle-aware initial guess. Builds :class:`gpmform.ocp.Problem` objects from a scenario.
"""

from .geometry import triangle_offsets, vehicle_names
from .guess import (
    Disk,
    GuessPath,
    TerrainFollow,
    guess_function,
    shortest_path,
    straight_guess,
    timed_guess,
)
from .joint import build_joint, joint_guess_from_transformed
from .model import FormationModel, build_model
from .transformed import build_transformed

__all__ = [
    "FormationModel",
    "build_model",
    "build_transformed",
    "build_joint",
    "joint_guess_from_transformed",
    "triangle_offsets",
    "vehicle_names",
    "Disk",
    "GuessPath",
    "shortest_path",
    "timed_guess",
    "straight_guess",
    "TerrainFollow",
    "guess_function",
]
