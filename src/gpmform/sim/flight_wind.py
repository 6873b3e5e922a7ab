"""The wind a flight meets: the planning wind, perturbed within stated ranges.

A plan is optimised against one forecast (the scenario's ``[wind]`` table). A flight meets
another realisation, drawn from an explicit :class:`numpy.random.Generator`:

* the random component (``wind.random``) gets a new seed, i.e. new frequencies and phases
  of the same spectrum and intensity;
* the gust (``wind.gust``) starts ``U(-gust_shift_s, +gust_shift_s)`` s away from the
  forecast, its peak is scaled by ``U(1 - gust_scale, 1 + gust_scale)`` and its direction
  turned by ``U(-gust_azimuth_deg, +gust_azimuth_deg)``;
* optional Dryden turbulence (MIL-F-8785C low altitude, intensities from
  ``turbulence_w20_mps``; 0 = off) is added on top, along the mission track;
* a gridded field (``wind.field``) gets a seeded, spatially correlated error: a frozen
  horizontal field of standard deviation ``field_sigma_mps`` per component (times the
  field's weight) and correlation length ``field_length_m``
  (:class:`gpmform.wind.CorrelatedWind`), so vehicles close together meet nearly the
  same error and vehicles far apart independent ones;
* the stochastic parts (random component and turbulence) are frozen patterns that the
  formation flies through (Taylor's hypothesis, ``taylor_delay``): a vehicle
  ``a_i = offset_i . d_track`` metres behind the leader meets them ``a_i / V_g`` seconds
  later (V_g the mean ground speed along the track). Without it every vehicle meets the
  same time-only wind and the formation error is identically zero.

Steady, ramp and shear components are kept as forecast. The draws are made in a fixed
order, so the same generator state gives the same wind.
"""

from __future__ import annotations

import copy
import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from gpmform._limits import MAX_TURBULENCE_W20_MPS
from gpmform.scenario import Scenario
from gpmform.wind import CorrelatedWind, DrydenTurbulence, WindField, wind_from_dict

__all__ = [
    "MAX_TURBULENCE_W20_MPS",
    "ShiftedWind",
    "SuperposedWind",
    "WindPerturbation",
    "flight_wind",
    "track_delays_s",
]


