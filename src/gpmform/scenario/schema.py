"""The scenario schema: typed sections, strict validation, TOML loading."""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, fields
from importlib import resources
from pathlib import Path
from typing import Any, Literal, overload

import numpy as np

from gpmform._backend import shown
from gpmform._choices import BUILTIN_SCENARIOS, FORMULATIONS
from gpmform.vehicle import VehicleParams
from gpmform.wind import WindField, absolute_field, wind_from_dict
from gpmform.world import KeepOut, Terrain, terrain_from_dict
from gpmform.world.nofly import zones_from_scenario
from gpmform.world.site import Site, geo_point, site_from_dict

from . import limits as lim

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
    "seed_toml_text",
]


class ScenarioError(ValueError):
    """A malformed scenario; the message names the key path and the fix."""


# ---------------------------------------------------------------------- value checks
def _num(path: str, v: Any, rule: str = "", fix: str = "") -> float:
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise ScenarioError(f"{path} must be a number (got {shown(v)}){_fix(fix)}")
    f = float(v)
    if not math.isfinite(f):
        raise ScenarioError(f"{path} must be finite (got {shown(v)}){_fix(fix)}")
    if rule == ">0" and not f > 0:
        raise ScenarioError(f"{path} must be > 0 (got {shown(v)}){_fix(fix)}")
    if rule == ">=0" and not f >= 0:
        raise ScenarioError(f"{path} must be >= 0 (got {shown(v)}){_fix(fix)}")
    return f


def _fix(fix: str) -> str:
    return f"; {fix}" if fix else ""


@overload
def _vec(path: str, v: Any, n: Literal[2], fix: str = "") -> tuple[float, float]: ...
@overload
def _vec(path: str, v: Any, n: Literal[3], fix: str = "") -> tuple[float, float, float]: ...
@overload
def _vec(path: str, v: Any, n: int, fix: str = "") -> tuple[float, ...]: ...
def _vec(path: str, v: Any, n: int, fix: str = "") -> tuple[float, ...]:
    if not isinstance(v, list | tuple) or len(v) != n:
        raise ScenarioError(f"{path} must be a list of {n} numbers (got {shown(v)}){_fix(fix)}")
    return tuple(_num(f"{path}[{i}]", x, fix=fix) for i, x in enumerate(v))


def _int(path: str, v: Any, lo: int = 1, hi: int | None = None) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or v < lo:
        raise ScenarioError(f"{path} must be an integer >= {lo} (got {shown(v)})")
    if hi is not None and v > hi:
        raise ScenarioError(f"{path} = {v} is above the limit of {hi} (docs/scenario.md, Limits)")
    return int(v)


def _choice(path: str, v: Any, options: tuple[str, ...]) -> str:
    if v not in options:
        raise ScenarioError(f"{path} must be one of {', '.join(options)} (got {shown(v)})")
    return str(v)


def _table(path: str, d: Any) -> dict[str, Any]:
    if not isinstance(d, dict):
        raise ScenarioError(f"{path} must be a table (got {type(d).__name__})")
    return d


def _did_you_mean(k: str, names: Any) -> str:
    from difflib import get_close_matches

    close = get_close_matches(k, list(names), n=1)
    return f"did you mean {close[0]!r}? " if close else ""


def _known(path: str, d: dict[str, Any], cls: type) -> None:
    names = {f.name for f in fields(cls)}
    for k in d:
        if k not in names:
            raise ScenarioError(
                f"{path}.{k} is not a known key; {_did_you_mean(k, names)}use one of: "
                f"{', '.join(sorted(names))}"
            )


# ---------------------------------------------------------------------- sections
@dataclass(frozen=True)
class GroundPhase:
    """A take-off from rest on the ground, or a landing to rest on it (``mission.takeoff``,
    ``mission.landing``): a phase of its own before or after the formation flight.

    ``duration_s``: the phase's length (default: ``gpmform.formation.model.ground_phase_s``
    of the climb, at least 5 s); ``ground_m``: the leader's (x, y) on the ground (default:
    below ``mission.start_m``, or below ``mission.goal_m`` for a landing); every follower
    stands at its slot about it, turned to the phase's yaw.
    """

    duration_s: float | None = None
    ground_m: tuple[float, float] | None = None

    @classmethod
    def parse(cls, key: str, v: Any) -> GroundPhase | None:
        if isinstance(v, bool):
            return cls() if v else None
        if not isinstance(v, dict):
            raise ScenarioError(
                f"{key} must be true, false or a table {{ duration_s = .., ground_m = [x, y] }}"
            )
        _known(key, v, cls)
        kw: dict[str, Any] = {}
        if "duration_s" in v:
            kw["duration_s"] = _num(f"{key}.duration_s", v["duration_s"], ">0",
                                    "set the phase's length in seconds")  # fmt: skip
        if "ground_m" in v:
            kw["ground_m"] = _vec(f"{key}.ground_m", v["ground_m"], 2)
        return cls(**kw)


