"""Every physical check has one definition: the NLP's row (evaluated by CasADi, as the
solver sees it), the verification (NumPy, ``gpmform.verify``) and the closed-loop record
(``gpmform.sim.flight``, here given the plan's own trajectory as the flown one) agree on the
same trajectory to 1e-9. Where the NLP flies a smooth surrogate by design (the terrain's
smoothed |.|), the row and the check differ by no more than the surrogate's stated gap.

Checks: keep-out clearance, terrain clearance, lateral acceleration (bank), separation,
power, state bounds and the ceiling."""

from __future__ import annotations

from dataclasses import replace

import casadi as ca
import numpy as np
import pytest

from gpmform.energy import power_samples
from gpmform.formation.cost import vehicle_cost
from gpmform.formation.transformed import nlp_state_bounds
from gpmform.sim.flight import _record
from gpmform.verify import verify_samples
from gpmform.world.clearance import checked_state_bounds, separation_sq

TOL = 1e-9


@pytest.fixture(scope="module")
def three(tiny_plan):
    """(plan, model, verification details, closed-loop record) of the tiny plan."""
    p = tiny_plan
    m = p.model
    rates = np.gradient(p.states, p.t, axis=1)  # any trajectory will do: the same for all
    _, details = verify_samples(m, p.t, p.states, p.controls, rates)
    flight = _record(p, p.states, p.controls, np.zeros(p.states.shape[:2], bool), m.wind)
    return p, m, details, flight, rates


def _rows(fun, *arrays):
    """A CasADi row function of SX symbols evaluated at every sample (the NLP's view)."""
    syms = [ca.SX.sym(f"a{k}", a.shape[-1]) for k, a in enumerate(arrays)]
    out = fun(*syms)
    f = ca.Function("row", syms, [ca.vertcat(*out) if isinstance(out, list) else out])
    flat = [a.reshape(-1, a.shape[-1]).T for a in arrays]
    vals = np.asarray(f.map(flat[0].shape[1])(*flat))
    return vals.reshape(vals.shape[0], *arrays[0].shape[:-1])


def test_keepout_clearance(three):
    p, m, details, flight, _ = three
    assert m.keepouts  # tiny's peak rises above its ceiling
    rs = m.scenario.limits.safety_distance_m
    xy = p.states[..., 0:2]
    rows = _rows(lambda q: m.obstacle_clearance_sq(q[0], q[1], 0.0), xy)  # (K, V, M)
    # the row is d_axis^2 / (R + R_s)^2 >= 1; as a clearance d_axis - R
    nlp = np.min(
        [
            np.sqrt(r) * (k.radius_m + rs) - k.radius_m
            for r, k in zip(rows, m.keepouts, strict=True)
        ],
        axis=0,
    )
    np.testing.assert_allclose(nlp, details["obstacle_clearance"], rtol=0, atol=TOL)
    np.testing.assert_allclose(
        flight.obstacle_clearance, details["obstacle_clearance"], rtol=0, atol=TOL
    )


def test_terrain_clearance(three):
    p, m, details, flight, _ = three
    rows = _rows(lambda q: m.terrain_clearance(q[0], q[1], q[2]), p.states[..., 0:3])[0]
    exact = details["terrain_clearance"]
    np.testing.assert_allclose(flight.terrain_clearance, exact, rtol=0, atol=TOL)
    # the NLP flies the smooth surface: within its stated gap of the data, on both sides
    # (the data rises above it by terrain.above_m, plus the radius smoothing's
    # A eps (|cd| + |fg|) that solver.constraint_margin_m covers; world/terrain.py)
    b = m.terrain.base
    radius = b.amplitude_m * b.smooth_eps * (abs(b.c * b.d) + abs(b.f * b.g))
    gap = rows - exact  # = h_exact - h_smooth
    assert np.all(gap <= m.terrain.above_m + radius + TOL)
    assert np.all(-gap <= m.terrain.below_m + TOL)
    # and the same definition on NumPy gives the NLP's numbers
    np.testing.assert_allclose(
        m.terrain_clearance(p.states[..., 0], p.states[..., 1], p.states[..., 2]), rows, atol=TOL
    )


def test_lateral_acceleration(three):
    p, m, details, _, rates = three
    rows = _rows(lambda v, a: m.lateral_accel(v, a), p.states[..., 3:6], rates[..., 3:6])[0]
    np.testing.assert_allclose(rows, details["lateral_accel"], rtol=0, atol=TOL)


