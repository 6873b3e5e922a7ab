"""The NLP's row collector and the rows a transcription writes with it.

References: the rows' physical values, bounds and scales are recomputed here with NumPy
from the decoded unknowns and the problem's own definitions, independently of the
transcription's CasADi expressions.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from gpmform import ocp
from gpmform.ocp.layout import Rows

G0 = 9.80665
CEIL, CEIL_SCALE = 15.0, 3.0
SPEED = (-40.0, 40.0)
BAND = (0.0, 30.0)


# ---------------------------------------------------------------------- the collector
def test_rows_keep_bounds_scales_and_kinds_with_their_rows():
    x = ca.MX.sym("x", 3)
    rows = Rows()
    a = rows.add(x[:2], 0.0, 0.0, np.array([2.0, 4.0]), "defect")
    b = rows.add(ca.vertcat(x[2]), -1.0, np.inf, 5.0, "duration")
    c = rows.add(x, np.array([-1.0, -2.0, -3.0]), np.array([1.0, 2.0, 3.0]), 7.0, "path")
    assert (a, b, c) == (slice(0, 2), slice(2, 3), slice(3, 6))
    assert rows.n == 6
    done = rows.finish()
    np.testing.assert_array_equal(done.lower, [0, 0, -1, -1, -2, -3])
    np.testing.assert_array_equal(done.upper, [0, 0, np.inf, 1, 2, 3])
    np.testing.assert_array_equal(done.scale, [2, 4, 5, 7, 7, 7])
    assert list(done.kinds) == ["defect"] * 2 + ["duration"] + ["path"] * 3
    g = ca.Function("g", [x], [done.g])([10.0, 20.0, 30.0])
    np.testing.assert_array_equal(np.asarray(g).ravel(), [10, 20, 30, 10, 20, 30])


@pytest.mark.parametrize(
    "lower, upper, scale, what",
    [
        (np.zeros(2), 0.0, 1.0, "2 lower bounds for 3 rows"),
        (0.0, np.zeros(4), 1.0, "4 upper bounds for 3 rows"),
        (0.0, 0.0, np.ones((3, 1)), "scales for 3 rows"),
    ],
)
def test_rows_refuse_bounds_or_scales_of_another_size(lower, upper, scale, what):
    rows = Rows()
    with pytest.raises(ValueError, match=f"event rows: .*{what}"):
        rows.add(ca.MX.sym("e", 3), lower, upper, scale, "event")
    assert rows.n == 0 and rows.finish().lower.size == 0


def test_rows_refuse_a_matrix():
    with pytest.raises(ValueError, match="expected a column"):
        Rows().add(ca.MX.sym("m", 2, 2), 0.0, 0.0, 1.0, "path")


# ---------------------------------------------------------------------- a transcription
def _problem() -> ocp.Problem:
    """Two brachistochrone phases with a parameter, path rows (vector and scaled), events,
    a linkage and segment-end rows: every kind of row but the lifted copies."""
    prob = ocp.Problem("rows")
    prob.add_parameter("k", lower=-10.0, upper=10.0, guess=0.5)
    a = prob.add_phase("a", t0=0.0, tf=ocp.Free(0.1, 5.0, guess=0.9))
    b = prob.add_phase("b", t0=ocp.Free(0.1, 5.0, guess=0.9), tf=ocp.Free(0.2, 10.0, guess=1.8))

    def dyn(t, x, u, p):
        return [x.v * ca.sin(u.theta), -x.v * ca.cos(u.theta), G0 * ca.cos(u.theta) + 0.01 * p.k]

    for ph, first in ((a, True), (b, False)):
        ph.add_state("x", initial=0.0 if first else None, final=None if first else 10.0)
        ph.add_state("y", initial=10.0 if first else None, lower=0.0, upper=20.0)
        ph.add_state("v", initial=0.0 if first else None, lower=0.0, upper=50.0)
        ph.add_control("theta", lower=0.0, upper=math.pi)
        ph.set_dynamics(dyn)
        ph.add_path_constraint(
            "speed_band",
            lambda t, x, u, p: [x.v * ca.cos(u.theta), x.y + x.x],
            lower=[SPEED[0], BAND[0]],
            upper=[SPEED[1], BAND[1]],
        )
        ph.add_path_constraint("ceiling", lambda t, x, u, p: x.y, upper=CEIL, scale=CEIL_SCALE)
        ph.set_mesh(ocp.Mesh.uniform(3, 4))
    b.enforce_at_segment_ends()
    b.add_event_constraint(
        "arrive", lambda s, e, p: [e.x.y - 5.0, e.t - s.t], lower=[0.0, 0.0], upper=[0.0, np.inf]
    )
    b.set_mayer(lambda start, end, p: end.t + 0.1 * p.k**2)
    prob.link(a, b)
    return prob


@pytest.fixture(scope="module")
def tr():
    return ocp.Transcription(_problem(), "ipopt")


@pytest.fixture(scope="module")
def at_random(tr):
    """A random point strictly inside the variable bounds, its rows in physical units."""
    rng = np.random.default_rng(7)
    lo = np.where(np.isfinite(tr.lbz), tr.lbz, -2.0)
    hi = np.where(np.isfinite(tr.ubz), tr.ubz, 2.0)
    z = lo + (hi - lo) * rng.uniform(0.1, 0.9, tr.nz)
    g = np.asarray(tr._g_fun(z, tr.constants_vector())).ravel()
    return z, g * tr.g_scale


def _decode(tr, lay, z):
    x = z[lay.x_slice].reshape(lay.n_points, lay.nx) * lay.x_ref
    u = z[lay.u_slice].reshape(lay.n_nodes, lay.nu) * lay.u_ref
    t0 = z[lay.t0_index] * lay.t0_ref if lay.t0_index is not None else float(lay.phase.t0)
    tf = z[lay.tf_index] * lay.tf_ref if lay.tf_index is not None else float(lay.phase.tf)
    return x, u, t0, tf


def test_row_kinds_follow_the_layout_in_order(tr):
    kinds = tr.row_kinds
    assert kinds.size == tr.n_constraints == tr.lbg.size == tr.ubg.size == tr.g_scale.size
    expected = []
    for lay in tr.layouts:
        n_seg = lay.mesh.n_segments
        assert set(kinds[lay.defect_rows]) == {"defect"}
        assert lay.defect_rows.stop - lay.defect_rows.start == lay.nx * lay.n_nodes
        assert set(kinds[lay.quad_rows]) == {"quadrature"}
        assert lay.quad_rows.stop - lay.quad_rows.start == lay.nx * n_seg
        assert set(kinds[lay.path_rows]) == {"path"}
        assert lay.path_rows.stop - lay.path_rows.start == 3 * lay.n_nodes
        expected += ["defect"] * lay.nx * lay.n_nodes + ["quadrature"] * lay.nx * n_seg
        expected += ["path"] * 3 * lay.n_nodes
        if lay.segment_end_rows is not None:
            # the control-dependent speed row at both ends of each segment, the state-only
            # band and ceiling rows once per boundary point, the control bound at both ends
            n_end = 2 * n_seg + 2 * (n_seg + 1) + 2 * n_seg
            assert lay.segment_end_rows.stop - lay.segment_end_rows.start == n_end
            expected += ["segment end"] * n_end
        ph = lay.phase
        t0_hi = ph.t0.upper if isinstance(ph.t0, ocp.Free) else ph.t0
        if ph.tf.lower <= t0_hi:  # b's free times could order t0 after tf; a's cannot
            expected += ["duration"]
        assert set(kinds[lay.event_rows]) <= {"event"}
        expected += ["event"] * (lay.event_rows.stop - lay.event_rows.start)
    assert tr.layouts[1].event_rows.stop - tr.layouts[1].event_rows.start == 2
    assert tr.link_rows.stop - tr.link_rows.start == 4  # x, y, v and time
    expected += ["linkage"] * 4
    assert tr.lift_rows.start == tr.lift_rows.stop == tr.n_constraints
    assert list(kinds) == expected


def test_path_rows_have_the_constraints_bounds_and_scales(tr, at_random):
    z, g_phys = at_random
    for lay in tr.layouts:
        x, u, _, _ = _decode(tr, lay, z)
        xn, th = x[lay.node_points], u[:, 0]
        speed = xn[:, 2] * np.cos(th)
        band = xn[:, 1] + xn[:, 0]
        ceil = xn[:, 1]
        want = np.column_stack([speed, band, ceil]).ravel()  # node-major: rows per node
        rows = lay.path_rows
        np.testing.assert_allclose(g_phys[rows], want, rtol=1e-12, atol=1e-12)
        # bounds in scaled units: scale = |largest finite bound|, or the given scale
        scale = np.tile([max(map(abs, SPEED)), max(map(abs, BAND)), CEIL_SCALE], lay.n_nodes)
        np.testing.assert_array_equal(tr.g_scale[rows], scale)
        lo = np.tile([SPEED[0], BAND[0], -np.inf], lay.n_nodes)
        hi = np.tile([SPEED[1], BAND[1], CEIL], lay.n_nodes)
        np.testing.assert_allclose(tr.lbg[rows] * scale, lo, rtol=1e-15)
        np.testing.assert_allclose(tr.ubg[rows] * scale, hi, rtol=1e-15)


def test_event_link_and_duration_rows_in_physical_units(tr, at_random):
    z, g_phys = at_random
    (xa, _, t0a, tfa), (xb, _, t0b, tfb) = (_decode(tr, lay, z) for lay in tr.layouts)
    ev = tr.layouts[1].event_rows
    np.testing.assert_allclose(g_phys[ev], [xb[-1, 1] - 5.0, tfb - t0b], rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(tr.lbg[ev], [0.0, 0.0])
    np.testing.assert_array_equal(tr.ubg[ev], [0.0, np.inf])
    link = tr.link_rows
    np.testing.assert_allclose(g_phys[link], [*(xa[-1] - xb[0]), tfa - t0b], rtol=1e-12, atol=1e-12)
    assert np.all(tr.lbg[link] == 0) and np.all(tr.ubg[link] == 0)
    dur = np.flatnonzero(tr.row_kinds == "duration")
    np.testing.assert_allclose(g_phys[dur], [tfb - t0b], rtol=1e-12)
    assert np.all(tr.lbg[dur] == 0) and np.all(np.isinf(tr.ubg[dur]))


def test_lifted_copies_come_last_tied_to_their_masters():
    tr = ocp.Transcription(_problem(), "ipopt", lift=True, derivatives="casadi")
    kinds = tr.row_kinds
    # per phase: its free times and the parameter, one copy per node
    n_lift = sum(lay.n_lift * lay.n_nodes for lay in tr.layouts)
    assert n_lift == (2 + 3) * 12
    assert tr.lift_rows == slice(tr.n_constraints - n_lift, tr.n_constraints)
    assert set(kinds[tr.lift_rows]) == {"lift"} and "lift" not in set(kinds[: tr.lift_rows.start])
    z = tr.initial_vector()
    z[tr.layouts[1].lift_slice.start] += 0.25  # move one copy (b's first node's t0) off
    g = np.asarray(tr._g_fun(z, tr.constants_vector())).ravel()
    off = np.flatnonzero(np.abs(g[tr.lift_rows]) > 0)
    assert off.tolist() == [n_lift - 3 * 12]  # b's rows start after a's (tf, k) copies
    np.testing.assert_allclose(g[tr.lift_rows][off] * tr.g_scale[tr.lift_rows][off], 0.25 * 5.0)