@dataclass(frozen=True)
class Mission:
    """Start, goal and flight time of the leader; optional take-off and landing phases."""

    duration_s: float = 350.0
    start_m: tuple[float, float, float] = (20.0, 20.0, 2.0)
    start_velocity_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    #: (roll, pitch, yaw); the yaw may be "track": the formation's reference heading
    #: (``gpmform.formation.FormationModel.start_yaw`` resolves it)
    start_attitude_deg: tuple[float, float, float | str] = (0.0, 0.0, "track")
    start_rates_degps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    goal_m: tuple[float, float, float] = (1200.0, 1200.0, 2.0)
    goal_hover: bool = True
    #: (min, max) when ``duration_s = { min = .., max = .. }``: the optimiser chooses the
    #: flight time; ``duration_s`` is then its first guess (the midpoint).
    duration_range_s: tuple[float, float] | None = None
    #: a take-off phase before the formation flight (from rest on the ground to start_m)
    takeoff: GroundPhase | None = None
    #: a landing phase after it (from goal_m to rest on the ground)
    landing: GroundPhase | None = None

    @classmethod
    def parse(cls, d: dict[str, Any]) -> Mission:
        if "duration_range_s" in d:
            raise ScenarioError("mission.duration_range_s: write mission.duration_s = "
                                "{ min = .., max = .. } instead")  # fmt: skip
        _known("mission", d, cls)
        kw: dict[str, Any] = {}
        if isinstance(d.get("duration_s"), dict):
            kw["duration_range_s"] = _duration_range(d["duration_s"])
            kw["duration_s"] = 0.5 * sum(kw["duration_range_s"])
        elif "duration_s" in d:
            kw["duration_s"] = _num(
                "mission.duration_s", d["duration_s"], ">0", "set the flight time in seconds"
            )
            if kw["duration_s"] > lim.MAX_DURATION_S:
                raise ScenarioError(
                    f"mission.duration_s = {kw['duration_s']:.6g} s is above the limit of "
                    f"{lim.MAX_DURATION_S:g} s (docs/scenario.md, Limits)"
                )
        for k in ("start_m", "start_velocity_mps", "start_rates_degps", "goal_m"):
            if k in d:
                kw[k] = _vec(f"mission.{k}", d[k], 3)
        if "start_attitude_deg" in d:
            kw["start_attitude_deg"] = _attitude(d["start_attitude_deg"])
        if "goal_hover" in d:
            if not isinstance(d["goal_hover"], bool):
                raise ScenarioError("mission.goal_hover must be true or false")
            kw["goal_hover"] = d["goal_hover"]
        for k in ("takeoff", "landing"):
            if k in d:
                kw[k] = GroundPhase.parse(f"mission.{k}", d[k])
        out = cls(**kw)
        if out.takeoff is not None:
            moving = any(out.start_velocity_mps) or any(out.start_rates_degps)
            if moving or any(out.start_attitude_deg[:2]):
                raise ScenarioError(
                    "mission.takeoff starts at rest on the ground: remove "
                    "mission.start_velocity_mps, start_rates_degps and the roll and pitch of "
                    "start_attitude_deg (the take-off ends in the formation flight's start state)"
                )
        return out


def _attitude(v: Any) -> tuple[float, float, float | str]:
    """(roll, pitch, yaw) [deg]; the yaw a number or "track"."""
    path, fix = "mission.start_attitude_deg", 'the yaw may also be "track"'
    if isinstance(v, list | tuple) and len(v) == 3 and isinstance(v[2], str):
        if v[2] != "track":
            raise ScenarioError(
                f'{path}[2] must be a number of degrees or "track" (got {shown(v[2])})'
            )
        return (_num(f"{path}[0]", v[0], fix=fix), _num(f"{path}[1]", v[1], fix=fix), "track")
    return _vec(path, v, 3, fix)


def _duration_range(d: dict[str, Any]) -> tuple[float, float]:
    fix = "write mission.duration_s = { min = 250, max = 500 } (seconds)"
    if set(d) != {"min", "max"}:
        raise ScenarioError(f"mission.duration_s as a table needs exactly min and max; {fix}")
    lo = _num("mission.duration_s.min", d["min"], ">0", fix)
    hi = _num("mission.duration_s.max", d["max"], ">0", fix)
    if not hi > lo:
        raise ScenarioError(f"mission.duration_s.max ({hi:g}) must exceed min ({lo:g}); {fix}")
    return (lo, hi)


@dataclass(frozen=True)
class Formation:
    """Leader-follower geometry and the formation constraints."""

    shape: str = "triangle"
    rows: tuple[int, ...] = (1, 2, 3)
    n_vehicles: int = 6
    spacing_m: float = 8.0
    offsets_m: tuple[tuple[float, float, float], ...] = ()
    heading_deg: float | str = "track"
    frame: str = "world"
    max_sideslip_mps: float = 0.25
    align_after_s: float = 0.0
    max_yaw_accel_radps2: float = 0.02
    yaw_accel_weight: float = 0.0
    max_bank_deg: float = 60.0
    tolerance_m: float = 0.1
    min_separation_m: float = 3.0
    #: reconfiguration: the formation scale s(t) in [scale_min, 1] multiplies every slot
    #: (1 = rigid formation, no scale states in the NLP); |s'|, |s''| and the control
    #: |s'''| are bounded
    scale_min: float = 1.0
    max_scale_rate_per_s: float = 0.05
    max_scale_accel_per_s2: float = 0.02
    max_scale_jerk_per_s3: float = 0.02
    max_scale_snap_per_s4: float = 0.05

    @property
    def vehicle_count(self) -> int:
        """The vehicles this formation flies, leader included (by its shape)."""
        if self.shape == "triangle":
            return sum(self.rows)
        if self.shape == "offsets":
            return len(self.offsets_m) + 1
        return self.n_vehicles

    @classmethod
    def parse(cls, d: dict[str, Any]) -> Formation:
        _known("formation", d, cls)
        kw: dict[str, Any] = {}
        if "shape" in d:
            kw["shape"] = _choice("formation.shape", d["shape"], FORMATION_SHAPES)
        if "frame" in d:
            kw["frame"] = _choice("formation.frame", d["frame"], ("world", "heading"))
        if "n_vehicles" in d:
            kw["n_vehicles"] = _int("formation.n_vehicles", d["n_vehicles"], hi=lim.MAX_VEHICLES)
        if "offsets_m" in d:
            kw["offsets_m"] = _slot_list(d["offsets_m"])
            if kw.get("shape", "triangle") != "offsets":
                raise ScenarioError(
                    'formation.offsets_m needs formation.shape = "offsets" (the slots are then '
                    "exactly these)"
                )
        elif kw.get("shape") == "offsets":
            raise ScenarioError(
                'formation.shape = "offsets" needs formation.offsets_m = [[dx, dy, dz], ...], '
                "one slot per follower in the formation frame (x forward, y left, z up) [m]"
            )
        if kw.get("shape") == "diamond" and kw.get("n_vehicles", 4) != 4:
            raise ScenarioError('formation.n_vehicles must be 4 for shape = "diamond"')
        if "rows" in d:
            rows = d["rows"]
            if not isinstance(rows, list) or not rows:
                raise ScenarioError("formation.rows must be a list like [1, 2, 3]")
            kw["rows"] = tuple(
                _int(f"formation.rows[{i}]", r, hi=lim.MAX_VEHICLES) for i, r in enumerate(rows)
            )
            if kw["rows"][0] != 1:
                raise ScenarioError("formation.rows[0] must be 1 (the leader alone at the apex)")
            if sum(kw["rows"]) > lim.MAX_VEHICLES:
                raise ScenarioError(
                    f"formation.rows has {sum(kw['rows'])} vehicles, above the limit of "
                    f"{lim.MAX_VEHICLES} (docs/scenario.md, Limits); use fewer or shorter rows"
                )
        for k, rule in (
            ("spacing_m", ">0"),
            ("max_bank_deg", ">0"),
            ("tolerance_m", ">0"),
            ("min_separation_m", ">=0"),
            ("max_sideslip_mps", ">0"),
            ("align_after_s", ">=0"),
            ("max_yaw_accel_radps2", ">0"),
            ("yaw_accel_weight", ">=0"),
        ):
            if k in d:
                kw[k] = _num(f"formation.{k}", d[k], rule)
        kw.update(_scale_keys(d))
        if kw.get("scale_min", 1.0) < 1.0 and kw.get("frame", "world") != "heading":
            raise ScenarioError(
                f"formation.scale_min = {kw['scale_min']:g} needs formation.frame = "
                '"heading" (the scaled slots are derived in the leader\'s frame); set the '
                "frame or scale_min = 1"
            )
        if "heading_deg" in d:
            h = d["heading_deg"]
            kw["heading_deg"] = (
                h
                if h == "track"
                else _num("formation.heading_deg", h, "", 'a number of degrees or "track"')
            )
        if kw.get("max_bank_deg", 60.0) >= 90.0:
            raise ScenarioError("formation.max_bank_deg must be < 90")
        if kw.get("shape") == "diamond":
            kw.setdefault("n_vehicles", 4)
        return cls(**kw)