def test_separation(three):
    p, m, details, flight, _ = three
    pos = p.states[..., 0:3]
    n_v = pos.shape[0]
    d2 = [_rows(lambda a, b: separation_sq(a, b), pos[a], pos[b])[0]
          for a in range(n_v) for b in range(a + 1, n_v)]  # fmt: skip
    nlp = float(np.sqrt(np.min(d2)))
    assert nlp == pytest.approx(details["min_separation_m"], abs=TOL)
    assert flight.metrics()["min_separation_m"] == pytest.approx(nlp, abs=TOL)


def test_power(three):
    p, m, _, flight, _ = three
    pw = power_samples(m, p.t, p.states, p.controls)
    np.testing.assert_allclose(pw["electrical"], p.details["power"]["electrical"], rtol=0, atol=TOL)
    np.testing.assert_allclose(flight.power["electrical"], pw["electrical"], rtol=1e-12, atol=TOL)
    np.testing.assert_allclose(flight.power["shaft"], pw["shaft"], rtol=1e-12, atol=TOL)
    # the NLP's running cost with the electrical objective is that power
    elec = replace(m, scenario=m.scenario.with_solver(objective={"electrical": 1.0}))
    t = np.broadcast_to(p.t[None, :, None], (*p.states.shape[:2], 1))
    rows = _rows(lambda tt, x, u: vehicle_cost(elec, m.wind, tt[0], x, u), t, p.states, p.controls)[
        0
    ]
    np.testing.assert_allclose(rows, pw["electrical"], rtol=1e-12, atol=TOL)


def test_state_bounds_and_ceiling(three):
    p, m, _, flight, _ = three
    checked = checked_state_bounds(m.state_bounds, m.scenario.limits.ceiling_m)
    np.testing.assert_array_equal(np.asarray(flight.limits["state_bounds"]), checked)
    # without the NLP's margins its bounds are the checked ones (positions: the checks
    # bound the ceiling only; the NLP also the leader's box where the terrain has one)
    bare = replace(m, scenario=m.scenario.with_solver(bound_margin=0.0))
    nlp = nlp_state_bounds(bare)
    np.testing.assert_array_equal(nlp[3:], checked[3:])
    assert checked[2, 1] == m.scenario.limits.ceiling_m


def test_no_fly_zone_clearance(tiny_plan):
    """A zone by the tiny route: the NLP's smooth distance is a lower bound of the exact one
    (the verification's and the closed loop's, equal to 1e-9), below the largest half-plane
    distance by at most log(m)/k (the log-sum-exp's own bound; docs/model.md)."""
    import math
    import tomllib
    from pathlib import Path

    from gpmform.formation import build_model
    from gpmform.planfolder import Plan
    from gpmform.scenario import scenario_from_dict
    from gpmform.world.nofly import SHARPNESS_PER_M

    d = tomllib.loads((Path(__file__).parent / "data" / "tiny.toml").read_text())
    square = [[40.0, 12.0], [60.0, 12.0], [60.0, 30.0], [40.0, 30.0]]
    d["no_fly"] = [{"vertices_m": square}]
    scn = scenario_from_dict(d)
    m = build_model(scn)
    p = Plan.from_trajectory(scn, tiny_plan.t, tiny_plan.states, tiny_plan.controls, model=m)
    rates = np.gradient(p.states, p.t, axis=1)
    _, details = verify_samples(m, p.t, p.states, p.controls, rates)
    flight = _record(p, p.states, p.controls, np.zeros(p.states.shape[:2], bool), m.wind)
    np.testing.assert_allclose(flight.obstacle_clearance, details["obstacle_clearance"], atol=TOL)
    rs = scn.limits.safety_distance_m
    (zone,) = m.zones
    rows = _rows(lambda q: m.zone_clearance([(q[0], q[1])], 0.0), p.states[..., 0:2])
    smooth = np.min(rows, axis=0) + rs  # the row is d_smooth - R_s, one per convex part
    exact_zone = zone.clearance(p.states[..., 0], p.states[..., 1])
    # the verification's clearance: the nearer of the zone and tiny's peak
    assert np.all(details["obstacle_clearance"] <= exact_zone + TOL)
    assert np.all(smooth <= exact_zone + TOL)
    # the largest half-plane distance, written here from the square's edges
    half = np.max([p.states[..., 1] - 30.0, 40.0 - p.states[..., 0],
                   p.states[..., 0] - 60.0, 12.0 - p.states[..., 1]], axis=0)  # fmt: skip
    assert np.all(half - smooth <= math.log(4) / SHARPNESS_PER_M + TOL)
    assert np.all(half <= exact_zone + TOL)
