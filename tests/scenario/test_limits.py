"""The input limits (gpmform.scenario.limits) and the pre-solve checks' building blocks."""

from __future__ import annotations

import numpy as np
import pytest

from gpmform.ocp.solvers import OptionError, check_options
from gpmform.scenario import limits, seed_toml_text
from gpmform.world import terrain, terrain_from_dict


def test_the_seed_is_far_inside_every_text_limit():
    limits.check_text(seed_toml_text(), "seed")
    depth, _ = limits._max_nesting(seed_toml_text())
    assert depth <= 4


def test_brackets_and_dots_inside_strings_and_comments_do_not_count():
    text = 'name = "[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[ a.b.c.d"\n'
    text += "# " + "[" * 100 + "\n" + "x = '" + "{" * 100 + "'\n" + 'y = """\n' + "[" * 50 + '"""\n'
    text += "z = 1.5e3\n"
    assert limits._max_nesting(text)[0] <= 1


@pytest.mark.parametrize(
    ("text", "depth"),
    [("a = " + "[" * 40 + "1" + "]" * 40, 40), ("[" + ".".join("k" * 40) + "]\n", 40)],
)
def test_nesting_is_estimated_from_above(text, depth):
    assert limits._max_nesting(text)[0] >= depth
    with pytest.raises(limits.LimitError, match="nested"):
        limits.check_text(text, "f.toml")


def test_tree_limits_name_the_key():
    with pytest.raises(limits.LimitError, match=r"^mission\.goal_m\[0\] = 1e\+07 is beyond"):
        limits.check_tree({"mission": {"goal_m": [1e7, 0.0, 0.0]}})
    with pytest.raises(limits.LimitError, match=r"^wind\.random\.v_max_mps = 1e-300 is below"):
        limits.check_tree({"wind": {"random": {"v_max_mps": 1e-300}}})
    with pytest.raises(limits.LimitError, match=r"^terrain\.peaks has 1001 entries"):
        limits.check_tree({"terrain": {"peaks": [{}] * 1001}})
    # seeds and solver options are not magnitudes
    limits.check_tree({"wind": {"random": {"seed": 2**62}}, "solver": {"options": {"tol": 1e-20}}})


def test_the_keepout_search_without_negligible_peaks_gives_the_same_cylinders(monkeypatch):
    rng = np.random.default_rng(5)
    peaks = [
        {"x_m": float(x), "y_m": float(y), "height_m": float(h), "sigma_x_m": float(s),
         "sigma_y_m": float(s * 1.2)}
        for x, y, h, s in zip(rng.uniform(0, 1500, 12), rng.uniform(0, 1500, 12),
                              rng.uniform(5, 60, 12), rng.uniform(30, 90, 12), strict=True)
    ]  # fmt: skip
    t = terrain_from_dict({"peaks": peaks})
    pruned = t.keepouts(10.0)
    assert t.keepout_search_pairs(10.0) < len(peaks) ** 2  # some peaks were left out
    # the reference: every peak in every search, as before the pruning
    monkeypatch.setattr(
        terrain.Terrain, "_peaks_within", lambda self, x, y, r: list(range(len(self.peaks)))
    )
    assert t.keepout_search_pairs(10.0) == len(peaks) ** 2
    assert t.keepouts(10.0) == pruned


@pytest.mark.parametrize(
    ("name", "options", "key", "reason"),
    [
        ("ipopt", {"max_iter": -5}, "max_iter", "not a valid setting"),
        ("ipopt", {"tol": 1e-8, "mu_strategy": "bogus"}, "mu_strategy", "monotone, adaptive"),
        ("ipopt", {"max_iterz": 5}, "max_iterz", "No such IPOPT option"),
        ("ipopt", {"tol": "small"}, "tol", "type mismatch"),
        ("ipopt", {"start_multipliers": "zero"}, "start_multipliers", "SQP"),
        ("sqp", {"bogus": 1}, "bogus", "not an option of gpmform's SQP"),
        ("sqpmethod", {"bogus": 1}, "bogus", "Unknown option"),
        ("sqpmethod", {"max_iter": -1}, "max_iter", ">= 0"),
        ("sqp", {"max_iter": -1}, "max_iter", ">= 0"),
        ("sqp", {"start_multipliers": "x"}, "start_multipliers", "least-squares"),
        ("ipopt", {"max_iter": 10**18}, "max_iter", "beyond IPOPT's integer range"),
        ("ipopt", {"max_iter": 4294967301.0}, "max_iter", "beyond IPOPT's integer range"),
        ("ipopt", {"tol": float("nan")}, "tol", "not NaN"),
        ("ipopt", {"max_iter": True}, "max_iter", "'yes'/'no'"),
        ("sqp", {"qpsol_options": 5}, "qpsol_options", "must be a table"),
        ("sqp", {"qpsol_options": {"nlpsol_options": 5}}, "qpsol_options.nlpsol_options", "table"),
        ("sqp", {"qpsol_options": {"bogus": 1}}, "qpsol_options.bogus", "nlpsol_options"),
        ("sqp", {"qpsol": 5}, "qpsol", "CasADi QP solver"),
    ],
)
def test_solver_options_are_checked_by_the_solver(name, options, key, reason):
    with pytest.raises(OptionError) as info:
        check_options(name, options)
    assert info.value.key == key and reason in info.value.reason


def test_good_solver_options_pass():
    check_options("ipopt", {"max_iter": 50, "tol": 1e-8, "mu_strategy": "monotone"})
    check_options("sqp", {"max_iter": 10, "start_multipliers": "zero", "max_wall_time_s": 5})
    check_options("sqp", {"qpsol_options": {"nlpsol_options": {"ipopt.tol": 1e-9}}})
    # real-valued IPOPT options take numbers beyond a C int
    check_options("ipopt", {"max_cpu_time": 3_000_000_000, "nlp_upper_bound_inf": 10**18})
    check_options("sqp", {"qpsol": "osqp", "qpsol_options": {"osqp": {"verbose": False}}})