_SCALE_BOUNDS = {
    "max_scale_rate_per_s": "1/s",
    "max_scale_accel_per_s2": "1/s^2",
    "max_scale_jerk_per_s3": "1/s^3",
    "max_scale_snap_per_s4": "1/s^4",
}


def _scale_keys(d: dict[str, Any]) -> dict[str, float]:
    """formation.scale_min in (0, 1] and the positive bounds on the scale's rate,
    acceleration, jerk and snap."""
    kw: dict[str, float] = {}
    if "scale_min" in d:
        fix = "set e.g. 0.5 to let the formation contract to half its size, or 1 to keep it rigid"
        f = _num("formation.scale_min", d["scale_min"], "", fix)
        if not 0.0 < f <= 1.0:
            raise ScenarioError(
                f"formation.scale_min must be in (0, 1] (got {shown(d['scale_min'])}): the "
                f"fraction of its size the formation may contract to; {fix}"
            )
        kw["scale_min"] = f
    for k, unit in _SCALE_BOUNDS.items():
        if k in d:
            default = Formation.__dataclass_fields__[k].default
            fix = f"set a positive bound, e.g. the default {default:g} [{unit}]"
            kw[k] = _num(f"formation.{k}", d[k], ">0", fix)
    return kw


#: formation.shape values (gpmform.formation.geometry.formation_slots)
FORMATION_SHAPES = ("triangle", "line", "column", "vee", "echelon", "diamond", "offsets")


def _slot_list(v: Any) -> tuple[tuple[float, float, float], ...]:
    fix = "give one [dx, dy, dz] per follower in the formation frame (x forward, y left, z up)"
    if not isinstance(v, list) or not v:
        raise ScenarioError(f"formation.offsets_m must be a non-empty list of [dx, dy, dz]; {fix}")
    if len(v) + 1 > lim.MAX_VEHICLES:
        raise ScenarioError(
            f"formation.offsets_m has {len(v)} slots, {len(v) + 1} vehicles with the leader, "
            f"above the limit of {lim.MAX_VEHICLES} (docs/scenario.md, Limits); use fewer slots"
        )
    out = tuple(_vec(f"formation.offsets_m[{i}]", r, 3, fix) for i, r in enumerate(v))
    for i, r in enumerate(out):
        if not any(r):
            raise ScenarioError(
                f"formation.offsets_m[{i}] is the leader's own position; {fix} (the leader is "
                "not listed)"
            )
    return out


@dataclass(frozen=True)
class Limits:
    """Table 2 bounds and the safety margins."""

    velocity_mps: float = 5.0
    roll_deg: float = 180.0
    pitch_deg: float = 60.0
    yaw_deg: float = 60.0
    rate_radps: float = 1.7
    u1_N: tuple[float, float] = (0.0, 12.03)
    u2_Nm: float = 0.67
    u3_Nm: float = 0.67
    u4_Nm: float = 0.2
    ceiling_m: float = 10.0
    ground_clearance_m: float = 0.5
    safety_distance_m: float = 2.0
    #: height above the ground no vehicle may exceed [m] (regulatory ceilings are above
    #: ground); None: only the absolute ``ceiling_m``
    max_agl_m: float | None = None

    @classmethod
    def parse(cls, d: dict[str, Any]) -> Limits:
        _known("limits", d, cls)
        kw: dict[str, Any] = {}
        for f in fields(cls):
            if f.name not in d:
                continue
            if f.name == "u1_N":
                lo, hi = _vec("limits.u1_N", d["u1_N"], 2)
                if lo < 0 or hi <= lo:
                    raise ScenarioError(
                        "limits.u1_N must be [lower, upper] with 0 <= lower < upper "
                        f"(got {shown(d['u1_N'])}); rotors cannot pull"
                    )
                kw["u1_N"] = (lo, hi)
            elif f.name in ("ground_clearance_m", "safety_distance_m"):
                kw[f.name] = _num(f"limits.{f.name}", d[f.name], ">=0")
            else:
                kw[f.name] = _num(f"limits.{f.name}", d[f.name], ">0")
        out = cls(**kw)
        if out.max_agl_m is not None and out.max_agl_m <= out.ground_clearance_m:
            raise ScenarioError(
                f"limits.max_agl_m = {out.max_agl_m:g} m must exceed limits.ground_clearance_m "
                f"= {out.ground_clearance_m:g} m (the band the vehicles fly in above the ground)"
            )
        return out

    def state_bounds(self) -> np.ndarray:
        """(12, 2) lower/upper of the 12 states (positions unbounded here)."""
        b = np.full((12, 2), [-np.inf, np.inf])
        b[3:6] = [-self.velocity_mps, self.velocity_mps]
        for i, deg in zip((6, 7, 8), (self.roll_deg, self.pitch_deg, self.yaw_deg), strict=True):
            b[i] = [-math.radians(deg), math.radians(deg)]
        b[9:12] = [-self.rate_radps, self.rate_radps]
        return b

    def control_bounds(self) -> np.ndarray:
        """(4, 2) lower/upper of U1..U4."""
        return np.array(
            [
                list(self.u1_N),
                [-self.u2_Nm, self.u2_Nm],
                [-self.u3_Nm, self.u3_Nm],
                [-self.u4_Nm, self.u4_Nm],
            ]
        )


