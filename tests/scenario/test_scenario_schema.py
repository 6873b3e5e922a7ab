"""Scenario validation: every kind of bad input gives a clear, key-naming error."""

from __future__ import annotations

import copy
import tomllib

import pytest

from gpmform.scenario import ScenarioError, load_scenario, scenario_from_dict, seed_toml_text


def seed_dict() -> dict:
    return tomllib.loads(seed_toml_text())


def test_seed_world_is_the_seed_with_a_translating_formation():
    """Every key of ``seed-world`` equals the seed's except the name and the frame."""
    a, b = tomllib.loads(seed_toml_text("seed")), tomllib.loads(seed_toml_text("seed-world"))
    assert (a["formation"]["frame"], b["formation"]["frame"]) == ("heading", "world")
    assert b["name"] == "seed-world"
    for d in (a, b):
        del d["formation"]["frame"], d["name"]
    assert a == b
    assert load_scenario("seed-world").formation.frame == "world"
    with pytest.raises(ValueError, match="unknown built-in"):
        seed_toml_text("seed-heading")


def test_seed_loads_with_the_papers_numbers():
    scn = load_scenario("seed")
    assert scn.mission.start_m == (20.0, 20.0, 2.0)
    assert scn.mission.goal_m == (1200.0, 1200.0, 2.0)
    assert scn.mission.duration_s == 350.0
    assert scn.mission.start_velocity_mps == (2.0, 0.0, 0.0)
    assert scn.mission.start_attitude_deg == (60.0, 0.0, 0.0)
    assert scn.limits.u1_N == (0.0, 12.03)
    assert scn.limits.rate_radps == 1.7
    assert len(scn.formation.rows) == 3 and sum(scn.formation.rows) == 6
    w = scn.source["wind"]["weights"]
    assert (w["steady"], w["gust"], w["ramp"], w["random"]) == (0.3, 0.3, 0.2, 0.2)
    assert len(scn.keepouts) >= 3  # peaks above the ceiling become cylinders


def _mutated(path: tuple, value) -> dict:
    d = copy.deepcopy(seed_dict())
    node = d
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = value
    return d


@pytest.mark.parametrize(
    ("path", "value", "expected"),
    [
        (("mission", "duration_s"), -3.0, "mission.duration_s must be > 0"),
        (("mission", "start_m"), [1.0, 2.0], "mission.start_m must be a list of 3 numbers"),
        (("mission", "goal_m"), [1.0, 2.0, "x"], "mission.goal_m[2] must be a number"),
        (("mission", "speed"), 3.0, "mission.speed is not a known key"),
        (("formation", "rows"), [2, 3], "formation.rows[0] must be 1"),
        (("formation", "spacing_m"), 0.0, "formation.spacing_m must be > 0"),
        (("formation", "max_bank_deg"), 95.0, "formation.max_bank_deg must be < 90"),
        (("limits", "u1_N"), [-1.0, 12.0], "limits.u1_N"),
        (("limits", "ceiling_m"), 0.5, "ceiling_m must exceed"),
        (("solver", "name"), "snopt", "solver.name must be one of ipopt, sqp"),
        (("solver", "formulation"), "both", "solver.formulation must be one of"),
        (
            ("solver", "refine_until"),
            "converged",
            "solver.refine_until must be one of verified, tolerance",
        ),
        (("verification", "samples_per_second"), 5.0, "samples_per_second must be >= 20"),
        (
            ("wind", "weights"),
            {"steady": 0.5, "gust": 0.3, "ramp": 0.2, "random": 0.2},
            "wind.weights",
        ),
        (("vehicle", "mass_kg"), -1.0, "vehicle.mass_kg"),
        (
            ("terrain", "peaks"),
            [{"x_m": 0.0, "y_m": 0.0, "height_m": -3.0, "sigma_x_m": 10.0, "sigma_y_m": 10.0}],
            "terrain.peaks[0]",
        ),
    ],
)
def test_bad_values_name_the_key(path, value, expected):
    with pytest.raises(ScenarioError) as err:
        scenario_from_dict(_mutated(path, value))
    msg = str(err.value)
    assert expected in msg
    assert "\n" not in msg  # one line


def test_unknown_section_is_rejected():
    d = seed_dict()
    d["mision"] = {}
    with pytest.raises(ScenarioError, match="mision is not a known section"):
        scenario_from_dict(d)


def test_missing_file_and_bad_toml(tmp_path):
    with pytest.raises(ScenarioError, match="not found"):
        load_scenario(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[mission\nduration_s = 3")
    with pytest.raises(ScenarioError, match="not valid TOML"):
        load_scenario(bad)


def test_seed_text_round_trips(tmp_path):
    f = tmp_path / "copy.toml"
    f.write_text(seed_toml_text())
    a, b = load_scenario(f), load_scenario("seed")
    assert a.mission == b.mission and a.limits == b.limits and a.keepouts == b.keepouts
