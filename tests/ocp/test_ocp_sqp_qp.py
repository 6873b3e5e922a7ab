"""gpmform's SQP's QP solver (IPOPT given the QP's derivatives) against qpOASES."""

from __future__ import annotations

import casadi as ca
import numpy as np

from gpmform.ocp.sqp import QPSOL_DEFAULTS, _IpoptQP


def _random_qp(seed: int, n: int = 12, m: int = 7):
    """A sparse convex QP with equality and inequality rows and bounds (seeded)."""
    rng = np.random.default_rng(seed)
    dense_h = rng.standard_normal((n, n)) * (rng.random((n, n)) < 0.3)
    h = dense_h @ dense_h.T + np.eye(n)
    a = rng.standard_normal((m, n)) * (rng.random((m, n)) < 0.4)
    c = rng.standard_normal(n)
    # rows about a point inside the box, so that the QP is feasible: three equalities
    a_x0 = a @ rng.uniform(-0.1, 0.1, n)
    lba = a_x0 - np.where(np.arange(m) < 3, 0.0, rng.random(m))
    uba = a_x0 + np.where(np.arange(m) < 3, 0.0, rng.random(m))
    return ca.DM(h).sparsity(), ca.DM(h), ca.DM(a), c, lba, uba


def test_the_ipopt_qp_matches_qpoases():
    for seed in range(4):
        h_sp, h, a, c, lba, uba = _random_qp(seed)
        a = ca.DM(ca.sparsify(a))
        n = h_sp.size1()
        box = {"lbx": -0.3 * np.ones(n), "ubx": 0.3 * np.ones(n)}
        ours = _IpoptQP(h_sp, a.sparsity()).solver(QPSOL_DEFAULTS["nlpsol"]["nlpsol_options"])
        res = ours(h=h, g=c, a=a, lba=lba, uba=uba, **box)
        assert ours.stats()["success"]
        ref = ca.conic("ref", "qpoases", {"h": h_sp, "a": a.sparsity()}, {"printLevel": "none"})(
            h=h, g=c, a=a, lba=lba, uba=uba, **box
        )
        np.testing.assert_allclose(np.asarray(res["x"]), np.asarray(ref["x"]), atol=1e-7)
        np.testing.assert_allclose(np.asarray(res["lam_a"]), np.asarray(ref["lam_a"]), atol=1e-6)
        np.testing.assert_allclose(np.asarray(res["lam_x"]), np.asarray(ref["lam_x"]), atol=1e-6)
        assert np.any(np.abs(np.asarray(ref["lam_x"])) > 1e-3)  # some bound is active
