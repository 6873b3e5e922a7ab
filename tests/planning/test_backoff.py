"""solver.backoff: the NLP's rows tightened by name, the verification's limits unchanged."""

from __future__ import annotations

import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from gpmform.formation import build_model, build_transformed
from gpmform.formation.transformed import clearance_margin, nlp_control_bounds, nlp_state_bounds
from gpmform.planning import plan, planning_mesh
from gpmform.scenario import ScenarioError, load_scenario, scenario_from_dict

TINY = Path(__file__).parents[1] / "data" / "tiny.toml"


def _tiny(**backoff):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the seed vehicle's figure-of-merit note
        scn = load_scenario(TINY)
    return replace(scn, solver=replace(scn.solver, backoff=backoff))


def test_a_backoff_tightens_exactly_the_named_bound():
    """vx backed off by 1.5 m/s and U1 by 10 % of its half-width: those rows move by that
    much beyond the bound margin, every other bound and the verification's limits stay."""
    base = build_model(_tiny())
    tight = build_model(_tiny(**{"state.vx": (1.5, False), "control.U1": (0.1, True)}))
    sb0, sb1 = nlp_state_bounds(base), nlp_state_bounds(tight)
    np.testing.assert_allclose(sb1[3], sb0[3] + [1.5, -1.5], atol=1e-12)
    np.testing.assert_array_equal(np.delete(sb1, 3, axis=0), np.delete(sb0, 3, axis=0))
    cb0, cb1 = nlp_control_bounds(base), nlp_control_bounds(tight)
    d = 0.1 * 0.5 * np.ptp(base.control_bounds[0])
    np.testing.assert_allclose(cb1[0], cb0[0] + [d, -d], atol=1e-12)
    np.testing.assert_array_equal(cb1[1:], cb0[1:])
    np.testing.assert_array_equal(tight.state_bounds, base.state_bounds)  # what is verified


def test_clearance_backoffs_move_their_rows():
    scn = _tiny(terrain=(0.3, False), obstacles=(0.4, False), ceiling=(0.2, False))
    m = build_model(scn)
    margin = scn.solver.constraint_margin_m
    assert clearance_margin(m, "terrain") == pytest.approx(margin + 0.3)
    assert clearance_margin(m, "obstacles") == pytest.approx(margin + 0.4)
    ph = build_transformed(m, planning_mesh(scn)).phases[0]
    row = next(c for c in ph.path if c.name == "terrain_clearance")
    np.testing.assert_allclose(row.lower, scn.limits.ground_clearance_m + margin + 0.3)
    z = next(v for v in ph.states if v.name == "z")
    assert z.upper == pytest.approx(scn.limits.ceiling_m - margin - 0.2)


def test_a_plan_with_a_backoff_stays_that_far_from_its_bound():
    """The tiny plan reaches vx = 4.0 of 5 m/s; backed off by 1.5 m/s it stays at or below
    5 (1 - bound_margin) - 1.5 at every NLP point, and within the polynomials' overshoot
    between them (0.1 m/s here) on the dense grid; still verified against the full 5 m/s."""
    nominal = plan(_tiny())
    assert nominal.states[..., 3].max() > 3.9
    p = plan(_tiny(**{"state.vx": (1.5, False)}))
    assert p.status == "verified"
    limit = 5.0 * (1 - p.scenario.solver.bound_margin) - 1.5
    assert p.solution.phase().x_points[:, 3].max() <= limit + 1e-6
    assert p.states[..., 3].max() <= limit + 0.1
    bound = next(c for c in p.checks if c.name == "bound violation")
    assert bound.limit == nominal.scenario.verification.max_bound_violation


@pytest.mark.parametrize(
    ("backoff", "match"),
    [
        ({"state.vq": 1.0}, "solver.backoff.vq is not a bound or family|state.vq"),
        ({"terrain": {"relative": 0.1}}, "clearance back-off is absolute"),
        ({"state.vx": {"relative": 0.7}}, "must be < 0.5"),
        ({"state.vx": -1}, "solver.backoff.state.vx"),
        ({"state.vx": {"fraction": 0.1}}, "relative"),
    ],
)
def test_a_bad_backoff_is_one_line_naming_the_key(backoff, match):
    with pytest.raises(ScenarioError, match=match):
        scenario_from_dict({"solver": {"backoff": backoff}})


@pytest.mark.parametrize(
    ("backoff", "match"),
    [
        ({"state.z": 1.0}, "positions have no bound"),
        ({"state.vx": 5.0}, "closes the bound"),
        ({"ceiling": 100.0}, "leaves no room under limits.ceiling_m"),
    ],
)
def test_a_backoff_that_cannot_work_is_refused(backoff, match):
    with pytest.raises(ScenarioError, match=match):
        scenario_from_dict({"solver": {"backoff": backoff}})


def test_an_unquoted_dotted_toml_key_reads_as_the_bound():
    import tomllib

    d = tomllib.loads("[solver.backoff]\nstate.vx = 1.5\ncontrol.U1 = { relative = 0.1 }\n")
    scn = scenario_from_dict(d)
    assert scn.solver.backoff == {"state.vx": (1.5, False), "control.U1": (0.1, True)}


def test_a_warm_start_from_a_plan_reaches_the_same_optimum(tmp_path):
    """plan(warm=) starts from the given plan's trajectory: the same verified optimum as
    from the obstacle-aware guess (J to 1e-6); a plan read back from its folder carries
    no solution, so it starts nothing."""
    from gpmform import read_plan

    nominal = plan(_tiny())
    scn = _tiny(**{"state.vx": (1.5, False)})
    cold, hot = plan(scn), plan(scn, warm=nominal)
    assert hot.summary.get("warm_start") is True and "warm_start" not in cold.summary
    assert hot.status == cold.status == "verified"
    assert hot.summary["objective"] == pytest.approx(cold.summary["objective"], rel=1e-6)
    nominal.write(tmp_path / "nom")
    again = plan(scn, warm=read_plan(tmp_path / "nom"))
    assert "warm_start" not in again.summary
