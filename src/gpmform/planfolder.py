"""The plan record and its folder: what planning produces and what report and sim read.

:class:`Plan` is one type for a plan fresh from :func:`gpmform.plan` and for a plan read
back from disk with :func:`read_plan`; the report, the simulator and the exports take it.

A plan folder (``format_version`` 2) holds:

==================  =========================================================================
``summary.json``    ``format_version``, status, formulation, solver, objective, the
                    verification table, timings
``plan.npz``        full-precision arrays: time, every vehicle's states, controls and rotor
                    speeds, the formation offsets, the formation error, the vehicle names,
                    the formation scale s(t) of a reconfiguring formation (``scale``, absent
                    otherwise) and the solved phase (nodes, costates, mesh)
``scenario.toml``   the scenario as given (its TOML text, or the TOML of its table when it
                    was built in Python); read back with the plan's formulation and solver
``trajectory.csv``  every vehicle's samples for tools that read CSV (never read back)
``wind_field.nc``  a copy of the gridded wind field (``[wind] field``), which the stored
                    scenario then names, so that the folder is read back on its own
==================  =========================================================================

:meth:`Plan.write` builds the whole folder beside its target and swaps it into place at
the end, holding a lock file (``.NAME.lock`` beside the folder, removed when the write
ends) so that a second writer of
the same folder stops at once; the previous plan stays intact until the new one is
complete, and what an interrupted writer left behind is cleaned by the next one.
Folders of format 1 (the same files with ``scenario.json``, no ``format_version``) load.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import os
import re
import shutil
import tempfile
import warnings
import zipfile
from collections.abc import Callable, Iterable, Iterator, Mapping, MutableMapping
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

from gpmform._files import atomic_path, current_umask, leftovers, put_back, swap_in, write_text
from gpmform._json import finite_or_null
from gpmform.ocp import Mesh, PhaseSolution
from gpmform.scenario import Scenario, ScenarioError, load_scenario, scenario_from_dict
from gpmform.scenario.heading import state_bounds
from gpmform.vehicle import CONTROL_NAMES, STATE_NAMES, RotorDataWarning
from gpmform.verify import Check

__all__ = [
    "FORMAT_VERSION",
    "Plan",
    "PlanFolderError",
    "PlanSummary",
    "check_out_dir",
    "read_plan",
    "writing",
]

#: The folder layout this version writes; :func:`read_plan` reads this one and format 1.
FORMAT_VERSION = 2

#: An extra output drawn into the folder being written: ``(plan, folder) -> files``, or an
#: object whose ``result()`` gives the files (work still running, waited for before the swap).
Output = Callable[["Plan", Path], Any]

_PHASE_ARRAYS = (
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


class PlanFolderError(ValueError):
    """A plan folder that cannot be read or written; the message names the file and the fix."""


# ---------------------------------------------------------------------- the summary
@dataclass(eq=False)
class PlanSummary(MutableMapping[str, Any]):
    """What ``summary.json`` holds, typed: one attribute per entry (None where a plan has
    none), in the file's order; entries this version does not know (a newer writer's) are
    kept in ``extra`` and written back. It is also a mapping of the entries a plan has
    (set ones, None included: a failed plan's ``objective`` is null in the file),
    ``summary["objective"]`` as ``summary.objective``, so ``summary.json`` is written from
    it (``dict(summary)``) and read back into it (:meth:`from_dict`).

    The values are the plan's: status ``"verified"``, ``"unverified"`` or ``"failed"``,
    the seed's J (``objective``, N^2 s), the NLP's, the dense grid's, times [s], counts,
    the energy table (``gpmform.energy.energy_summary``), per-vehicle extremes, the
    verification table, and what each planning stage adds (``phases``, ``screened_rows``,
    ``free_time_start``, ``replan``, ``robust``, ...); docs/quickstart.md lists them.
    """

    status: str | None = None
    scenario: str | None = None
    formulation: str | None = None
    solver: str | None = None
    solver_status: str | None = None
    objective: float | None = None
    objective_weights: dict[str, float] | None = None
    duration_s: float | None = None
    nlp_objective: float | None = None
    objective_dense_grid: float | None = None
    energy: dict[str, Any] | None = None
    rotor_coefficient_energy_J: float | None = None
    solve_time_s: float | None = None
    build_time_s: float | None = None
    compiled: bool | None = None
    iterations: int | None = None
    nodes: int | None = None
    segments: int | None = None
    nlp_variables: int | None = None
    nlp_constraints: int | None = None
    mesh_iterations: int | None = None
    mesh_error_estimate: float | None = None
    refinement_stopped_by: str | None = None
    vehicles: list[str] | None = None
    formation_frame: str | None = None
    formation_shape: str | None = None
    min_scale: float | None = None
    energy_by_vehicle: list[dict[str, Any]] | None = None
    per_vehicle: list[dict[str, Any]] | None = None
    max_dynamics_residual: float | None = None
    max_bound_violation: float | None = None
    min_obstacle_clearance_m: float | None = None
    min_terrain_clearance_m: float | None = None
    min_separation_m: float | None = None
    max_formation_error_m: float | None = None
    terminal_position_error_m: float | None = None
    verification: dict[str, Any] | None = None
    timings_s: dict[str, float] | None = None
    phases: list[dict[str, Any]] | None = None
    failure: str | None = None
    stop_note: str | None = None
    incomplete_stages: list[str] | None = None
    free_time_start: dict[str, Any] | None = None
    guess_note: str | None = None
    warm_start: bool | None = None
    screened_rows: dict[str, Any] | None = None
    replan: dict[str, Any] | None = None
    robust: dict[str, Any] | None = None
    extra: dict[str, Any] = field(default_factory=dict)
    _present: set[str] = field(default_factory=set, repr=False)

    def __post_init__(self) -> None:  # the entries given to the constructor
        self._present.update(n for n in _SUMMARY_FIELDS if getattr(self, n) is not None)

    def __setattr__(self, name: str, value: Any) -> None:
        object.__setattr__(self, name, value)
        if name in _SUMMARY_FIELDS and "_present" in self.__dict__:
            self._present.add(name)  # an entry once set, None included

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> PlanSummary:
        """The summary of a mapping (``summary.json`` read back, or a planner's entries)."""
        out = cls()
        for k, v in d.items():
            out[k] = v
        return out

    def to_dict(self) -> dict[str, Any]:
        """The entries as a plain dict, in the file's order."""
        return dict(self.items())

    # the mapping of the entries a plan has
    def _known(self, key: str) -> bool:
        return key in _SUMMARY_FIELDS

    def __getitem__(self, key: str) -> Any:
        if self._known(key):
            if key not in self._present:
                raise KeyError(key)
            return getattr(self, key)
        return self.extra[key]

    def __setitem__(self, key: str, value: Any) -> None:
        if not isinstance(key, str):
            raise TypeError(f"summary keys are strings (got {key!r})")
        if self._known(key):
            setattr(self, key, value)
        else:
            self.extra[key] = value

    def __delitem__(self, key: str) -> None:
        if self._known(key):
            if key not in self._present:
                raise KeyError(key)
            object.__setattr__(self, key, None)
            self._present.discard(key)
        else:
            del self.extra[key]

    def __iter__(self) -> Iterator[str]:
        for name in _SUMMARY_FIELDS:
            if name in self._present:
                yield name
        yield from self.extra

    def copy(self) -> PlanSummary:
        """A copy whose entries can change apart (the values themselves are shared)."""
        return PlanSummary.from_dict(self)

    __copy__ = copy

    def __len__(self) -> int:
        return sum(1 for _ in self)

    def __repr__(self) -> str:
        return f"PlanSummary({self.to_dict()!r})"


#: the entries of a summary that are attributes (``extra`` holds the rest)
_SUMMARY_FIELDS = tuple(f.name for f in fields(PlanSummary) if f.name not in ("extra", "_present"))


# ---------------------------------------------------------------------- the record
@dataclass(eq=False)
class Plan:
    """A solved formation plan, verified (or not), sampled on the verification grid.

    Dimensions: V vehicles (leader first), M samples.

    Attributes
    ----------
    scenario : Scenario
        The scenario, with the formulation and solver the plan was made with.
    formulation, solver : str
        ``"transformed"`` or ``"joint"``; ``"ipopt"`` or ``"sqp"``.
    t : ndarray, shape (M,)
        Sample times [s], uniform.
    vehicle_names : list of str, (V,)
    states : ndarray, shape (V, M, 12)
        x, y, z [m], vx, vy, vz [m/s], phi, theta, psi [rad], their rates [rad/s].
    controls : ndarray, shape (V, M, 4)
        U1 [N], U2, U3, U4 [N m].
    rotor_speeds : ndarray, shape (V, M, 4)
        [rad/s].
    offsets : ndarray, shape (V, 3)
        The formation's offsets p_leader - p_i [m].
    formation_error : ndarray, shape (V, M, 3)
        Each vehicle's deviation from its slot [m], as the verification measured it.
    scale : ndarray, shape (M,), or None
        The formation scale s(t) multiplying every slot (``formation.scale_min < 1``);
        None for a rigid formation (s = 1).
    checks : list of Check
        The verification table.
    summary : PlanSummary
        What ``summary.json`` holds (a plain mapping given here is made one).
    phase : PhaseSolution or None
        The solved phase (nodes, costates, mesh); the transformed plan's is the leader's.
    solution : ocp.Solution or None
        The engine's solution; only on a plan fresh from the planner (not saved).
    details : dict
        The verification's arrays and extremes (fresh plans; a read plan has the
        formation error only).
    path : Path or None
        The folder a plan was read from.
    notes : list of str
        What a reader should know about this plan (shown in the report).
    """

    scenario: Scenario
    formulation: str
    solver: str
    t: np.ndarray
    vehicle_names: list[str]
    states: np.ndarray
    controls: np.ndarray
    rotor_speeds: np.ndarray
    offsets: np.ndarray
    formation_error: np.ndarray
    checks: list[Check]
    summary: PlanSummary
    phase: PhaseSolution | None = None
    solution: Any = None
    details: dict[str, Any] = field(default_factory=dict)
    timings: dict[str, float] = field(default_factory=dict)
    path: Path | None = None
    notes: list[str] = field(default_factory=list)
    scale: np.ndarray | None = None
    _model: Any = field(default=None, repr=False)
    _wind: np.ndarray | None = field(default=None, repr=False)
    _vehicle_wind: np.ndarray | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        if not isinstance(self.summary, PlanSummary):
            self.summary = PlanSummary.from_dict(self.summary)

    @classmethod
    def from_trajectory(
        cls,
        scenario: Scenario,
        t: np.ndarray,
        states: np.ndarray,
        controls: np.ndarray,
        *,
        formulation: str = "transformed",
        model: Any = None,
        scale: np.ndarray | None = None,
    ) -> Plan:
        """A plan from given trajectories (not solved, not verified): to fly or draw one.

        The offsets are the scenario's formation; ``model`` (optional) is its
        :class:`~gpmform.formation.FormationModel` when the caller has it; ``scale`` the
        formation scale s(t) of a reconfiguring formation.
        """
        plan = cls(
            scenario=scenario,
            formulation=formulation,
            solver=scenario.solver.name,
            t=np.asarray(t, dtype=float),
            vehicle_names=[],
            states=np.asarray(states, dtype=float),
            controls=np.asarray(controls, dtype=float),
            rotor_speeds=np.full(np.shape(controls), np.nan),
            offsets=np.zeros((np.shape(states)[0], 3)),
            formation_error=np.zeros((*np.shape(states)[:2], 3)),
            checks=[],
            summary=PlanSummary(status="unverified", formulation=formulation),
            scale=None if scale is None else np.asarray(scale, dtype=float),
            _model=model,
        )
        plan.vehicle_names = list(plan.model.names)
        plan.offsets = np.asarray(plan.model.offsets, dtype=float)
        # the verification's convention: world axes, or the leader's frame for "heading"
        plan.formation_error = np.asarray(
            plan.model.formation_error(plan.states, plan.scale), dtype=float
        )
        return plan

    # -------------------------------------------------------------- derived views
    @property
    def status(self) -> str:
        return str(self.summary.get("status", "unknown"))

    @property
    def model(self):
        """The scenario's :class:`~gpmform.formation.FormationModel` (built on first use)."""
        if self._model is None:
            from gpmform.formation import build_model

            self._model = build_model(self.scenario)
        return self._model

    @property
    def n_vehicles(self) -> int:
        return int(self.states.shape[0])

    @property
    def flight_span(self) -> tuple[float, float]:
        """[t0, tf] of the formation flight [s]: the whole plan, or without its take-off
        and landing phases (``summary["phases"]``)."""
        for row in self.summary.get("phases", ()):
            if row["phase"] == "formation":
                return float(row["t0_s"]), float(row["tf_s"])
        return float(self.t[0]), float(self.t[-1])

    @property
    def leader_index(self) -> int:
        return 0

    @property
    def formation_tolerance_m(self) -> float:
        return self.scenario.formation.tolerance_m

    @property
    def terrain(self):
        return self.scenario.terrain

    @property
    def keepouts(self):
        return self.scenario.keepouts

    @property
    def ceiling_m(self) -> float:
        return self.scenario.limits.ceiling_m

    @property
    def safety_distance_m(self) -> float:
        return self.scenario.limits.safety_distance_m

    @property
    def ground_clearance_m(self) -> float:
        return self.scenario.limits.ground_clearance_m

    @property
    def max_agl_m(self) -> float:
        """The ceiling above the ground under each vehicle [m] (NaN: none)."""
        agl = self.scenario.limits.max_agl_m
        return float("nan") if agl is None else float(agl)

    @property
    def zones(self) -> tuple:
        """The no-fly zones (:class:`~gpmform.world.nofly.NoFlyZone`)."""
        return tuple(self.scenario.zones)

    @property
    def site(self):
        """The geodetic origin (:class:`~gpmform.world.site.Site`) or None."""
        return self.scenario.site

    @property
    def start_m(self) -> np.ndarray:
        return np.asarray(self.scenario.mission.start_m, dtype=float)

    @property
    def goal_m(self) -> np.ndarray:
        return np.asarray(self.scenario.mission.goal_m, dtype=float)

    @property
    def control_bounds(self) -> np.ndarray:
        return self.scenario.limits.control_bounds()

    @property
    def state_bounds(self) -> np.ndarray:
        """Table 2's bounds, the yaw row the leader's band (about the reference heading in
        the ``heading`` frame)."""
        return state_bounds(self.scenario)

    @property
    def wind_world(self) -> np.ndarray:
        """Wind at the leader on the sample grid, shape (M, 3) [m/s]."""
        if self._wind is None:
            from gpmform.wind import wind_function

            f = wind_function(self.scenario.wind).map(self.t.size)
            self._wind = np.asarray(f(self.t[None, :], self.states[0, :, 0:3].T)).T
        return self._wind

    @property
    def vehicle_wind(self) -> np.ndarray:
        """The wind each vehicle meets along its flight, shape (V, M, 3) [m/s]."""
        if self._vehicle_wind is None:
            from gpmform.wind import wind_at

            self._vehicle_wind = wind_at(self.scenario.wind, self.t, self.states[:, :, 0:3])
        return self._vehicle_wind

    def __getstate__(self) -> dict[str, Any]:
        # what travels to Dask workers is plain data: the scenario as its table (its wind
        # and model hold CasADi functions, rebuilt on the other side); the engine's
        # solution stays behind
        state = dict(self.__dict__)
        scn = state.pop("scenario")
        state.update(_model=None, solution=None, _wind=None, _vehicle_wind=None)
        state["_scenario_source"] = (scn.source, scn.source_text, scn.solver.name)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        source, text, solver = state.pop("_scenario_source")
        with warnings.catch_warnings():  # reported where the plan was made, not per worker
            warnings.simplefilter("ignore", RotorDataWarning)
            scn = scenario_from_dict(source)
        state["scenario"] = replace(scn, source_text=text).with_solver(
            formulation=state["formulation"], name=solver
        )
        self.__dict__.update(state)

    # -------------------------------------------------------------- writing
    def arrays(self) -> dict[str, np.ndarray]:
        """The arrays of ``plan.npz``."""
        out: dict[str, np.ndarray] = {
            "format_version": np.array(FORMAT_VERSION),
            "t": self.t,
            "states": self.states,
            "controls": self.controls,
            "rotor_speeds": self.rotor_speeds,
            "offsets": np.asarray(self.offsets, dtype=float),
            "formation_error": self.formation_error,
            "vehicle_names": np.array(self.vehicle_names),
            "formulation": np.array(self.formulation),
        }
        if self.scale is not None:
            out["scale"] = np.asarray(self.scale, dtype=float)
        # every vehicle's power terms [W] (V, M): readers draw them without the model
        for k, v in self.details.get("power", {}).items():
            out[f"power_{k}"] = np.asarray(v, dtype=float)
        ps = self.phase
        if ps is not None:
            out.update({f"phase_{k}": v for k, v in ps.to_arrays().items()})
            out.update(
                phase_name=np.array(ps.name),
                phase_state_names=np.array(ps.state_names),
                phase_control_names=np.array(ps.control_names),
                phase_t0_tf=np.array([ps.t0, ps.tf]),
                mesh_fractions=np.array(ps.mesh.fractions),
                mesh_orders=np.array(ps.mesh.orders),
            )
        return out

    def write(self, out_dir: str | Path, *, outputs: Iterable[Output] = ()) -> list[Path]:
        """Write the plan folder ``out_dir`` whole, replacing a previous plan there.

        Parameters
        ----------
        out_dir : str or Path
            The folder; created, or swapped for the previous plan folder at the end.
        outputs : iterable of callables, optional
            Extra outputs ``(plan, folder) -> files`` drawn into the new folder before it
            is swapped in (figures, the report); one may return a running job instead,
            whose ``result()`` gives its files.

        Returns
        -------
        list of Path
            The files written, as paths inside ``out_dir``.

        Raises
        ------
        PlanFolderError
            ``out_dir`` is not a plan folder, or another process is writing it.
        OSError
            The folder cannot be written.
        """
        out = Path(out_dir)
        with writing(out):
            stage = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.staging-"))
            pending: list[Any] = []
            try:
                os.chmod(stage, 0o777 & ~current_umask())
                # outputs first: one may return a job still running (``.result()`` gives
                # its files), which then overlaps the data files
                for draw in outputs:
                    pending.append(draw(self, stage))
                files = self._write_data(stage)
                for p in pending:
                    files.extend(p.result() if hasattr(p, "result") else p)
                swap_in(stage, out)
            except BaseException:
                for p in pending:  # let running jobs end before their folder goes
                    if hasattr(p, "result"):
                        with contextlib.suppress(BaseException):
                            p.result()
                shutil.rmtree(stage, ignore_errors=True)
                raise
        return [out / Path(f).relative_to(stage) for f in files]

    def _write_data(self, d: Path) -> list[Path]:
        summary = {"format_version": FORMAT_VERSION, **self.summary}
        dem = []  # the folder keeps the files its scenario names
        if hasattr(self.scenario.terrain, "write_raster"):
            with atomic_path(d / DEM_FILE) as tmp:
                self.scenario.terrain.write_raster(tmp)
            dem.append(d / DEM_FILE)
        zones = self.scenario.source.get("no_fly")
        if isinstance(zones, str):
            with atomic_path(d / ZONES_FILE) as tmp:
                shutil.copyfile(zones, tmp)
            dem.append(d / ZONES_FILE)
        field = self.scenario.files.get("wind.field")
        if field is not None:
            with atomic_path(d / FIELD_FILE) as tmp:
                shutil.copyfile(field, tmp)
            dem.append(d / FIELD_FILE)
        files = [
            write_text(d / "summary.json", _json_text(summary)),
            write_text(d / "scenario.toml", scenario_toml(self.scenario, files=True)),
            d / "plan.npz",
            write_text(d / "trajectory.csv", self.csv_text()),
            *dem,
        ]
        # uncompressed: deflating the seed's 8 MB took 0.9 s and saved 20 %
        # (benchmarks/outputs.py); no pickles, as the reader loads none
        with atomic_path(files[2]) as tmp, open(tmp, "wb") as fh:
            np.savez(fh, allow_pickle=False, **self.arrays())
        return files

    def csv_text(self) -> str:
        """``trajectory.csv``: one row per vehicle and sample, ``%.10g`` numbers."""
        header = ["vehicle", "t", *STATE_NAMES, *CONTROL_NAMES, *_OMEGA_NAMES]
        lines = [",".join(header)]
        row = ",".join(["%.10g"] * (len(header) - 1))
        for i, name in enumerate(self.vehicle_names):
            block = np.column_stack(
                (self.t, self.states[i], self.controls[i], self.rotor_speeds[i])
            )
            prefix = f"{name},"
            lines.extend(prefix + row % tuple(r) for r in block.tolist())
        return "\r\n".join(lines) + "\r\n"


_OMEGA_NAMES = ("omega1", "omega2", "omega3", "omega4")


#: a plan folder's copies of the elevation model's window (``terrain.dem``) and of a no-fly
#: GeoJSON file (``no_fly``)
DEM_FILE = "terrain.tif"
ZONES_FILE = "no_fly.geojson"
#: a plan folder's copy of a gridded wind field (``wind.field``)
FIELD_FILE = "wind_field.nc"


def scenario_toml(scn: Scenario, *, files: bool = False) -> str:
    """The scenario as TOML: its text as given, else its table written out; with ``files``,
    ``terrain.dem``, a ``no_fly`` file name and ``wind.field`` name the folder's copies
    (:data:`DEM_FILE`, :data:`ZONES_FILE`, :data:`FIELD_FILE`)."""
    src = scn.source
    names = {}
    if files and isinstance(src.get("terrain"), dict) and "dem" in src["terrain"]:
        names["dem"] = DEM_FILE
    if files and isinstance(src.get("no_fly"), str):
        names["no_fly"] = ZONES_FILE
    if files and scn.files.get("wind.field") is not None:
        names["field"] = FIELD_FILE
    text = scn.source_text
    for key, name in names.items() if text else ():
        # the one `key = "..."` assignment; TOML's basic or literal string
        pattern = rf"(?m)^(\s*{key}\s*=\s*)(\"[^\"\n]*\"|'[^'\n]*')"
        text, n = re.subn(pattern, rf'\g<1>"{name}"', text)
        if n != 1:
            text = ""
            break
    if text or not names:
        return text or tomli_w.dumps(_toml_ready(src))
    out = _toml_ready(src)
    if "dem" in names:
        out["terrain"] = {**out["terrain"], "dem": DEM_FILE}
    if "no_fly" in names:
        out["no_fly"] = ZONES_FILE
    if "field" in names:  # a file name, or a table's file
        out["wind"] = _toml_ready(scn.source_with_files({"wind.field": FIELD_FILE})["wind"])
    return tomli_w.dumps(out)


def _toml_ready(v: Any) -> Any:
    if isinstance(v, dict):
        return {str(k): _toml_ready(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_toml_ready(x) for x in v]
    if isinstance(v, np.generic):
        return v.item()
    return v


def _json_text(obj: Any) -> str:
    return json.dumps(finite_or_null(obj), indent=2, allow_nan=False)


# ---------------------------------------------------------------------- the folder
_HELD: dict[Path, int] = {}  # lock files this process holds, by folder, with their depth


def check_out_dir(out: str | Path) -> Path:
    """``out`` as a place :meth:`Plan.write` can write, checked before any solving.

    Raises
    ------
    PlanFolderError
        ``out`` is a file, a folder with other content than a plan, or its parent
        cannot be written.
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise PlanFolderError(f"--out {str(out)!r} exists and is not a folder; choose another path")
    if out.is_dir() and any(out.iterdir()) and not (out / "summary.json").is_file():
        raise PlanFolderError(
            f"--out {str(out)!r} is a folder that holds no plan (no summary.json); a plan "
            "folder is replaced whole, so choose an empty or new folder"
        )
    parent = out.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise PlanFolderError(
            f"--out {str(out)!r}: cannot create {str(parent)!r} ({exc.strerror or exc}); "
            "choose another --out"
        ) from None
    if not os.access(parent, os.W_OK | os.X_OK):
        raise PlanFolderError(
            f"--out {str(out)!r}: {str(parent)!r} is not writable; choose another --out"
        )
    return out


@contextlib.contextmanager
def writing(out: str | Path) -> Iterator[Path]:
    """Hold the write lock of plan folder ``out`` (re-entrant within a process).

    Take it before solving, so a second process planning into the same folder stops at
    once instead of after its solve. Leftovers of an interrupted writer are cleaned here.

    Raises
    ------
    PlanFolderError
        Another process holds the lock, or ``out`` is not a place for a plan folder.
    """
    created = _missing_parents(Path(out))
    out = check_out_dir(out)
    try:
        key = out.resolve()
    except (OSError, RuntimeError) as exc:  # a symlink loop
        raise PlanFolderError(
            f"--out {str(out)!r} cannot be resolved ({exc}); choose another --out"
        ) from None
    if key in _HELD:
        yield out
        return
    lock = out.parent / f".{out.name}.lock"
    fd, new_lock = _open_lock(lock)
    wrote = False
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            # a refused writer removes a lock file it made: the one locked must still be
            # the one at the path, or a third writer could lock a new file beside it
            if os.fstat(fd).st_ino != os.stat(lock).st_ino:
                raise BlockingIOError(errno.EWOULDBLOCK, "lock file replaced")
        except OSError as exc:
            if exc.errno in (errno.EWOULDBLOCK, errno.EACCES, errno.ENOENT):
                new_lock = False  # the other writer's
                raise PlanFolderError(
                    f"another gpmform process is writing {str(out)!r}; wait for it or "
                    "choose another --out"
                ) from None
            raise
        _clean_leftovers(out)
        _HELD[key] = fd
        new_lock = True  # held: the lock file goes when the write ends, as it was made
        try:
            yield out
            wrote = True
        finally:
            del _HELD[key]
    finally:
        # the lock file is removed while still locked (a writer that opened it meanwhile
        # finds another file, or none, at the path and stops: the inode check above)
        if new_lock:
            with contextlib.suppress(OSError):
                if os.fstat(fd).st_ino == os.stat(lock).st_ino:
                    lock.unlink()
        if not wrote:  # nothing was written: take back the folders made for it
            for d in created if not out.exists() else ():
                with contextlib.suppress(OSError):
                    d.rmdir()  # only while empty
        os.close(fd)


def _open_lock(lock: Path) -> tuple[int, bool]:
    """The lock file's descriptor, and whether this call created the file."""
    try:
        return os.open(lock, os.O_RDWR | os.O_CREAT | os.O_EXCL, 0o666), True
    except FileExistsError:
        return os.open(lock, os.O_RDWR), False


def _missing_parents(out: Path) -> list[Path]:
    """The ancestors of ``out`` that do not exist yet, innermost first."""
    missing = []
    for d in out.absolute().parents:
        if d.exists():
            break
        missing.append(d)
    return missing


def _clean_leftovers(out: Path) -> None:
    """Remove what an interrupted writer left; put back a previous plan it had moved aside."""
    for stage in leftovers(out, "staging"):
        shutil.rmtree(stage, ignore_errors=True)
    for old in put_back(out):
        shutil.rmtree(old, ignore_errors=True)


# ---------------------------------------------------------------------- reading
def read_plan(path: str | Path) -> Plan:
    """Read a plan folder written by ``gpmform plan --out`` (or :meth:`Plan.write`).

    Raises
    ------
    PlanFolderError
        The folder, or one of its files, is missing, incomplete or from a newer gpmform;
        the message names the file and what to run.
    """
    d = Path(path)
    if not d.is_dir():
        raise PlanFolderError(
            f"{str(d)!r} is not a folder; give the --out folder of `gpmform plan`"
        )
    summary = _read_summary(d / "summary.json")
    version = summary.pop("format_version", 1)
    if version not in (1, FORMAT_VERSION):
        raise PlanFolderError(
            f"{d / 'summary.json'}: format_version {version!r}, but this gpmform reads "
            f"1 and {FORMAT_VERSION}; re-run `gpmform plan` or update gpmform"
        )
    data = _read_npz(d / "plan.npz")
    solved = summary.get("status") in ("verified", "unverified")
    if solved and not all(np.all(np.isfinite(data[k])) for k in ("states", "controls")):
        raise PlanFolderError(
            f"{d / 'plan.npz'}: states or controls are not finite, which a solved plan's "
            "never are; re-run `gpmform plan`"
        )
    scn = _read_scenario(d, version)
    formulation = str(data["formulation"])
    scn = scn.with_solver(formulation=formulation, name=str(summary.get("solver", scn.solver.name)))
    states = data["states"]
    n_v = states.shape[0]
    if "vehicle_names" in data:
        names = [str(s) for s in data["vehicle_names"]]
    else:
        names = [str(s) for s in summary.get("vehicles", [])]
    offsets = np.asarray(data["offsets"], dtype=float)
    if len(names) != n_v or offsets.shape != (n_v, 3):
        raise PlanFolderError(
            f"{d / 'plan.npz'}: {n_v} vehicles in the states but {len(names)} names and "
            f"offsets of shape {offsets.shape}; re-run `gpmform plan`"
        )
    if "formation_error" in data:
        form = data["formation_error"]
    else:  # format 1: a translating formation, measured against the stored offsets
        p = states[:, :, 0:3]
        form = p[0][None] - p - offsets[:, None, :]
    checks = _checks(summary, d / "summary.json")
    omega = data.get("rotor_speeds")
    if omega is None:
        omega = np.full(data["controls"].shape, np.nan)
    return Plan(
        scenario=scn,
        formulation=formulation,
        solver=str(summary.get("solver", scn.solver.name)),
        t=data["t"],
        vehicle_names=names,
        states=states,
        controls=data["controls"],
        rotor_speeds=omega,
        offsets=offsets,
        formation_error=form,
        checks=checks,
        summary=PlanSummary.from_dict(summary),
        phase=_phase(data, d / "plan.npz"),
        details={"formation_error": form, **_power(data)},
        path=d,
        scale=_scale(data, d),
    )


def _scale(data: dict[str, np.ndarray], d: Path) -> np.ndarray | None:
    """The stored formation scale s(t), or None (a rigid formation, or an older folder)."""
    if "scale" not in data:
        return None
    scale = np.asarray(data["scale"], dtype=float)
    if scale.shape != data["t"].shape:
        raise PlanFolderError(
            f"{d / 'plan.npz'}: scale of shape {scale.shape} for {data['t'].size} samples; "
            "re-run `gpmform plan`"
        )
    return scale


def _num(v: Any) -> float:
    return float("nan") if v is None else float(v)


def _checks(summary: dict[str, Any], f: Path) -> list[Check]:
    """The verification checks of a summary, each with its name, value, limit, sense and
    unit; anything else is a damaged summary."""
    try:
        verification = summary.get("verification", {})
        items = verification.get("checks", [])
        if not isinstance(items, list):
            raise TypeError
        return [
            Check(
                str(c["name"]), _num(c["value"]), _num(c["limit"]), str(c["sense"]), str(c["unit"])
            )
            for c in items
        ]
    except (AttributeError, KeyError, TypeError, ValueError):
        raise PlanFolderError(
            f"{f}: the verification checks are damaged (each needs name, value, limit, sense "
            "and unit); re-run `gpmform plan`"
        ) from None


def _read_summary(f: Path) -> dict[str, Any]:
    if not f.is_file():
        raise PlanFolderError(
            f"{f} not found; this is not a plan folder (run `gpmform plan SCENARIO --out "
            f"{f.parent}` first)"
        )
    try:
        data = json.loads(f.read_text(encoding="utf-8"))
    except RecursionError:
        raise PlanFolderError(
            f"{f} is nested too deeply to be a plan summary; re-run `gpmform plan`"
        ) from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise PlanFolderError(
            f"{f} is not complete JSON ({exc}); re-run `gpmform plan ... --out {f.parent}`"
        ) from None
    if not isinstance(data, dict) or "status" not in data:
        raise PlanFolderError(f"{f} is not a plan summary; re-run `gpmform plan`")
    for key, kind in _SUMMARY_KINDS.items():
        if key in data and not isinstance(data[key], kind):
            raise PlanFolderError(
                f"{f}: {key!r} is a {type(data[key]).__name__}, not a "
                f"{'table' if kind is dict else 'list'}; re-run `gpmform plan`"
            )
    return data


#: the summary's entries its readers take as tables or lists
_SUMMARY_KINDS: dict[str, type] = {
    "verification": dict,
    "energy": dict,
    "objective_weights": dict,
    "vehicles": list,
    "per_vehicle": list,
    "energy_by_vehicle": list,
}


def _read_npz(f: Path) -> dict[str, np.ndarray]:
    if not f.is_file():
        raise PlanFolderError(f"{f} not found; re-run `gpmform plan ... --out {f.parent}`")
    try:
        with np.load(f, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise PlanFolderError(
            f"{f} is not a readable plan.npz ({exc}); re-run `gpmform plan`"
        ) from None
    missing = [k for k in ("t", "states", "controls", "offsets", "formulation") if k not in data]
    if missing:
        raise PlanFolderError(f"{f} lacks {', '.join(missing)}; re-run `gpmform plan`")

    def damaged(what: str) -> PlanFolderError:
        return PlanFolderError(f"{f}: {what}; re-run `gpmform plan`")

    for k in ("t", "states", "controls", "offsets"):
        if data[k].dtype.kind not in "fiu":
            raise damaged(f"{k} holds {data[k].dtype} values, not real numbers")
        data[k] = data[k].astype(float)
    t = data["t"]
    # every reader differences the time grid: two samples at least, finite, increasing
    if t.ndim != 1 or t.size < 2 or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise damaged("t is not a strictly increasing grid of two or more finite times")
    states, controls = data["states"], data["controls"]
    m, v = t.size, states.shape[0] if states.ndim == 3 else 0
    if v < 1 or states.shape != (v, m, 12) or controls.shape != (v, m, 4):
        raise damaged("states or controls of the wrong shape")
    for k, shape in (("formation_error", (v, m, 3)), ("rotor_speeds", (v, m, 4))):
        if k not in data:
            continue
        if data[k].dtype.kind not in "fiu":
            raise damaged(f"{k} holds {data[k].dtype} values, not real numbers")
        if data[k].shape != shape:
            raise damaged(f"{k} of shape {data[k].shape}, not {shape}")
    if "scale" in data and data["scale"].dtype.kind not in "fiu":
        raise damaged(f"scale holds {data['scale'].dtype} values, not real numbers")
    return data


def _read_scenario(d: Path, version: int) -> Scenario:
    toml_f, json_f = d / "scenario.toml", d / "scenario.json"
    try:
        if version == 1 and json_f.is_file():  # format 1 kept the parsed table here
            return scenario_from_dict(json.loads(json_f.read_text(encoding="utf-8")))
        if toml_f.is_file():
            return load_scenario(toml_f)
    except (ScenarioError, OSError, ValueError) as exc:
        raise PlanFolderError(f"the scenario in {d} cannot be read: {exc}") from None
    raise PlanFolderError(f"{toml_f} not found; re-run `gpmform plan ... --out {d}`")


def _power(data: dict[str, np.ndarray]) -> dict[str, dict[str, np.ndarray]]:
    """The stored power terms as the fresh plan's ``details["power"]`` (none in a folder
    written before plan.npz kept them, or where one is not (V, M) real numbers: a reader
    then computes them from the states)."""
    shape = data["states"].shape[:2]
    power = {
        k[len("power_") :]: v.astype(float)
        for k, v in data.items()
        if k.startswith("power_") and v.dtype.kind in "fiu" and v.shape == shape
    }
    return (
        {"power": power}
        if power and len(power) == sum(k.startswith("power_") for k in data)
        else {}
    )


def _phase(data: dict[str, np.ndarray], f: Path) -> PhaseSolution | None:
    """The stored collocation solution of the leader's phase, or None (an older folder)."""
    if "mesh_fractions" not in data:
        return None
    try:
        return _phase_solution(data)
    except (KeyError, TypeError, ValueError) as exc:
        raise PlanFolderError(
            f"{f}: the stored collocation solution is damaged ({exc}); re-run `gpmform plan`"
        ) from None


def _phase_solution(data: dict[str, np.ndarray]) -> PhaseSolution:
    mesh = Mesh(tuple(data["mesh_fractions"].tolist()), tuple(data["mesh_orders"].tolist()))
    t0, tf = data["phase_t0_tf"].tolist()
    arrays: dict[str, Any] = {k: data[f"phase_{k}"] for k in _PHASE_ARRAYS}
    return PhaseSolution(
        name=str(data["phase_name"]),
        state_names=tuple(str(s) for s in data["phase_state_names"]),
        control_names=tuple(str(s) for s in data["phase_control_names"]),
        mesh=mesh,
        t0=float(t0),
        tf=float(tf),
        **arrays,
    )