@dataclass(frozen=True)
class SolverSettings:
    """How to transcribe and solve."""

    formulation: str = "transformed"
    name: str = "ipopt"
    segments: int = 45
    order: int = 6
    refine_tol: float = 1e-4
    max_mesh_iterations: int = 3
    refine_until: str = "verified"
    #: follower rows held out of the first NLP and restored where the solution comes near
    #: them (``heading`` frame): "auto" (thrust, attitude and rates up to 8 vehicles, none
    #: above), "on" (those, and the terrain, bank and rotor rows of the followers inside
    #: the formation's hull) or "off" (every row in the NLP)
    screen_rows: str = "auto"
    constraint_margin_m: float = 0.25
    rate_regularization: float = 0.0
    bound_margin: float = 0.01
    options: dict[str, Any] = field(default_factory=dict)
    objective: dict[str, float] = field(default_factory=lambda: {"seed": 1.0})
    #: the whole plan's wall-clock budget [s] over every stage and mesh; None: unlimited
    max_wall_s: float | None = None
    #: back-offs of the NLP's rows (not the verification's limits): name -> (value,
    #: relative); names "state.<state>", "control.<U>", "obstacles", "terrain", "ceiling"
    backoff: dict[str, tuple[float, bool]] = field(default_factory=dict)

    @classmethod
    def parse(cls, d: dict[str, Any]) -> SolverSettings:
        _known("solver", d, cls)
        kw: dict[str, Any] = {}
        if "formulation" in d:
            kw["formulation"] = _choice("solver.formulation", d["formulation"], FORMULATIONS)
        if "name" in d:
            from gpmform.ocp import REGISTRY  # the solvers a plan chooses among

            kw["name"] = _choice("solver.name", d["name"], REGISTRY.choices())
        if "segments" in d:
            kw["segments"] = _int("solver.segments", d["segments"], hi=lim.MAX_SEGMENTS)
        if "order" in d:
            kw["order"] = _int("solver.order", d["order"], 2, hi=lim.MAX_ORDER)
        nodes = kw.get("segments", cls.segments) * kw.get("order", cls.order)
        if nodes > lim.MAX_NODES:
            raise ScenarioError(
                f"solver.segments x solver.order = {nodes} collocation nodes, above the limit "
                f"of {lim.MAX_NODES} (docs/scenario.md, Limits); use fewer segments or a "
                "lower order"
            )
        if "refine_tol" in d:
            kw["refine_tol"] = _num("solver.refine_tol", d["refine_tol"], ">0")
        if "max_mesh_iterations" in d:
            kw["max_mesh_iterations"] = _int(
                "solver.max_mesh_iterations",
                d["max_mesh_iterations"],
                0,
                hi=lim.MAX_MESH_ITERATIONS,
            )
        if "screen_rows" in d:
            kw["screen_rows"] = _choice(
                "solver.screen_rows", d["screen_rows"], ("auto", "on", "off")
            )
        if "refine_until" in d:
            kw["refine_until"] = _choice(
                "solver.refine_until", d["refine_until"], ("verified", "tolerance")
            )
        if "constraint_margin_m" in d:
            kw["constraint_margin_m"] = _num(
                "solver.constraint_margin_m", d["constraint_margin_m"], ">=0"
            )
        if "rate_regularization" in d:
            kw["rate_regularization"] = _num(
                "solver.rate_regularization", d["rate_regularization"], ">=0"
            )
        if "bound_margin" in d:
            b = _num("solver.bound_margin", d["bound_margin"], ">=0")
            if b >= 0.5:
                raise ScenarioError("solver.bound_margin must be < 0.5 (a fraction of the bound)")
            kw["bound_margin"] = b
        if "options" in d:
            kw["options"] = dict(_table("solver.options", d["options"]))
        if "objective" in d:
            kw["objective"] = _objective(d["objective"])
        if "max_wall_s" in d:
            kw["max_wall_s"] = _num(
                "solver.max_wall_s",
                d["max_wall_s"],
                ">0",
                "set the plan's wall-clock budget in seconds, or leave the key out for no limit",
            )
        if "backoff" in d:
            kw["backoff"] = _backoff(d["backoff"])
        return cls(**kw)


#: what solver.backoff may tighten: every state and control bound by name (as
#: ``gpmform simulate`` reports them) and the clearance families
BACKOFF_FAMILIES = ("obstacles", "terrain", "ceiling")


def _check_backoffs(solver: SolverSettings, limits: Limits) -> None:
    """An absolute back-off must leave the bound room: below its half-width (after
    solver.bound_margin), and a ceiling back-off below the ceiling."""
    from gpmform.vehicle import CONTROL_NAMES, STATE_NAMES

    bounds = {f"state.{n}": b for n, b in zip(STATE_NAMES, limits.state_bounds(), strict=True)}
    bounds |= {
        f"control.{n}": b for n, b in zip(CONTROL_NAMES, limits.control_bounds(), strict=True)
    }
    for key, (value, relative) in solver.backoff.items():
        if relative:
            continue
        if key in bounds:
            half = 0.5 * float(bounds[key][1] - bounds[key][0]) * (1.0 - solver.bound_margin)
            if value >= half:
                raise ScenarioError(
                    f"solver.backoff.{key} = {value:g} closes the bound (its half-width is "
                    f"{half:.4g} after solver.bound_margin); use a smaller back-off"
                )
        elif key == "ceiling" and value + solver.constraint_margin_m >= limits.ceiling_m:
            raise ScenarioError(
                f"solver.backoff.ceiling = {value:g} m leaves no room under limits.ceiling_m = "
                f"{limits.ceiling_m:g} m; use a smaller back-off"
            )


