"""The hybrid wind field V_w = sum_i alpha_i V_i and its construction from a scenario table."""

from __future__ import annotations

import copy
import dataclasses
import math
import numbers
from collections.abc import Mapping, Sequence
from typing import Any

from gpmform._backend import shown

from .base import WindField
from .dryden import DrydenTurbulence
from .gust import GustWind
from .ramp import RampWind
from .random_wind import RandomWind
from .shear import ShearWind
from .steady import SteadyWind

__all__ = ["COMPONENT_ORDER", "SEED_WIND", "HybridWind", "wind_from_dict"]

#: Component names of the ``[wind]`` table, in the order a ``weights`` list refers to them.
COMPONENT_ORDER: tuple[str, ...] = ("steady", "gust", "ramp", "random", "shear", "dryden")
_CLASSES: dict[str, type] = {
    "steady": SteadyWind,
    "gust": GustWind,
    "ramp": RampWind,
    "random": RandomWind,
    "shear": ShearWind,
    "dryden": DrydenTurbulence,
}
_WEIGHT_TOL = 1e-9

#: The seed paper's wind (V_con 3.3, V_gmax 5, V_grmax 4, V_rmax 4.1 m/s; alpha 0.3/0.3/0.2/0.2).
#: Directions, gust timing and ramp corners are not in the seed: chosen for a 350 s flight
#: from (20, 20) to (1200, 1200) m (track azimuth 45 deg). Copy before modifying.
SEED_WIND: dict[str, Any] = {
    "weights": {"steady": 0.3, "gust": 0.3, "ramp": 0.2, "random": 0.2},
    "steady": {"speed_mps": 3.3, "azimuth_deg": 45.0, "elevation_deg": 0.0},
    "gust": {"v_max_mps": 5.0, "t_start_s": 120.0, "duration_s": 40.0, "azimuth_deg": 135.0},
    "ramp": {"v_max_mps": 4.0, "t_start_s": 200.0, "t_end_s": 260.0, "azimuth_deg": 90.0},
    "random": {
        "v_max_mps": 4.1,
        "seed": 2024,
        "n_modes": 48,
        "f_max_hz": 0.2,
        "azimuth_deg": 45.0,
    },
}


class HybridWind:
    """Weighted sum of wind components: V_w(t, p) = sum_i alpha_i V_i(t, p).

    Parameters
    ----------
    components : sequence of WindField
    weights : sequence of float
        alpha_i, each >= 0, summing to 1 within 1e-9.
    names : sequence of str, optional
        Labels for the components (e.g. the ``[wind]`` table keys).
    """

    def __init__(
        self,
        components: Sequence[WindField],
        weights: Sequence[float],
        names: Sequence[str] | None = None,
    ) -> None:
        components = tuple(components)
        weights = tuple(weights)
        if not components:
            raise ValueError("wind needs at least one component (e.g. a steady table)")
        for c in components:
            if not isinstance(c, WindField):
                raise ValueError(
                    f"wind component {c!r} has no velocity_world(t, p_world)/breakpoints()"
                )
        if len(weights) != len(components):
            raise ValueError(
                f"wind.weights must have one entry per component ({len(components)}), "
                f"got {len(weights)}; give one alpha per component"
            )
        for i, w in enumerate(weights):
            if isinstance(w, bool) or not isinstance(w, numbers.Real) or not math.isfinite(w):
                raise ValueError(f"wind.weights[{i}] must be a finite number (got {shown(w)})")
            if w < 0:
                raise ValueError(f"wind.weights[{i}] must be >= 0 (got {shown(w)})")
        total = math.fsum(weights)
        if abs(total - 1.0) > _WEIGHT_TOL:
            raise ValueError(
                f"wind.weights must sum to 1 (got {total!r} from {list(weights)}); "
                "rescale the alphas so that they add up to 1"
            )
        self.components = components
        self.weights = tuple(float(w) for w in weights)
        self.names = (
            tuple(names) if names is not None else tuple(type(c).__name__ for c in components)
        )

    def velocity_world(self, t: Any, p_world: Any) -> Any:
        """Hybrid wind velocity [m/s], world axes (same shapes as the components)."""
        total = None
        for c, w in zip(self.components, self.weights, strict=True):
            v = w * c.velocity_world(t, p_world)
            total = v if total is None else total + v
        return total

    def breakpoints(self) -> tuple[float, ...]:
        """Sorted union of the components' non-smooth instants [s]."""
        pts: set[float] = set()
        for c, w in zip(self.components, self.weights, strict=True):
            if w > 0:
                pts.update(float(b) for b in c.breakpoints())
        return tuple(sorted(pts))

    def component(self, name: str) -> WindField:
        """The component labelled ``name``."""
        return self.components[self.names.index(name)]

    def __repr__(self) -> str:
        parts = ", ".join(f"{n}={w:g}" for n, w in zip(self.names, self.weights, strict=True))
        return f"HybridWind({parts})"


