"""A free final time (mission.duration_s = {min, max}) chooses the flight time that costs
least, checked against an independent reference: fixed-duration plans of the same scenario
(a sweep, and a finer one around its minimum).

Two cases on tiny: with the speed limit raised to 12 m/s the electrical energy has an
interior minimum (flying faster than about 9 m/s costs more in profile and parasitic power
than it saves in time; docs/scenario.md, "Free flight time"); at tiny's own 5 m/s it has
none, and the optimum is the shortest feasible duration, with the speed at its bound.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

from gpmform import plan
from gpmform.scenario import scenario_from_dict

TINY = Path(__file__).parents[1] / "data" / "tiny.toml"


def _plan(duration, velocity_mps=None, objective="electrical"):
    d = tomllib.loads(TINY.read_text())
    d["mission"]["duration_s"] = duration
    d.setdefault("solver", {})["objective"] = objective
    if velocity_mps is not None:
        d["limits"]["velocity_mps"] = velocity_mps
    p = plan(scenario_from_dict(d))
    assert p.summary["status"] == "verified", (duration, p.summary["status"])
    return p


def _wh(p) -> float:
    return float(p.summary["energy"]["electrical_Wh"])


@pytest.mark.slow
def test_free_duration_sits_at_the_sweeps_interior_minimum():
    free = _plan({"min": 14.0, "max": 60.0}, velocity_mps=12.0)
    t_free, e_free = free.summary["duration_s"], _wh(free)
    coarse = [16.0, 18.0, 20.0, 22.0]
    e = np.array([_wh(_plan(t, velocity_mps=12.0)) for t in coarse])
    k = int(np.argmin(e))
    assert 0 < k < len(coarse) - 1, e  # U-shaped: the least energy is interior
    assert abs(t_free - coarse[k]) <= coarse[1] - coarse[0]  # within one sweep step
    # no fixed duration does better than the free one (to the NLP's tolerance, 1e-7 rel.)
    assert e_free <= np.min(e) * (1.0 + 1e-5)
    # a finer step around the coarse minimum: its parabola's vertex within half that step
    fine = [coarse[k] - 1.0, coarse[k] + 1.0]
    e1 = [_wh(_plan(t, velocity_mps=12.0)) for t in fine]
    f_lo, f_mid, f_hi = e1[0], float(e[k]), e1[1]
    assert f_mid <= min(f_lo, f_hi)
    vertex = coarse[k] - 0.5 * (f_hi - f_lo) / (f_lo - 2.0 * f_mid + f_hi)
    assert abs(t_free - vertex) <= 0.5
    assert e_free <= min(f_lo, f_mid, f_hi) * (1.0 + 1e-5)


@pytest.mark.slow
def test_without_an_interior_minimum_the_free_duration_is_the_shortest_feasible():
    free = _plan({"min": 30.0, "max": 90.0})
    t_free, e_free = free.summary["duration_s"], _wh(free)
    sweep = [34.0, 38.0, 42.0]
    e = np.array([_wh(_plan(t)) for t in sweep])
    assert np.all(np.diff(e) > 0), e  # energy grows with the flight time: no interior minimum
    assert t_free <= sweep[0] and sweep[0] - t_free <= sweep[1] - sweep[0]
    assert e_free <= e[0]
    # the shortest feasible flight: the leader's speed rides its bound (less the NLP margin)
    scn = free.scenario
    v_lim = scn.limits.velocity_mps * (1.0 - scn.solver.bound_margin)
    v_max = float(np.max(np.abs(free.states[0][:, 3:6])))
    assert v_max >= v_lim - 1e-3 * scn.limits.velocity_mps


def test_a_free_time_longer_than_its_guess_is_verified_on_its_own_clock():
    # the guess is the range's midpoint (16 s); the optimum lies past it (about 18 s): the
    # verification must read the goal at the chosen end, not at the guess's
    free = _plan({"min": 10.0, "max": 22.0}, velocity_mps=12.0)
    assert free.summary["duration_s"] > 16.5
    assert free.status == "verified", [c.as_dict() for c in free.checks if not c.passed]
    assert free.summary["terminal_position_error_m"] < 0.05
