"""A failed plan names the most violated constraint family of the last iterate, and when."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

from gpmform.planning import plan
from gpmform.scenario import scenario_from_dict

TINY = Path(__file__).parents[1] / "data" / "tiny.toml"


def test_a_failed_solve_names_the_most_violated_family_and_time():
    d = tomllib.loads(TINY.read_text(encoding="utf-8"))
    d["solver"].update(max_mesh_iterations=0, options={"max_iter": 3})  # stops far from feasible
    p = plan(scenario_from_dict(d))
    s = p.summary
    assert s["status"] == "failed" and s["solver_status"] == "Maximum_Iterations_Exceeded"
    worst = next(v for v in p.solution.violations() if v["scaled"] > 0)
    assert worst["scaled"] > 1e-6  # three iterations do not reach a feasible point
    m = re.fullmatch(r"most violated at the last iterate: (.+?)(?: at t = ([0-9.]+) s)?, by (.+)",
                     s["failure"])  # fmt: skip
    assert m, s["failure"]
    assert worst["name"] in m.group(1) or worst["kind"] == "path"
    if m.group(2) is not None:
        assert 0.0 <= float(m.group(2)) <= d["mission"]["duration_s"]
    assert float(m.group(3)) == float(f"{worst['violation']:.3g}")


def test_hover_in_a_steady_wind_holds_still_and_is_checked_before_solving():
    """The hover the check computes is an equilibrium of the vehicle model (zero
    translational acceleration), its tilt the closed form atan(D / m g) for a horizontal
    wind; a wind the thrust or tilt limits cannot hold is refused naming the keys."""
    import math

    import numpy as np
    import pytest

    from gpmform.formation import build_model
    from gpmform.formation.feasibility import FeasibilityError, check_hover, hover_in_wind
    from gpmform.scenario import load_scenario
    from gpmform.vehicle.dynamics import rhs

    p = load_scenario("seed").vehicle
    w = np.array([8.0, -6.0, 0.0])
    h = hover_in_wind(p, w)
    x = np.zeros(12)
    x[6], x[7] = h.roll_rad, h.pitch_rad
    acc = np.asarray(rhs(x, np.array([h.u1_N, 0.0, 0.0, 0.0]), w, p), dtype=float).ravel()[3:6]
    assert np.abs(acc).max() < 1e-9
    k = 0.5 * p.air_density * p.body_area_m2 * p.drag_coeff
    drag = k * math.sqrt(100.0 + p.speed_smooth_mps**2) * 10.0
    assert h.drag_N == pytest.approx(drag, rel=1e-12)
    assert h.tilt_rad == pytest.approx(math.atan(drag / p.hover_thrust_N), rel=1e-9)

    import tomllib

    from gpmform.scenario import scenario_from_dict, seed_toml_text

    d = tomllib.loads(seed_toml_text())
    d["wind"]["weights"] = {"steady": 1.0, "gust": 0.0, "ramp": 0.0, "random": 0.0}
    d["wind"]["steady"]["speed_mps"] = 40.0
    d["limits"]["u1_N"] = [0.0, 5.0]
    with pytest.raises(FeasibilityError, match=r"limits\.u1_N: holding still in the steady"):
        check_hover(build_model(scenario_from_dict(d)))