def _backoff(d: Any) -> dict[str, tuple[float, bool]]:
    """solver.backoff: ``name = metres or SI units`` (absolute) or ``name = { relative =
    fraction }`` (of a bound's half-width; bounds only)."""
    from gpmform.vehicle import CONTROL_NAMES, STATE_NAMES

    # positions have no bounds to back off: their limits are the clearance families
    names = [f"state.{n}" for n in STATE_NAMES[3:]] + [f"control.{n}" for n in CONTROL_NAMES]
    names += list(BACKOFF_FAMILIES)
    out: dict[str, tuple[float, bool]] = {}
    flat: dict[str, Any] = {}
    for key, val in _table("solver.backoff", d).items():
        # an unquoted TOML key state.vx arrives as a table {"state": {"vx": ...}}
        if key in ("state", "control") and isinstance(val, dict) and "relative" not in val:
            flat.update({f"{key}.{k}": v for k, v in val.items()})
        else:
            flat[key] = val
    for key, val in flat.items():
        if key in ("state.x", "state.y", "state.z"):
            raise ScenarioError(
                f"solver.backoff.{key}: positions have no bound to back off; use terrain, "
                "ceiling or obstacles (metres)"
            )
        if key not in names:
            raise ScenarioError(
                f"solver.backoff.{key} is not a bound or family; use one of {', '.join(names)}"
            )
        where = f"solver.backoff.{key}"
        if isinstance(val, dict):
            if set(val) != {"relative"}:
                raise ScenarioError(
                    f"{where} needs relative = a fraction of the bound's half-width"
                )
            if key in BACKOFF_FAMILIES:
                raise ScenarioError(f"{where}: a clearance back-off is absolute, in metres")
            rel = _num(f"{where}.relative", val["relative"], ">=0")
            if rel >= 0.5:
                raise ScenarioError(f"{where}.relative must be < 0.5 (a fraction of the bound)")
            out[key] = (rel, True)
        else:
            out[key] = (_num(where, val, ">=0"), False)
    return out


_OBJECTIVES = ("seed", "electrical")


def _objective(v: Any) -> dict[str, float]:
    """``solver.objective``: "seed", "electrical" or a table of their weights."""
    fix = 'use "seed", "electrical" or a table like { seed = 1.0, electrical = 0.5 }'
    if isinstance(v, str):
        return {_choice("solver.objective", v, _OBJECTIVES): 1.0}
    if not isinstance(v, dict) or not v:
        raise ScenarioError(f"solver.objective must be a name or a table of weights; {fix}")
    out = {}
    for k, w in v.items():
        if k not in _OBJECTIVES:
            raise ScenarioError(f"solver.objective.{k} is not an objective; {fix}")
        out[k] = _num(f"solver.objective.{k}", w, ">=0")
    if not any(w > 0 for w in out.values()):
        raise ScenarioError(f"solver.objective needs a weight > 0; {fix}")
    return out


@dataclass(frozen=True)
class Verification:
    """Thresholds of the dense-grid check; a plan is verified only if all hold."""

    samples_per_second: float = 20.0
    max_dynamics_residual: float = 0.05
    max_bound_violation: float = 1e-3
    max_formation_error_m: float = 0.1
    max_terminal_error_m: float = 0.05

    @classmethod
    def parse(cls, d: dict[str, Any]) -> Verification:
        _known("verification", d, cls)
        kw = {k: _num(f"verification.{k}", v, ">0") for k, v in d.items()}
        if kw.get("samples_per_second", 20.0) < 20.0:
            raise ScenarioError("verification.samples_per_second must be >= 20")
        if kw.get("samples_per_second", 20.0) > lim.MAX_SAMPLES_PER_SECOND:
            raise ScenarioError(
                f"verification.samples_per_second = {kw['samples_per_second']:.6g} is above "
                f"the limit of {lim.MAX_SAMPLES_PER_SECOND:g} (docs/scenario.md, Limits)"
            )
        return cls(**kw)


@dataclass(frozen=True)
class RobustSettings:
    """``[robust]``: back-offs calibrated by Monte Carlo (``gpmform.robust``): plan, fly
    ``runs`` closed-loop runs from ``seed``, back each broken bound or clearance off by its
    excess at the ``target`` quantile (times ``growth``), re-plan, until ``target`` of the
    runs keep every constraint or ``max_iterations`` re-plans are spent."""

    target: float = 0.95
    runs: int = 100
    seed: int = 1
    max_iterations: int = 4
    growth: float = 1.2

    @classmethod
    def parse(cls, d: dict[str, Any]) -> RobustSettings:
        _known("robust", d, cls)
        kw: dict[str, Any] = {}
        if "target" in d:
            t = _num("robust.target", d["target"], ">0")
            if t >= 1.0:
                raise ScenarioError("robust.target must be < 1 (a share of runs, e.g. 0.95)")
            kw["target"] = t
        if "runs" in d:
            kw["runs"] = _int("robust.runs", d["runs"], 1, hi=lim.MAX_RUNS)
        if "seed" in d:
            kw["seed"] = _int("robust.seed", d["seed"], 0)
        if "max_iterations" in d:
            kw["max_iterations"] = _int("robust.max_iterations", d["max_iterations"], 0, hi=20)
        if "growth" in d:
            g = _num("robust.growth", d["growth"], ">0")
            if g < 1.0:
                raise ScenarioError("robust.growth must be >= 1 (the back-off over the excess)")
            kw["growth"] = g
        return cls(**kw)


