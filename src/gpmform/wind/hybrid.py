"""The hybrid wind field V_w = sum_i alpha_i V_i and its construction from a scenario table."""

from __future__ import annotations

import copy
import dataclasses
import math
import numbers
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from gpmform._backend import shown

from .base import WindField
from .dryden import DrydenTurbulence
from .gridded import read_wind_field
from .gust import GustWind
from .ramp import RampWind
from .random_wind import RandomWind
from .shear import LogProfile, LogWind, PowerProfile, ProfiledWind, ShearWind
from .steady import SteadyWind

__all__ = ["COMPONENT_ORDER", "PROFILED", "SEED_WIND", "HybridWind", "wind_from_dict"]

#: Component names of the ``[wind]`` table, in the order a ``weights`` list refers to them.
COMPONENT_ORDER: tuple[str, ...] = (
    "steady", "gust", "ramp", "random", "shear", "dryden", "log", "field"
)  # fmt: skip
_CLASSES: dict[str, type] = {
    "steady": SteadyWind,
    "gust": GustWind,
    "ramp": RampWind,
    "random": RandomWind,
    "shear": ShearWind,
    "dryden": DrydenTurbulence,
    "log": LogWind,
}
#: the ``[wind]`` keys that are not components
_SETTINGS = ("weights", "profile")
#: ``wind.profile``: the laws, and the components it may scale
_PROFILES: dict[str, type] = {"log": LogProfile, "power": PowerProfile}
PROFILED: tuple[str, ...] = ("steady", "gust", "ramp", "random")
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


def wind_from_dict(
    d: Mapping[str, Any],
    *,
    simulation: bool = False,
    ground: Callable[[Any, Any], Any] | None = None,
    base_dir: str | Path | None = None,
    site: Any = None,
) -> HybridWind:
    """Build a :class:`HybridWind` from the scenario's ``[wind]`` table.

    Schema::

        [wind]
        weights = {steady = 0.3, gust = 0.3, ramp = 0.2, random = 0.2}
        # (or a list, in the order of COMPONENT_ORDER restricted to the tables present)
        steady = {speed_mps = 3.3, azimuth_deg = 45}
        gust   = {v_max_mps = 5, t_start_s = 120, duration_s = 40, azimuth_deg = 135}
        ramp   = {v_max_mps = 4, t_start_s = 200, t_end_s = 260, azimuth_deg = 90}
        random = {v_max_mps = 4.1, seed = 2024, n_modes = 48, f_max_hz = 0.2, azimuth_deg = 45}
        shear  = {v_ref_mps = 3, z_ref_m = 10, exponent = 0.143}   # above = "ground" optional
        log    = {v_ref_mps = 3, z0_m = 0.03, z_ref_m = 10, displacement_m = 0}
        field  = "FILE.nc"                # or { file = "FILE.nc", u = "U", vertical = ... }
        profile = {law = "log", z0_m = 0.03, z_ref_m = 10}   # scales steady, gust, ramp
        dryden = {w20_mps = 7.7, altitude_m = 5, duration_s = 400}   # simulation only

    Each component table takes the keyword arguments of its class (:class:`SteadyWind`,
    :class:`GustWind`, :class:`RampWind`, :class:`RandomWind`, :class:`ShearWind`,
    :class:`LogWind`, :class:`DrydenTurbulence`); ``field`` is read by
    :func:`~gpmform.wind.gridded.read_wind_field`. ``profile`` (``law = "log"`` or
    ``"power"`` with the keys of :class:`LogProfile` or :class:`PowerProfile`, and
    ``apply_to``, default steady, gust and ramp) multiplies those components by the
    profile's factor (1 at its reference height). A single component may omit ``weights``
    (alpha = 1).

    Parameters
    ----------
    d : mapping
    simulation : bool
        Allow the simulation-only ``dryden`` component.
    ground : callable (x, y) -> height [m], optional
        The terrain height (``Terrain.height``, CasADi and NumPy) under heights measured
        above the ground; None: flat ground at z = 0.
    base_dir : str or Path, optional
        The folder relative file names (``wind.field``) are taken from.

    Raises
    ------
    ValueError
        One-line message naming ``wind.<key>`` and the fix.
    """
    if not isinstance(d, Mapping):
        raise ValueError(f"wind must be a table (got {type(d).__name__})")
    for key in d:
        if key not in _SETTINGS and key not in COMPONENT_ORDER:
            raise ValueError(
                f"wind.{key} is not a wind component; use weights, profile or one of: "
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
    profile, scaled = _profile(d.get("profile"), present)
    comps = []
    for name in present:
        if name == "field":
            c: WindField = read_wind_field(d[name], base_dir=base_dir, ground=ground, site=site)
        else:
            c = _build(name, d[name], ground)
        if name in scaled:
            c = ProfiledWind(c, profile, ground)
        comps.append(c)
    return HybridWind(comps, weights, names=present)


def _profile(raw: Any, present: list[str]) -> tuple[Any, tuple[str, ...]]:
    """``wind.profile``: the profile and the components it scales (none without it)."""
    if raw is None:
        return None, ()
    if not isinstance(raw, Mapping):
        raise ValueError(
            'wind.profile must be a table like { law = "log", z0_m = 0.03, z_ref_m = 10 } '
            f"(got {shown(raw)})"
        )
    table = dict(raw)
    law = table.pop("law", None)
    if law not in _PROFILES:
        raise ValueError(f'wind.profile.law must be "log" or "power" (got {shown(law)})')
    apply_to = table.pop("apply_to", ["steady", "gust", "ramp"])
    if isinstance(apply_to, str) or not isinstance(apply_to, Sequence):
        raise ValueError(
            f"wind.profile.apply_to must be a list of components (got {shown(apply_to)})"
        )
    for name in apply_to:
        if name not in PROFILED:
            raise ValueError(
                f"wind.profile.apply_to: {shown(name)} cannot be scaled by a profile; use "
                + ", ".join(PROFILED)
            )
    cls = _PROFILES[law]
    profile = _make(cls, table, "profile", f"wind.profile (law = {law!r})")
    return profile, tuple(n for n in apply_to if n in present)


def _make(cls: type, table: Mapping[str, Any], name: str, what: str) -> Any:
    allowed = [f.name for f in dataclasses.fields(cls) if f.init and f.name != "ground"]
    for key in table:
        if key not in allowed:
            raise ValueError(
                f"wind.{name}.{key} is not a parameter of {what}; use one of: " + ", ".join(allowed)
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


def _build(name: str, table: Any, ground: Any = None) -> WindField:
    cls = _CLASSES[name]
    if not isinstance(table, Mapping):
        raise ValueError(f"wind.{name} must be a table of parameters (got {shown(table)})")
    comp = _make(cls, table, name, f"the {name} component")
    if ground is not None and "ground" in {f.name for f in dataclasses.fields(cls)}:
        comp = dataclasses.replace(comp, ground=ground)
    return comp