def wind_from_dict(d: Mapping[str, Any], *, simulation: bool = False) -> HybridWind:
    """Build a :class:`HybridWind` from the scenario's ``[wind]`` table.

    Schema::

        [wind]
        weights = {steady = 0.3, gust = 0.3, ramp = 0.2, random = 0.2}
        # (or a list, in the order of COMPONENT_ORDER restricted to the tables present)
        steady = {speed_mps = 3.3, azimuth_deg = 45}
        gust   = {v_max_mps = 5, t_start_s = 120, duration_s = 40, azimuth_deg = 135}
        ramp   = {v_max_mps = 4, t_start_s = 200, t_end_s = 260, azimuth_deg = 90}
        random = {v_max_mps = 4.1, seed = 2024, n_modes = 48, f_max_hz = 0.2, azimuth_deg = 45}
        shear  = {v_ref_mps = 3, z_ref_m = 10, exponent = 0.143}
        dryden = {w20_mps = 7.7, altitude_m = 5, duration_s = 400}   # simulation only

    Each component table takes the keyword arguments of its class (:class:`SteadyWind`,
    :class:`GustWind`, :class:`RampWind`, :class:`RandomWind`, :class:`ShearWind`,
    :class:`DrydenTurbulence`). A single component may omit ``weights`` (alpha = 1).

    Parameters
    ----------
    d : mapping
    simulation : bool
        Allow the simulation-only ``dryden`` component.

    Raises
    ------
    ValueError
        One-line message naming ``wind.<key>`` and the fix.
    """
    if not isinstance(d, Mapping):
        raise ValueError(f"wind must be a table (got {type(d).__name__})")
    for key in d:
        if key != "weights" and key not in _CLASSES:
            raise ValueError(
                f"wind.{key} is not a wind component; use weights or one of: "
                + ", ".join(COMPONENT_ORDER)
            )
    present = [name for name in COMPONENT_ORDER if name in d]
    if not present:
        raise ValueError("wind has no component; add e.g. wind.steady = {speed_mps = 3.3}")
    if "dryden" in present and not simulation:
        raise ValueError(
            "wind.dryden is simulation-only (numeric, not smooth); remove it from the "
            "planning wind, or build with simulation=True"
        )
    weights = _weights(d.get("weights"), present)
    comps = [_build(name, d[name]) for name in present]
    return HybridWind(comps, weights, names=present)


def _weights(raw: Any, present: list[str]) -> list[float]:
    if raw is None:
        if len(present) == 1:
            return [1.0]
        raise ValueError(
            "wind.weights is required with several components; give e.g. "
            "weights = {" + ", ".join(f"{n} = ..." for n in present) + "}"
        )
    if isinstance(raw, Mapping):
        for key in raw:
            if key not in present:
                raise ValueError(
                    f"wind.weights.{key} names no component table; add wind.{key} or drop "
                    "the weight"
                )
        missing = [n for n in present if n not in raw]
        if missing:
            raise ValueError(f"wind.weights.{missing[0]} is missing; give every component a weight")
        for n in present:
            w = raw[n]
            if isinstance(w, bool) or not isinstance(w, numbers.Real) or not math.isfinite(w):
                raise ValueError(f"wind.weights.{n} must be a finite number (got {shown(w)})")
            if w < 0:
                raise ValueError(f"wind.weights.{n} must be >= 0 (got {shown(w)})")
        return [raw[n] for n in present]
    if isinstance(raw, Sequence) and not isinstance(raw, str):
        if len(raw) != len(present):
            raise ValueError(
                f"wind.weights has {len(raw)} entries for {len(present)} components "
                f"({', '.join(present)}); give one weight each, in that order"
            )
        return list(raw)
    raise ValueError(f"wind.weights must be a table or a list (got {shown(raw)})")


def _build(name: str, table: Any) -> WindField:
    cls = _CLASSES[name]
    if not isinstance(table, Mapping):
        raise ValueError(f"wind.{name} must be a table of parameters (got {shown(table)})")
    allowed = [f.name for f in dataclasses.fields(cls) if f.init]
    for key in table:
        if key not in allowed:
            raise ValueError(
                f"wind.{name}.{key} is not a parameter of the {name} component; use one of: "
                + ", ".join(allowed)
            )
    required = [
        f.name
        for f in dataclasses.fields(cls)
        if f.init and f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
    ]
    for key in required:
        if key not in table:
            raise ValueError(f"wind.{name}.{key} is required")
    try:
        return cls(**copy.deepcopy(dict(table)))
    except ValueError as exc:
        raise ValueError(str(exc).replace(f"{cls.__name__}.", f"wind.{name}.", 1)) from None