@dataclass(frozen=True)
class Scenario:
    """A validated planning job. Build with :func:`load_scenario` or :func:`scenario_from_dict`."""

    name: str
    description: str
    mission: Mission
    formation: Formation
    limits: Limits
    vehicle: VehicleParams
    wind: WindField
    terrain: Terrain
    keepouts: tuple[KeepOut, ...]
    solver: SolverSettings
    verification: Verification
    source: dict[str, Any] = field(repr=False, default_factory=dict)
    #: the TOML text it was loaded from ("" when built from a dict); Plan.write keeps it
    source_text: str = field(repr=False, default="")
    #: ``[robust]``: plan with back-offs calibrated by Monte Carlo; None: a nominal plan
    robust: RobustSettings | None = None
    #: ``[site]``: the geodetic origin of the local frame; None: an abstract frame
    site: Site | None = None
    #: ``no_fly``: polygons to keep out of (``gpmform.world.nofly.NoFlyZone``)
    zones: tuple = ()

    @property
    def files(self) -> dict[str, Path]:
        """The files the scenario reads that a plan folder keeps a copy of, by key
        (``"wind.field"``), as absolute paths."""
        return {k: Path(v) for k, v in self.given_files(self.source).items()}

    @staticmethod
    def given_files(d: dict[str, Any]) -> dict[str, str]:
        """The file names a scenario table gives, by key, as written."""
        from gpmform.wind import field_file

        wind = d.get("wind")
        name = field_file(wind.get("field")) if isinstance(wind, dict) else None
        return {"wind.field": name} if name is not None else {}

    def source_with_files(self, names: dict[str, str]) -> dict[str, Any]:
        """The scenario's table with the files of :attr:`files` renamed (``{key: name}``)."""
        import copy

        d = copy.deepcopy(self.source)
        for key, name in names.items():
            section, item = key.split(".")
            value = d[section][item]
            if isinstance(value, dict):
                value["file"] = name
            else:
                d[section][item] = name
        return d

    def with_solver(self, **changes: Any) -> Scenario:
        """A copy with some solver settings changed (``formulation=...``, ``name=...``)."""
        from dataclasses import replace

        return replace(self, solver=replace(self.solver, **changes))


_SECTIONS = (
    "name",
    "description",
    "mission",
    "formation",
    "limits",
    "vehicle",
    "wind",
    "terrain",
    "solver",
    "verification",
    "robust",
    "site",
    "no_fly",
)


def scenario_from_dict(d: dict[str, Any], base_dir: str | Path | None = None) -> Scenario:
    """Validate a scenario given as a plain dict (the parsed TOML).

    Files the scenario names (``terrain.dem``, ``wind.field``) are found relative to
    ``base_dir`` (the scenario file's folder; default: the working directory); the
    returned scenario's ``source`` holds them as absolute paths.
    """
    d = _table("scenario", d)
    try:
        lim.check_tree(d)
    except lim.LimitError as exc:
        raise ScenarioError(str(exc)) from None
    for k in d:
        if k not in _SECTIONS:
            raise ScenarioError(
                f"{k} is not a known section; {_did_you_mean(k, _SECTIONS)}use one of: "
                f"{', '.join(_SECTIONS)}"
            )
    name = d.get("name", "scenario")
    if not isinstance(name, str) or not name:
        raise ScenarioError("name must be a non-empty string")
    desc = d.get("description", "")
    if not isinstance(desc, str):
        raise ScenarioError("description must be a string")
    site = None
    if "site" in d:
        try:
            site = site_from_dict(_table("site", d["site"]))
        except ValueError as exc:
            raise ScenarioError(_prefixed("site", exc)) from None
    d, geo = _resolve_files(d, base_dir, site)
    mission_d = _table("mission", d.get("mission", {}))
    if geo:
        mission_d = {k: v for k, v in mission_d.items() if k not in geo}
        assert site is not None  # _resolve_files refuses *_geo without a [site]
        for k, (lat, lon, _) in geo.items():  # provisional: the heights need the terrain
            x, y, _ = site.to_local(lat, lon, site.alt_m)
            mission_d[f"{k[: -len('_geo')]}_m"] = (float(x), float(y), 0.0)
    mission = Mission.parse(mission_d)
    formation = Formation.parse(_table("formation", d.get("formation", {})))
    limits = Limits.parse(_table("limits", d.get("limits", {})))
    solver = SolverSettings.parse(_table("solver", d.get("solver", {})))
    verification = Verification.parse(_table("verification", d.get("verification", {})))
    try:
        vehicle = VehicleParams.from_dict(_table("vehicle", d.get("vehicle", {})))
    except (TypeError, ValueError) as exc:
        raise ScenarioError(_prefixed("vehicle", exc)) from None
    _check_counts(d, formation, verification, mission)
    _check_backoffs(solver, limits)
    _check_ground_phases(mission, solver)
    try:
        terrain = _terrain(_table("terrain", d.get("terrain", {})), site, mission)
    except (TypeError, ValueError) as exc:
        raise ScenarioError(_prefixed("terrain", exc)) from None
    if geo:
        assert site is not None  # as above
        mission = _geo_heights(mission, geo, site, terrain)
    try:
        wind = wind_from_dict(
            _table("wind", d.get("wind", {"steady": {"speed_mps": 0.0}})),
            ground=terrain.height,
            site=site,
        )
    except (TypeError, ValueError) as exc:
        raise ScenarioError(_prefixed("wind", exc)) from None
    zones: tuple = ()
    if "no_fly" in d:
        try:
            zones = zones_from_scenario(d["no_fly"], site, base_dir)
        except ValueError as exc:
            raise ScenarioError(_prefixed("no_fly", exc)) from None
    _check_peak_overlaps(terrain, limits)
    try:
        keepouts = terrain.keepouts(limits.ceiling_m)
    except ValueError as exc:
        raise ScenarioError(f"limits.ceiling_m: {exc}") from None
    if len(keepouts) > lim.MAX_KEEPOUTS:
        raise ScenarioError(
            f"terrain.peaks: {len(keepouts)} peaks rise above limits.ceiling_m = "
            f"{limits.ceiling_m:g} m (keep-out cylinders), above the limit of "
            f"{lim.MAX_KEEPOUTS} (docs/scenario.md, Limits); merge peaks or raise the ceiling"
        )
    if mission.start_m[2] > limits.ceiling_m or mission.goal_m[2] > limits.ceiling_m:
        raise ScenarioError(
            f"mission.start_m / goal_m altitude exceeds limits.ceiling_m ({limits.ceiling_m} m); "
            "lower the altitude or raise the ceiling"
        )
    return Scenario(
        name,
        desc,
        mission,
        formation,
        limits,
        vehicle,
        wind,
        terrain,
        keepouts,
        solver,
        verification,
        source=d,
        robust=RobustSettings.parse(_table("robust", d["robust"])) if "robust" in d else None,
        site=site,
        zones=zones,
    )