@dataclass(frozen=True)
class WindPerturbation:
    """Ranges of the flight wind's departure from the planning wind (see the module doc).

    Parameters
    ----------
    new_random_seed : bool
        Redraw the random component's seed.
    gust_shift_s : float
        Half-width [s] of the uniform shift of the gust onset, >= 0.
    gust_scale : float
        Half-width of the uniform factor on the gust peak, in [0, 1).
    gust_azimuth_deg : float
        Half-width [deg] of the uniform turn of the gust direction, >= 0.
    turbulence_w20_mps : float
        Dryden W20 [m/s] (light 7.7, moderate 15.4, severe 23.1), in [0,
        :data:`MAX_TURBULENCE_W20_MPS`]; 0 leaves turbulence out.
    taylor_delay : bool
        Followers meet the random wind and the turbulence later than the leader.
    field_sigma_mps : float
        Standard deviation [m/s] of the correlated error of a gridded field (each
        horizontal component), >= 0; 0 leaves the field as forecast.
    field_length_m : float
        Correlation length [m] of that error, > 0.
    """

    new_random_seed: bool = True
    gust_shift_s: float = 10.0
    gust_scale: float = 0.25
    gust_azimuth_deg: float = 15.0
    turbulence_w20_mps: float = 0.0
    taylor_delay: bool = True
    field_sigma_mps: float = 0.5
    field_length_m: float = 100.0

    def __post_init__(self) -> None:
        if not (
            isinstance(self.field_length_m, int | float)
            and math.isfinite(self.field_length_m)
            and self.field_length_m > 0
        ):
            raise ValueError(
                f"WindPerturbation.field_length_m must be a finite number > 0 (got "
                f"{self.field_length_m!r})"
            )
        for name in ("gust_shift_s", "gust_azimuth_deg", "turbulence_w20_mps", "field_sigma_mps"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
                raise ValueError(
                    f"WindPerturbation.{name} must be a finite number >= 0 (got {v!r})"
                )
        if self.turbulence_w20_mps > MAX_TURBULENCE_W20_MPS:
            raise ValueError(
                f"WindPerturbation.turbulence_w20_mps must be at most "
                f"{MAX_TURBULENCE_W20_MPS:g} m/s (got {self.turbulence_w20_mps!r})"
            )
        if not (0 <= self.gust_scale < 1):
            raise ValueError(
                f"WindPerturbation.gust_scale must be in [0, 1) (got {self.gust_scale!r})"
            )

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


class SuperposedWind:
    """Sum of wind fields (e.g. a hybrid wind plus turbulence): V = sum_i V_i(t, p)."""

    def __init__(self, *fields: WindField) -> None:
        self.fields = fields

    def velocity_world(self, t: Any, p_world: Any) -> Any:
        """Wind velocity [m/s], world axes (NumPy only when a field is numeric-only)."""
        total = None
        for f in self.fields:
            v = f.velocity_world(t, p_world)
            total = v if total is None else total + v
        return total

    def breakpoints(self) -> tuple[float, ...]:
        return tuple(sorted({b for f in self.fields for b in f.breakpoints()}))


class ShiftedWind:
    """A time-only field seen by each vehicle at its own time: V_i(t) = w V(t + shift_i).

    Evaluated as the closed loop does, with one row of times per vehicle (``t`` shape (V,)
    or (V, n), ``p_world`` shape (3, V) or (3, V, n); row i = vehicle i).
    """

    def __init__(self, field: WindField, shift_s: np.ndarray, weight: float = 1.0) -> None:
        self.field = field
        self.shift_s = np.asarray(shift_s, dtype=float)
        self.weight = float(weight)

    def velocity_world(self, t: Any, p_world: Any) -> Any:
        t = np.asarray(t, dtype=float)
        if t.shape[:1] != self.shift_s.shape:
            raise ValueError(
                f"ShiftedWind needs one row of times per vehicle ({self.shift_s.size}), "
                f"got shape {t.shape}"
            )
        shift = self.shift_s.reshape(self.shift_s.shape + (1,) * (t.ndim - 1))
        return self.weight * np.asarray(self.field.velocity_world(t + shift, p_world))

    def breakpoints(self) -> tuple[float, ...]:
        return ()


def track_delays_s(model: Any) -> np.ndarray:
    """Time [s] each vehicle flies behind the leader along the track, shape (V,)."""
    m = model.scenario.mission
    d = np.subtract(m.goal_m, m.start_m)[:2]
    length = float(np.hypot(*d))
    if length == 0:
        return np.zeros(model.n_vehicles)
    ground_speed = length / m.duration_s
    return (model.offsets[:, :2] @ (d / length)) / ground_speed


def flight_wind(
    model: Any,
    rng: np.random.Generator,
    perturbation: WindPerturbation | None = None,
) -> tuple[WindField, dict[str, Any]]:
    """Draw a flight wind for ``scenario``.

    Parameters
    ----------
    model : FormationModel
        Its scenario's ``source["wind"]`` table is the forecast that is perturbed; its
        offsets set the Taylor delays.
    rng : numpy.random.Generator
    perturbation : WindPerturbation, optional
        Defaults to ``WindPerturbation()``.

    Returns
    -------
    wind : WindField
        NumPy-evaluable field (``velocity_world(t (N,), p (3, N)) -> (3, N)``).
    realised : dict
        The drawn values (random seed, gust onset, peak, azimuth, turbulence seed), for
        the run's record.
    """
    pert = perturbation or WindPerturbation()
    scenario: Scenario = model.scenario
    table = copy.deepcopy(scenario.source.get("wind", {"steady": {"speed_mps": 0.0}}))
    realised: dict[str, Any] = {}
    # fixed draw order: random seed, gust (shift, scale, azimuth), turbulence seed
    random_seed = int(rng.integers(0, 2**31 - 1))
    gust_draw = rng.uniform(-1.0, 1.0, 3)
    turb_seed = int(rng.integers(0, 2**31 - 1))
    if "random" in table and pert.new_random_seed:
        table["random"]["seed"] = random_seed
        realised["random_seed"] = random_seed
    if "gust" in table:
        g = table["gust"]
        g["t_start_s"] = float(g["t_start_s"]) + pert.gust_shift_s * float(gust_draw[0])
        g["v_max_mps"] = float(g["v_max_mps"]) * (1.0 + pert.gust_scale * float(gust_draw[1]))
        g["azimuth_deg"] = float(g.get("azimuth_deg", 0.0)) + pert.gust_azimuth_deg * float(
            gust_draw[2]
        )
        realised["gust"] = {k: g[k] for k in ("t_start_s", "v_max_mps", "azimuth_deg")}
    hybrid = wind_from_dict(
        table, simulation=True, ground=scenario.terrain.height, site=scenario.site
    )
    delays = track_delays_s(model) if pert.taylor_delay else np.zeros(model.n_vehicles)
    parts: list[WindField] = []
    if pert.taylor_delay and "random" in hybrid.names and np.any(delays != 0):
        kept = [n for n in hybrid.names if n != "random"]
        w_rand = hybrid.weights[hybrid.names.index("random")]
        if kept:
            parts.append(_weighted_sum(hybrid, kept))
        parts.append(ShiftedWind(hybrid.component("random"), -delays, w_rand))
        realised["taylor_delays_s"] = delays.tolist()
    else:
        parts.append(hybrid)
    if pert.turbulence_w20_mps > 0:
        m = scenario.mission
        d = np.subtract(m.goal_m, m.start_m)
        track_deg = math.degrees(math.atan2(d[1], d[0]))
        ground_speed = max(float(np.hypot(d[0], d[1])) / m.duration_s, 1.0)
        altitude = max(0.5 * (m.start_m[2] + m.goal_m[2]), 1.0)
        lead = float(delays.max(initial=0.0))
        turb = DrydenTurbulence(
            w20_mps=pert.turbulence_w20_mps,
            altitude_m=altitude,
            airspeed_mps=ground_speed,
            duration_s=m.duration_s + lead + 1.0,
            dt_s=0.02,
            seed=turb_seed,
            azimuth_deg=track_deg,
        )
        parts.append(ShiftedWind(turb, lead - delays))
        realised["turbulence_seed"] = turb_seed
    if "field" in hybrid.names and pert.field_sigma_mps > 0:  # drawn last: other runs keep theirs
        field_seed = int(rng.integers(0, 2**31 - 1))
        w_field = hybrid.weights[hybrid.names.index("field")]
        parts.append(
            CorrelatedWind(w_field * pert.field_sigma_mps, pert.field_length_m, field_seed)
        )
        realised["field_perturbation_seed"] = field_seed
    wind: WindField = parts[0] if len(parts) == 1 else SuperposedWind(*parts)
    return wind, realised


class PartialWind:
    """Some components of a hybrid wind with their weights (they need not sum to 1)."""

    def __init__(self, hybrid: Any, names: list[str]) -> None:
        self.parts = [(hybrid.component(n), hybrid.weights[hybrid.names.index(n)]) for n in names]

    def velocity_world(self, t: Any, p_world: Any) -> Any:
        return sum(w * np.asarray(c.velocity_world(t, p_world)) for c, w in self.parts)

    def breakpoints(self) -> tuple[float, ...]:
        return tuple(sorted({b for c, _ in self.parts for b in c.breakpoints()}))


def _weighted_sum(hybrid: Any, names: list[str]) -> WindField:
    return PartialWind(hybrid, names)
