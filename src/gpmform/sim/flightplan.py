"""What the simulator flies: a plan's sampled trajectory, rebuilt from memory or from disk.

``gpmform plan`` writes ``scenario.json`` (the parsed scenario table) and ``plan.npz``
(sampled states and controls, the offsets and the solved phase) next to ``summary.json``;
:func:`load_plan` rebuilds a :class:`FlightPlan` from them without re-solving.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gpmform.formation import FormationModel, build_model
from gpmform.scenario import Scenario, ScenarioError, scenario_from_dict

__all__ = ["FlightPlan", "PlanFileError", "flight_plan", "load_plan"]


class PlanFileError(ValueError):
    """A plan directory that cannot be read; the message says which file and the fix."""


@dataclass
class FlightPlan:
    """A plan as the simulator sees it. Dimensions: V vehicles (leader first), M samples.

    Attributes
    ----------
    t : ndarray, shape (M,)          sample times [s], uniform
    states : ndarray, shape (V, M, 12)
    controls : ndarray, shape (V, M, 4)
    model : FormationModel
    formulation : str                ``"transformed"`` or ``"joint"``
    phase : PhaseSolution or None    the solved phase (for :func:`propagation_check`)
    """

    t: np.ndarray
    states: np.ndarray
    controls: np.ndarray
    model: FormationModel
    formulation: str
    phase: Any = None

    @property
    def scenario(self) -> Scenario:
        return self.model.scenario

    @property
    def vehicle_names(self) -> list[str]:
        return self.model.names

    @property
    def offsets(self) -> np.ndarray:
        return self.model.offsets

    @property
    def n_vehicles(self) -> int:
        return self.states.shape[0]

    def payload(self) -> dict[str, Any]:
        """Plain data (dicts and arrays) from which :meth:`from_payload` rebuilds the plan.

        This, not the plan, is what travels to Dask workers: the model holds CasADi
        functions, which are rebuilt (once per process) on the other side.
        """
        return {
            "scenario": self.scenario.source,
            "t": self.t,
            "states": self.states,
            "controls": self.controls,
            "formulation": self.formulation,
        }

    @classmethod
    def from_payload(cls, p: dict[str, Any]) -> FlightPlan:
        model = build_model(scenario_from_dict(p["scenario"]))
        return cls(p["t"], p["states"], p["controls"], model, p["formulation"])


def flight_plan(plan: Any) -> FlightPlan:
    """A :class:`FlightPlan` from a :class:`gpmform.Plan` (or a FlightPlan, returned as is)."""
    if isinstance(plan, FlightPlan):
        return plan
    return FlightPlan(
        np.asarray(plan.t),
        np.asarray(plan.states),
        np.asarray(plan.controls),
        plan.model,
        plan.formulation,
        plan.solution.phase(),
    )


def load_plan(directory: str | Path) -> FlightPlan:
    """Rebuild the plan written by ``gpmform plan --out DIRECTORY``.

    Raises
    ------
    PlanFileError
        ``summary.json``, ``scenario.json`` or ``plan.npz`` missing or unreadable.
    """
    d = Path(directory)
    if not d.is_dir():
        raise PlanFileError(f"{str(d)!r} is not a directory; give the --out of `gpmform plan`")
    scn_path, npz_path = d / "scenario.json", d / "plan.npz"
    _check_summary(d / "summary.json")
    for p in (scn_path, npz_path):
        if not p.is_file():
            raise PlanFileError(
                f"{str(p)!r} not found; write the plan with `gpmform plan ... --out {d}` "
                "(this version saves scenario.json and plan.npz)"
            )
    try:
        source = json.loads(scn_path.read_text(encoding="utf-8"))
        scn = scenario_from_dict(source)
    except (OSError, ValueError) as exc:
        msg = str(exc) if isinstance(exc, ScenarioError) else f"{type(exc).__name__}: {exc}"
        raise PlanFileError(f"{str(scn_path)!r}: {msg}") from None
    try:
        with np.load(npz_path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except (OSError, ValueError) as exc:
        raise PlanFileError(f"{str(npz_path)!r} is not a readable plan.npz ({exc})") from None
    for key in ("t", "states", "controls", "formulation"):
        if key not in data:
            raise PlanFileError(f"{str(npz_path)!r} has no {key!r}; re-run `gpmform plan`")
    model = build_model(scn)
    if data["states"].shape[0] != model.n_vehicles:
        raise PlanFileError(
            f"{str(npz_path)!r} holds {data['states'].shape[0]} vehicles but the scenario "
            f"has {model.n_vehicles}; the two files come from different plans"
        )
    return FlightPlan(
        data["t"],
        data["states"],
        data["controls"],
        model,
        str(data["formulation"]),
        _phase_from_npz(data),
    )


def _check_summary(f: Path) -> None:
    """A plan folder is complete only with a whole summary.json (written last of the data)."""
    if not f.is_file():
        raise PlanFileError(f"{str(f)!r} not found; re-run `gpmform plan ... --out {f.parent}`")
    try:
        data = json.loads(f.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise PlanFileError(
            f"{str(f)!r} is not valid JSON ({exc}); the plan folder is incomplete: re-run "
            "`gpmform plan`"
        ) from None
    if not isinstance(data, dict) or "status" not in data:
        raise PlanFileError(f"{str(f)!r} is not a plan summary; re-run `gpmform plan`")


def _phase_from_npz(data: dict[str, np.ndarray]) -> Any:
    if "mesh_fractions" not in data:
        return None
    from gpmform.ocp import Mesh
    from gpmform.ocp.solution import PhaseSolution

    mesh = Mesh(tuple(data["mesh_fractions"].tolist()), tuple(data["mesh_orders"].tolist()))
    t0, tf = data["phase_t0_tf"].tolist()
    return PhaseSolution(
        name=str(data["phase_name"]),
        state_names=tuple(str(s) for s in data["phase_state_names"]),
        control_names=tuple(str(s) for s in data["phase_control_names"]),
        mesh=mesh,
        t0=float(t0),
        tf=float(tf),
        **{
            k: data[f"phase_{k}"]
            for k in (
                "t_points",
                "x_points",
                "t_nodes",
                "x_nodes",
                "u_nodes",
                "costate_nodes",
                "costate_t0",
                "costate_tf",
                "hamiltonian_nodes",
            )
        },
    )