def _check_ground_phases(mission: Mission, solver: SolverSettings) -> None:
    """Take-off and landing phases fly the transformed formulation on a fixed clock."""
    for k in ("takeoff", "landing"):
        if getattr(mission, k) is None:
            continue
        if solver.formulation == "joint":
            raise ScenarioError(
                f"mission.{k}: take-off and landing phases are planned in the transformed "
                'formulation; set solver.formulation = "transformed" or remove it'
            )
        if mission.duration_range_s is not None:
            raise ScenarioError(
                f"mission.{k}: a free flight time (mission.duration_s = {{min, max}}) with a "
                "take-off or landing phase is not supported; give mission.duration_s in seconds"
            )


#: ``[terrain]`` keys of an elevation model, and the default margin around the mission [m]
DEM_KEYS = ("dem", "dem_crs", "margin_m", "cell_m", "route_width_m")
DEM_MARGIN_M = 500.0
DEM_ROUTE_WIDTH_M = 150.0


def _resolve_files(
    d: dict[str, Any], base_dir: str | Path | None, site: Site | None
) -> tuple[dict[str, Any], dict[str, tuple[float, float, float]]]:
    """``d`` with ``terrain.dem`` made absolute, and the mission's ``start_geo`` /
    ``goal_geo`` (checked; they need a site)."""
    geo: dict[str, tuple[float, float, float]] = {}
    mission = d.get("mission")
    if isinstance(mission, dict):
        for key in ("start_geo", "goal_geo"):
            if key not in mission:
                continue
            local = f"{key[: -len('_geo')]}_m"
            if local in mission:
                raise ScenarioError(f"mission: give {local} or {key}, not both")
            if site is None:
                raise ScenarioError(
                    f"mission.{key} needs a [site] with origin = {{lat_deg, lon_deg, alt_m}} "
                    "(the local frame's geodetic origin)"
                )
            try:
                geo[key] = geo_point(mission[key], f"mission.{key}")
            except ValueError as exc:
                raise ScenarioError(str(exc)) from None
    if isinstance(d.get("no_fly"), str):  # a GeoJSON file, read from the scenario's folder
        d = {**d, "no_fly": str(_existing(d["no_fly"], base_dir, "no_fly"))}
    terrain = d.get("terrain")
    if isinstance(terrain, dict) and "dem" in terrain:
        dem = terrain["dem"]
        if not isinstance(dem, str) or not dem:
            raise ScenarioError(f"terrain.dem must be a file path (got {shown(dem)})")
        d = {**d, "terrain": {**terrain, "dem": str(_existing(dem, base_dir, "terrain.dem"))}}
    wind = d.get("wind")
    if isinstance(wind, dict) and "field" in wind:
        d = {**d, "wind": {**wind, "field": absolute_field(wind["field"], base_dir)}}
    return d, geo


def _existing(name: str, base_dir: str | Path | None, key: str) -> Path:
    """The absolute path of a file the scenario names (relative: to its folder)."""
    if not name:
        raise ScenarioError(f"{key} must be a file path (got {shown(name)})")
    path = Path(name).expanduser()
    if not path.is_absolute():
        path = Path(base_dir or ".") / path
    path = path.resolve()
    if not path.is_file():
        raise ScenarioError(
            f"{key}: {name!r} not found (looked for {str(path)!r}; a relative path is read "
            "from the scenario file's folder)"
        )
    return path


def _terrain(t: dict[str, Any], site: Site | None, mission: Mission) -> Any:
    """The synthetic terrain, or (``dem``) an elevation model over the mission's area."""
    if "dem" not in t:
        for key in DEM_KEYS:
            if key in t:
                raise ValueError(f"terrain.{key} goes with terrain.dem (an elevation model file)")
        return terrain_from_dict(t)
    for key in t:
        if key not in DEM_KEYS:
            raise ValueError(
                f"terrain.{key} is not a key of an elevation model; use {', '.join(DEM_KEYS)}"
                + (
                    " (peaks and base are the synthetic terrain's)"
                    if key in ("base", "peaks")
                    else ""
                )
            )
    if site is None:
        raise ValueError(
            "terrain.dem needs a [site] with origin = {lat_deg, lon_deg, alt_m}: the "
            "geodetic origin of the local frame the elevation model is carried into"
        )
    margin = _num("terrain.margin_m", t.get("margin_m", DEM_MARGIN_M), ">0")
    width = _num("terrain.route_width_m", t.get("route_width_m", DEM_ROUTE_WIDTH_M), ">=0")
    cell = _num("terrain.cell_m", t["cell_m"], ">0") if "cell_m" in t else None
    crs = t.get("dem_crs")
    if crs is not None and not isinstance(crs, str):
        raise ValueError(f'terrain.dem_crs must be a string such as "EPSG:4326" (got {shown(crs)})')
    a, b = np.asarray(mission.start_m[:2]), np.asarray(mission.goal_m[:2])
    lo, hi = np.minimum(a, b) - margin, np.maximum(a, b) + margin
    from gpmform.world.dem import read_dem

    return read_dem(
        t["dem"],
        site=site,
        box=(float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1])),
        cell_m=cell,
        crs=crs,
        route=((float(a[0]), float(a[1])), (float(b[0]), float(b[1])), width),
    )


def _geo_heights(
    mission: Mission, geo: dict[str, tuple[float, float, float]], site: Site, terrain: Any
) -> Mission:
    """The mission with ``start_geo`` / ``goal_geo`` as local points at their height above
    the ground (the raster's ground for an elevation model)."""
    from dataclasses import replace

    kw: dict[str, Any] = {}
    for key, (lat, lon, hag) in geo.items():
        local = f"{key[: -len('_geo')]}_m"
        if hasattr(terrain, "ground_at_geodetic"):
            p = site.to_local(lat, lon, float(terrain.ground_at_geodetic(lat, lon)) + hag)
        else:
            p = site.to_local(lat, lon, site.alt_m)
            p[2] = float(terrain.height_exact(p[0], p[1])) + hag
        if not np.all(np.isfinite(p)):
            raise ScenarioError(f"mission.{key}: no ground height there (outside terrain.dem)")
        kw[local] = tuple(float(v) for v in p)
    return replace(mission, **kw)


