"""gpmform's SQP with its Hessian damped from the first QP (``damping_start``)."""

from __future__ import annotations

import pytest

from gpmform import examples, ocp


def test_a_damped_start_reaches_the_same_optimum():
    """A proximal start (damping 0.1 on the first QP, divided by 10 at each full step)
    shortens the first steps but not the answer: the brachistochrone's published
    t_f = 1.8016031225 s (the cycloid) to 1e-8, as without it."""
    plain = ocp.solve(examples.brachistochrone(), "sqp", {})
    damped = ocp.solve(examples.brachistochrone(), "sqp", {"damping_start": 0.1})
    assert plain.success and damped.success, damped.status
    assert damped.stats["damping_max"] >= 0.1
    assert damped.objective == pytest.approx(1.8016031225, rel=1e-8)
    assert plain.objective == pytest.approx(1.8016031225, rel=1e-8)


@pytest.mark.parametrize("bad", [-1.0, float("nan"), "0.1"])
def test_a_bad_damping_start_is_refused(bad):
    with pytest.raises(ocp.SolverError, match="damping_start"):
        ocp.solve(examples.brachistochrone(), "sqp", {"damping_start": bad})
