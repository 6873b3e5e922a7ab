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