def _check_counts(
    d: dict[str, Any], formation: Formation, verification: Verification, mission: Mission
) -> None:
    """The counts that size the models: wind modes, peaks, dense-grid samples."""
    rnd = d.get("wind", {}).get("random") if isinstance(d.get("wind"), dict) else None
    if isinstance(rnd, dict) and "n_modes" in rnd:
        _int("wind.random.n_modes", rnd["n_modes"], 1, hi=lim.MAX_WIND_MODES)
    peaks = d.get("terrain", {}).get("peaks") if isinstance(d.get("terrain"), dict) else None
    if isinstance(peaks, list) and len(peaks) > lim.MAX_PEAKS:
        raise ScenarioError(
            f"terrain.peaks has {len(peaks)} entries, above the limit of {lim.MAX_PEAKS} "
            "(docs/scenario.md, Limits); merge neighbouring peaks"
        )
    n_vehicles = formation.vehicle_count
    samples = n_vehicles * (mission.duration_s * verification.samples_per_second + 1)
    if samples > lim.MAX_VEHICLE_SAMPLES:
        raise ScenarioError(
            f"verification.samples_per_second: {n_vehicles} vehicles x "
            f"{mission.duration_s:g} s x {verification.samples_per_second:g} per second = "
            f"{samples:.3g} dense-grid samples, above the limit of "
            f"{lim.MAX_VEHICLE_SAMPLES:.3g}; lower the sampling rate, mission.duration_s or "
            "the number of vehicles"
        )


def _check_peak_overlaps(terrain: Terrain, limits: Limits) -> None:
    pairs = terrain.keepout_search_pairs(limits.ceiling_m)
    if pairs > lim.MAX_PEAK_OVERLAPS:
        raise ScenarioError(
            f"terrain.peaks: {len(terrain.peaks)} peaks with {pairs} pairs within reach of "
            f"each other, above the limit of {lim.MAX_PEAK_OVERLAPS} of the keep-out search "
            "(docs/scenario.md, Limits); merge overlapping peaks"
        )


def _prefixed(section: str, exc: Exception) -> str:
    msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    return msg if msg.startswith(section) else f"{section}: {msg}"


#: built-in scenarios written as edits of seed.toml: (line, replacement) pairs
_SEED_VARIANTS = {
    # the slots fixed in world axes: the baseline the heading frame is measured against
    "seed-world": (
        ('\nname = "seed"', '\nname = "seed-world"'),
        ('\nframe = "heading"', '\nframe = "world"  '),
    ),
    # from rest on the ground to rest on the ground: take-off and landing phases
    "seed-ground": (
        ('\nname = "seed"', '\nname = "seed-ground"'),
        (
            'description = "Seed paper: six quadrotors from (20, 20, 2) m to (1200, 1200, 2) m '
            'in 350 s"',
            'description = "The seed from the ground to the ground: take-off, 350 s of '
            'formation flight, landing"',
        ),
        ("start_velocity_mps = [2.0, 0.0, 0.0]", "start_velocity_mps = [0.0, 0.0, 0.0]"),
        (
            "start_attitude_deg = [60.0, 0.0, 0.0]    # (roll, pitch, yaw) as the seed lists "
            "(phi, theta, psi)",
            'start_attitude_deg = [0.0, 0.0, "track"] # a take-off starts level, at rest',
        ),
        (
            "goal_hover = true                        # arrive at rest, level, with zero rates "
            "(yaw free)",
            "takeoff = true                           # from rest on the ground below start_m "
            "(docs/scenario.md)\nlanding = true                           # to rest on the "
            "ground below goal_m",
        ),
    ),
}


def seed_toml_text(name: str = "seed") -> str:
    """A built-in scenario as TOML text (with comments): ``"seed"``; ``"seed-world"``, the
    seed with ``formation.frame = "world"``; ``"seed-ground"``, the seed with a take-off
    and a landing; ``"front-range"``; ``"ridge"``."""
    if name in ("front-range", "ridge"):
        return _builtin_dir().joinpath(f"{name}.toml").read_text(encoding="utf-8")
    text = _builtin_dir().joinpath("seed.toml").read_text(encoding="utf-8")
    if name == "seed":
        return text
    if name not in _SEED_VARIANTS:
        raise ValueError(f"unknown built-in scenario {name!r}; one of {BUILTIN_SCENARIOS}")
    for line, new in _SEED_VARIANTS[name]:
        if line not in text:
            raise RuntimeError(f"seed.toml lost the line {line.strip()!r} that {name} edits")
        text = text.replace(line, new, 1)
    return text


def _builtin_dir() -> Path:
    """The folder of the built-in scenarios and their data files."""
    return Path(str(resources.files("gpmform.scenario")))


def load_scenario(source: str | Path = "seed") -> Scenario:
    """Load a built-in scenario (``"seed"``, ``"seed-world"``) or a TOML file, validated.

    Raises
    ------
    ScenarioError
        The file is missing, not TOML, or a key or value is wrong (the message says which).
    """
    if str(source) in BUILTIN_SCENARIOS:
        text = seed_toml_text(str(source))
    else:
        path = Path(source)
        if not path.exists() or path.is_dir():
            raise ScenarioError(
                f"scenario file {str(path)!r} not found; give a TOML path or 'seed' "
                "(see `gpmform scenario show seed`)"
            )
        try:
            if not path.is_file():  # a FIFO or a device would block or never end
                raise lim.LimitError(
                    f"scenario file {str(path)!r} is not a regular file; give a TOML file"
                )
            size = path.stat().st_size
            if size > lim.MAX_FILE_BYTES:  # refused unread
                raise lim.LimitError(
                    f"scenario file {str(path)!r} is {size} bytes, above the limit of "
                    f"{lim.MAX_FILE_BYTES} (docs/scenario.md, Limits); a scenario is a few "
                    "kilobytes"
                )
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else exc
            raise ScenarioError(f"cannot read scenario file {str(path)!r}: {reason}") from None
        except lim.LimitError as exc:
            raise ScenarioError(str(exc)) from None
    try:
        lim.check_text(text, str(source))
        data = tomllib.loads(text)
    except lim.LimitError as exc:
        raise ScenarioError(str(exc)) from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"scenario file {str(source)!r}: not valid TOML ({exc})") from None
    except RecursionError:  # a nesting the estimate of check_text missed
        raise ScenarioError(
            f"scenario file {str(source)!r}: nested too deeply for the TOML parser; a "
            "scenario nests 3 deep"
        ) from None
    from dataclasses import replace

    base = _builtin_dir() if str(source) in BUILTIN_SCENARIOS else Path(source).parent
    return replace(scenario_from_dict(data, base), source_text=text)
