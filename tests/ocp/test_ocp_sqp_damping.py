"""gpmform's SQP with its Hessian damped from the first QP (``damping_start``)."""

from __future__ import annotations

import casadi as ca
import pytest

from gpmform import examples, ocp
from gpmform.ocp.sqp import SQP


def test_the_first_steps_are_damped_newton_steps():
    """min (x - 3)^2 from x = 0 with damping delta: each step is 2 (3 - x) / (2 + delta), a
    closed form; delta = 2 on the first QP, 0.2 on the second (each full step divides
    it by 10): x = 1.5, then 1.5 + 3 / 2.2. Undamped, one Newton step reaches 3."""
    x, p = ca.MX.sym("x"), ca.MX.sym("p", 0)
    nlp = {"x": x, "p": p, "f": (x - 3) ** 2, "g": x}
    bounds = {"lbx": -10, "ubx": 10, "lbg": -10, "ubg": 10}
    damped = SQP(nlp, {"damping_start": 2.0, "qpsol": "qrqp"})
    damped(x0=0.0, **bounds)
    f = [h["f"] for h in damped.stats()["history"]]
    assert f[1] == pytest.approx((1.5 - 3) ** 2, rel=1e-9)
    assert f[2] == pytest.approx((1.5 + 3 / 2.2 - 3) ** 2, rel=1e-9)
    assert damped.stats()["success"]
    plain = SQP(nlp, {"qpsol": "qrqp"})
    plain(x0=0.0, **bounds)
    assert plain.stats()["history"][1]["f"] == pytest.approx(0.0, abs=1e-12)


def test_a_damped_start_reaches_the_same_optimum():
    """A proximal start on a nonlinear problem shortens the first steps, not the answer:
    the brachistochrone's published t_f = 1.8016031225 s (the cycloid) to 1e-8."""
    damped = ocp.solve(examples.brachistochrone(), "sqp", {"damping_start": 0.1})
    assert damped.success, damped.status
    assert damped.objective == pytest.approx(1.8016031225, rel=1e-8)


@pytest.mark.parametrize("bad", [-1.0, float("nan"), "0.1", True])
def test_a_bad_damping_start_is_refused(bad):
    with pytest.raises(ocp.SolverError, match="damping_start"):
        ocp.solve(examples.brachistochrone(), "sqp", {"damping_start": bad})
