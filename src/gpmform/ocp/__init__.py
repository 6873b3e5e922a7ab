"""gpmform.ocp: a general Gauss pseudospectral (Legendre-Gauss) optimal-control engine.

It knows optimal control, not quadrotors. Define a :class:`Problem`, give each phase a
:class:`Mesh`, and call :func:`solve` (optionally with hp mesh refinement).
"""

from .mesh import Mesh
from .nodes import differentiation_matrix, integration_matrix, lg_nodes
from .problem import Endpoint, Free, Phase, PhaseEnds, Problem, ProblemError, Vars
from .refine import (
    MESH_NOT_CONVERGED,
    RESTART_OPTIONS,
    MeshToleranceWarning,
    RefineOptions,
    estimate_errors,
    solve,
)
from .registry import SolverSpec, merge
from .solution import PhaseSolution, Simulation, Solution, join_phases
from .solvers import REGISTRY, SOLVERS, SolverError, default_options
from .transcription import COMPILE_MIN_VARIABLES, Transcription

__all__ = [
    "Problem",
    "Phase",
    "Free",
    "Vars",
    "Endpoint",
    "PhaseEnds",
    "ProblemError",
    "Mesh",
    "Transcription",
    "COMPILE_MIN_VARIABLES",
    "Solution",
    "PhaseSolution",
    "Simulation",
    "join_phases",
    "RefineOptions",
    "MeshToleranceWarning",
    "MESH_NOT_CONVERGED",
    "solve",
    "estimate_errors",
    "RESTART_OPTIONS",
    "SolverError",
    "SOLVERS",
    "REGISTRY",
    "SolverSpec",
    "merge",
    "default_options",
    "lg_nodes",
    "differentiation_matrix",
    "integration_matrix",
]
