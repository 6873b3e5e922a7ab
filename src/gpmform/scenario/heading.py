"""The scenario's headings: the reference heading chi_ref, the leader's yaw band and start
yaw, and the state bounds with that band (the one place angles are wrapped). Functions of
the :class:`Scenario` alone, so plan folders, reports and the formation model read the
same band."""

from __future__ import annotations

import math

import numpy as np

from .schema import Scenario

__all__ = ["reference_heading_deg", "state_bounds", "wrap_angle", "yaw_band"]


def reference_heading_deg(scn: Scenario) -> float:
    """chi_ref: ``formation.heading_deg``, or the start -> goal bearing for "track" [deg],
    in [-180, 180]."""
    fm = scn.formation
    if fm.heading_deg == "track":
        d = np.subtract(scn.mission.goal_m, scn.mission.start_m)
        return math.degrees(math.atan2(d[1], d[0]))
    return math.degrees(wrap_angle(math.radians(float(fm.heading_deg))))


def wrap_angle(a: float) -> float:
    """``a`` moved by whole turns into [-pi, pi] [rad]: the one place angles are wrapped
    (the yaw state itself is continuous and is never wrapped)."""
    return math.remainder(float(a), 2.0 * math.pi)


def yaw_band(scn: Scenario, heading_rad: float) -> tuple[float, float, float]:
    """(lower, upper, start yaw) of the leader's yaw [rad].

    ``world`` frame: Table 2's bound is absolute, ``|psi| <= limits.yaw_deg``, and the
    start yaw is ``mission.start_attitude_deg[2]`` wrapped into [-180, 180] deg ("track":
    the reference heading, clipped to the bound). ``heading`` frame: the bound is read
    about the reference heading chi_ref, and the start yaw is taken within half a turn of
    it ("track": chi_ref itself); a start yaw outside ``chi_ref +- yaw_deg`` widens the
    band to it, so the formation may first turn toward its heading (as the start state is
    never clipped by a bound, transformed.add_vehicle_states).
    """
    half = math.radians(scn.limits.yaw_deg)
    given = scn.mission.start_attitude_deg[2]
    if scn.formation.frame != "heading":
        psi0 = heading_rad if given == "track" else wrap_angle(math.radians(float(given)))
        if given == "track":
            psi0 = min(max(psi0, -half), half)
        return -half, half, psi0
    psi0 = heading_rad
    if given != "track":
        psi0 += wrap_angle(math.radians(float(given)) - heading_rad)
    return min(heading_rad - half, psi0), max(heading_rad + half, psi0), psi0


def state_bounds(scn: Scenario) -> np.ndarray:
    """Table 2's state bounds (12, 2) with the yaw row the leader's yaw band
    (:func:`yaw_band`: about chi_ref in the ``heading`` frame)."""
    sb = scn.limits.state_bounds()
    lo, hi, _ = yaw_band(scn, math.radians(reference_heading_deg(scn)))
    sb[8] = (lo, hi)
    return sb
