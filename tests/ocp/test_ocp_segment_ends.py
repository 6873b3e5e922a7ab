"""Constraints at segment ends (``Phase.enforce_at_segment_ends``).

The problem is Bryson-Denham's double integrator (x <= 1/9 active on [1/3, 2/3], J* = 4)
with the control bounded by |u| <= 5: the unconstrained optimum starts at u(0) = -6, so the
bound is active at the start, and on this mesh the control polynomial of a segment,
extrapolated to its end, leaves the bound by 0.12 unless the end rows hold it there.
"""

from __future__ import annotations

import numpy as np
import pytest

from gpmform import ocp
from gpmform.ocp.nodes import lagrange_matrix, support_points

U_MAX = 5.0
X_MAX = 1.0 / 9.0
SEGMENTS, ORDER = 6, 5


def _problem(ends: bool) -> ocp.Problem:
    prob = ocp.Problem("bryson-denham-ends")
    ph = prob.add_phase("main", t0=0.0, tf=1.0)
    ph.add_state("x", initial=0.0, final=0.0, lower=-10.0, upper=10.0)
    ph.add_state("v", initial=1.0, final=-1.0, lower=-10.0, upper=10.0)
    ph.add_control("u", lower=-U_MAX, upper=U_MAX)
    ph.set_dynamics(lambda t, x, u, p: [x.v, u.u])
    ph.set_lagrange(lambda t, x, u, p: 0.5 * u.u**2)
    ph.add_path_constraint("ceiling", lambda t, x, u, p: x.x, upper=X_MAX)  # state only
    ph.add_path_constraint("thrust", lambda t, x, u, p: u.u + 0.0 * x.v, lower=-U_MAX)
    if ends:
        ph.enforce_at_segment_ends(path=("ceiling", "thrust"))
    ph.set_mesh(ocp.Mesh.uniform(SEGMENTS, ORDER))
    return prob


@pytest.fixture(scope="module")
def solved():
    out = {}
    for ends in (False, True):
        tr = ocp.Transcription(_problem(ends), "ipopt", {"tol": 1e-10})
        out[ends] = (tr, tr.solve())
    return out


def test_end_rows_counted_once_per_boundary_for_state_only_rows(solved):
    # control-dependent rows (the thrust row and the control bound) at both ends of every
    # segment; the state-only ceiling once per boundary point (its two neighbours' ends are
    # the same support point); no state-bound rows (the points carry them as bounds)
    extra = solved[True][0].n_constraints - solved[False][0].n_constraints
    assert extra == 2 * SEGMENTS * 2 + (SEGMENTS + 1) * 1


def test_control_held_at_segment_ends_only_with_end_rows(solved):
    for ends, (_, sol) in solved.items():
        ph = sol.phase()
        fr = np.asarray(ph.mesh.fractions)
        lo = np.concatenate([fr[:-1], fr[1:] - 1e-12])  # each segment's start and end
        _, u = ph.interpolate(lo)
        worst = float(np.min(u))
        if ends:
            assert worst >= -U_MAX - 1e-7
        else:  # the failure the end rows exist for (so this test can fail)
            assert worst < -U_MAX - 1e-3


def test_state_polynomial_at_segment_end_is_the_next_support_point(solved):
    # why no state rows are needed at tau = +1: k-point Gauss quadrature integrates the
    # degree-(k-1) derivative exactly, so the quadrature row makes them equal (to the
    # solver's tolerance on the collocation rows)
    ph = solved[True][1].phase()
    offs = ph.mesh.point_offsets()
    pts = ph.x_points
    for s, k in enumerate(ph.mesh.orders):
        end = lagrange_matrix(support_points(k), [1.0]) @ pts[offs[s] : offs[s] + k + 1]
        np.testing.assert_allclose(end.ravel(), pts[offs[s + 1]], atol=1e-8)


def test_end_rows_only_add_constraints(solved):
    # J* = 4 with the state constraint alone (Bryson & Ho); the control bound and then the
    # end rows can only raise it. The state-only row holds on a dense grid with end rows.
    j_nodes = solved[False][1].stats["objective"]
    j_ends = solved[True][1].stats["objective"]
    assert 4.0 < j_nodes <= j_ends + 1e-9
    ph = solved[True][1].phase()
    x, _ = ph.interpolate(np.linspace(0.0, 1.0, 2001))
    assert float(np.max(x[:, 0])) <= X_MAX + 1e-4
