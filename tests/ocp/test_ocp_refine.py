"""hp mesh refinement: the documented ph rule and the loop meeting its tolerance."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gpmform import ocp
from gpmform.examples import bryson_denham
from gpmform.ocp.refine import refine_mesh


def test_segments_below_tolerance_are_kept():
    m = ocp.Mesh.uniform(3, 5)
    new = refine_mesh(m, np.array([1e-9, 1e-7, 0.0]), ocp.RefineOptions(tol=1e-6))
    assert new == m


def test_order_raised_by_the_ph_rule():
    m = ocp.Mesh.uniform(2, 4)
    opts = ocp.RefineOptions(tol=1e-6, min_order=4, max_order=14)
    new = refine_mesh(m, np.array([1e-9, 1e-3]), opts)
    p = math.ceil(math.log(1e-3 / 1e-6) / math.log(4))  # = 5
    assert new.fractions == m.fractions
    assert new.orders == (4, 4 + p)


def test_segment_split_when_order_would_exceed_max():
    m = ocp.Mesh((0.0, 0.4, 1.0), (10, 6))
    opts = ocp.RefineOptions(tol=1e-6, min_order=4, max_order=14)
    new = refine_mesh(m, np.array([1e-1, 0.0]), opts)
    p = math.ceil(math.log(1e-1 / 1e-6) / math.log(10))  # = 5: K + P = 15 > 14
    n_split = max(2, math.ceil((10 + p) / 4))  # = 4
    np.testing.assert_allclose(new.fractions, [0.0, 0.1, 0.2, 0.3, 0.4, 1.0], atol=1e-15)
    assert new.orders == (4,) * n_split + (6,)


def test_flagged_segment_is_split_even_where_its_order_could_rise():
    m = ocp.Mesh.uniform(2, 4)
    opts = ocp.RefineOptions(tol=1e-6, min_order=4, max_order=14)
    errors = np.array([1e-9, 1e-3])  # p refinement would give order 9 (see above)
    new = refine_mesh(m, errors, opts, split=np.array([True, True]))
    p = math.ceil(math.log(1e-3 / 1e-6) / math.log(4))
    n_split = max(2, math.ceil((4 + p) / 4))  # = 3
    np.testing.assert_allclose(new.fractions, [0.0, 0.5, 4 / 6, 5 / 6, 1.0], atol=1e-15)
    assert new.orders == (4,) + (4,) * n_split  # the passing segment is left alone


def test_constraint_kink_is_refined_by_splitting():
    """Bryson-Denham's state-constraint arc: its estimate is the bound broken between
    nodes, so those segments are split (raising their order, the old rule, took 11 meshes
    and 60 nodes at tol 1e-7 on 2026-12-13; now 2 meshes, 36 nodes; 3 are allowed).
    Reference: J* = 4 (closed form), met to 4e-6 at this tolerance."""
    sol = ocp.solve(bryson_denham(), refine=ocp.RefineOptions(tol=1e-7, max_iterations=10))
    assert sol.stats["mesh_converged"] is True
    assert len(sol.stats["refinement"]) <= 3
    assert abs(sol.objective - 4.0) < 1e-5


def test_restart_options_apply_to_refined_meshes_only():
    user = {"max_iter": 500}
    opts = ocp.RefineOptions(tol=1e-12, max_iterations=2, restart_options={"max_iter": 1})
    sol = ocp.solve(bryson_denham(), "ipopt", user, refine=opts)
    hist = sol.stats["refinement"]
    assert hist[0]["iterations"] > 1 and hist[0]["status"] == "Solve_Succeeded"
    assert hist[1]["iterations"] == 1  # the restart option won over the user's max_iter
    assert len(hist) == 2  # a failed (iteration-limited) solve is not refined further
    # {} leaves the user's options alone: the refined meshes solve to the end
    keep = ocp.RefineOptions(tol=1e-12, max_iterations=1, restart_options={})
    hist = ocp.solve(bryson_denham(), "ipopt", user, refine=keep).stats["refinement"]
    assert [h["status"] for h in hist] == ["Solve_Succeeded"] * 2
    assert hist[1]["iterations"] > 1
    hash(keep)  # a frozen settings object stays hashable with its dict field


def test_refine_options_validation():
    with pytest.raises(ValueError, match="tol"):
        ocp.RefineOptions(tol=0.0)
    with pytest.raises(ValueError, match="min_order"):
        ocp.RefineOptions(min_order=6, max_order=5)


@pytest.mark.parametrize("solver", ["ipopt", "sqp"])
def test_hp_loop_meets_its_tolerance_on_bryson_denham(solver):
    tol = 1e-5
    seen = []
    sol = ocp.solve(
        bryson_denham(),
        solver,
        refine=ocp.RefineOptions(tol=tol, max_iterations=10),
        callback=lambda it, s, errs: seen.append(it),
    )
    st = sol.stats
    assert st["mesh_converged"] is True
    assert st["max_error"] <= tol
    assert max(float(np.max(e)) for e in ocp.estimate_errors(sol).values()) <= tol
    hist = st["refinement"]
    assert len(hist) >= 2 and seen == list(range(len(hist)))
    assert hist[0]["max_error"] > tol
    assert all(h["nodes"] <= g["nodes"] for h, g in zip(hist[:-1], hist[1:], strict=True))
    assert abs(sol.objective - 4.0) < 1e-3  # J* = 4 / (9 l), l = 1/9


def test_max_nodes_stops_refinement():
    sol = ocp.solve(bryson_denham(), refine=ocp.RefineOptions(tol=1e-12, max_nodes=30))
    assert sol.stats["mesh_converged"] is False
    assert sol.stats["nodes"] <= 30
    assert sol.stats["refinement_stop"] == "limit"
    assert sol.stats["refinement_limit"] == "max_nodes"


def test_refinement_stops_when_the_acceptance_test_passes():
    """``until``: an acceptance test (the planner's dense-grid verification) ends refining."""
    opts = ocp.RefineOptions(tol=1e-14, max_iterations=3)  # never met by the estimate
    seen: list[int] = []

    def accept_second(sol):
        seen.append(sol.stats["nodes"])
        return len(seen) == 2

    sol = ocp.solve(bryson_denham(), "ipopt", refine=opts, until=accept_second)
    assert sol.stats["accepted"] is True and sol.stats["mesh_converged"] is False
    assert len(sol.stats["refinement"]) == 2 and seen[1] > seen[0]
    full = ocp.solve(bryson_denham(), "ipopt", refine=opts, until=lambda s: False)
    assert full.stats["accepted"] is False
    assert len(full.stats["refinement"]) == 4


def test_a_rejected_mesh_within_the_tolerance_is_refined_on():
    """A mesh whose estimate meets ``tol`` but that ``until`` rejects (the planner's case:
    a dense-grid residual just over its limit) is refined against a tenth of ``tol``; the
    reference is the same problem without ``until``, which stops on that mesh."""
    opts = ocp.RefineOptions(tol=1e-3, max_iterations=3)
    plain = ocp.solve(bryson_denham(), "ipopt", refine=opts)
    assert plain.stats["refinement_stop"] == "tolerance"
    n_plain = len(plain.stats["refinement"])
    seen: list[int] = []

    def reject_within(sol):  # reject every mesh the plain solve solved, the last included
        seen.append(sol.stats["nodes"])
        return len(seen) > n_plain

    sol = ocp.solve(bryson_denham(), "ipopt", refine=opts, until=reject_within)
    assert len(sol.stats["refinement"]) == n_plain + 1
    assert sol.stats["refinement_stop"] == "accepted"
    assert sol.stats["refinement"][-1]["nodes"] > plain.stats["refinement"][-1]["nodes"]
    never = ocp.solve(bryson_denham(), "ipopt", refine=opts, until=lambda s: False)
    assert never.stats["refinement_stop"] == "limit"
    assert never.stats["refinement_limit"] == "max_iterations"
    nodes = [h["nodes"] for h in never.stats["refinement"]]
    assert len(nodes) == opts.max_iterations + 1
    assert all(b > a for a, b in zip(nodes, nodes[1:], strict=False)), nodes  # no mesh twice


def test_a_failed_solve_stops_refinement_as_a_failure():
    """A solve that fails (IPOPT stopped after 2 iterations) ends refinement as a solver
    failure, with or without an acceptance test, however small its error estimate."""
    opts = ocp.RefineOptions(tol=1e3, max_iterations=3)
    for until in (None, lambda s: True):
        sol = ocp.solve(bryson_denham(), "ipopt", {"max_iter": 2}, refine=opts, until=until)
        assert not sol.success
        assert sol.stats["refinement_stop"] == "solver failure"
        assert len(sol.stats["refinement"]) == 1


class _Clock:
    """``time`` for :mod:`gpmform.ocp.refine` whose ``perf_counter`` stands still at
    ``now`` once a test's callback sets it: the deadline passes (or nearly) between two
    meshes, whatever the machine's speed."""

    def __init__(self):
        import time

        self._time = time
        self.now: float | None = None

    def perf_counter(self) -> float:
        return self._time.perf_counter() if self.now is None else self.now


def test_no_mesh_starts_after_the_deadline(monkeypatch):
    """The deadline passes after the first mesh: refinement stops there with that mesh's
    solution ("deadline"); the reference is the same solve without a deadline, which
    refines on."""
    import time

    from gpmform.ocp import refine as refine_module

    opts = ocp.RefineOptions(tol=1e-12, max_iterations=2)
    free = ocp.solve(bryson_denham(), "ipopt", refine=opts)
    assert len(free.stats["refinement"]) == 3 and free.stats["deadline_reached"] is False
    clock = _Clock()
    monkeypatch.setattr(refine_module, "time", clock)
    deadline = time.perf_counter() + 60

    def jump(it, sol, errors):
        clock.now = deadline + 1.0  # the deadline is past from here on

    with pytest.warns(ocp.MeshToleranceWarning):
        sol = ocp.solve(bryson_denham(), "ipopt", refine=opts, callback=jump, deadline=deadline)
    assert sol.success and sol.stats["refinement_stop"] == "deadline"
    assert sol.stats["deadline_reached"] is True and sol.stats["refinement_limit"] is None
    assert len(sol.stats["refinement"]) == 1
    assert sol.stats["nodes"] == free.stats["refinement"][0]["nodes"]


def test_a_refined_mesh_cut_by_the_deadline_returns_the_previous_mesh(monkeypatch):
    """The second mesh starts with (almost) no time left: IPOPT's max_wall_time is the time
    left, its solve stops at once, and the first mesh's solution is returned, on its
    mesh; the cut solve is in the history."""
    import time

    from gpmform.ocp import refine as refine_module

    clock = _Clock()
    monkeypatch.setattr(refine_module, "time", clock)
    deadline = time.perf_counter() + 60

    def almost(it, sol, errors):  # 1e-9 s left when the next mesh starts
        clock.now = deadline - 1e-9

    prob = bryson_denham()
    opts = ocp.RefineOptions(tol=1e-12, max_iterations=2)
    with pytest.warns(ocp.MeshToleranceWarning):
        sol = ocp.solve(prob, "ipopt", refine=opts, callback=almost, deadline=deadline)
    hist = sol.stats["refinement"]
    assert [h["status"] for h in hist] == ["Solve_Succeeded", "Maximum_WallTime_Exceeded"]
    assert sol.success and sol.stats["refinement_stop"] == "deadline"
    assert sol.stats["nodes"] == hist[0]["nodes"] < hist[1]["nodes"]
    assert prob.phases[0].mesh.n_nodes == hist[0]["nodes"]  # the mesh of the returned solution


def test_a_first_mesh_past_the_deadline_is_its_labelled_last_iterate():
    """A deadline already past: the first mesh is still solved, stopped at once, so that
    there is a point to return; it is a failure, stopped by the deadline."""
    import time

    sol = ocp.solve(
        bryson_denham(), "ipopt", refine=ocp.RefineOptions(), deadline=time.perf_counter() - 1
    )
    assert not sol.success and sol.status == "Maximum_WallTime_Exceeded"
    assert sol.stats["refinement_stop"] == "deadline" and sol.stats["deadline_reached"] is True
    assert len(sol.stats["refinement"]) == 1


def test_a_deadline_caps_each_solvers_own_wall_clock_option():
    """The time left caps IPOPT's max_wall_time and the SQPs' max_wall_time_s; a shorter
    limit of the caller's own stays (and is then the binding one)."""
    from gpmform.ocp.solvers import capped_wall_time

    assert capped_wall_time("ipopt", {}, 5.0) == ({"max_wall_time": 5.0}, True)
    assert capped_wall_time("ipopt", {"max_wall_time": 2.0}, 5.0) == ({"max_wall_time": 2.0}, False)
    assert capped_wall_time("ipopt", {"max_wall_time": 9.0}, 5.0) == ({"max_wall_time": 5.0}, True)
    # gpmform's SQP: its default budget (120 s) under a longer deadline, none with None
    assert capped_wall_time("sqp", {}, 1e4) == ({}, False)
    assert capped_wall_time("sqp", {"max_wall_time_s": None}, 7.0)[0]["max_wall_time_s"] == 7.0
    opts, capped = capped_wall_time("sqp", {"engine": "sqpmethod"}, 7.0)
    assert capped and opts["max_wall_time_s"] == 7.0
    assert capped_wall_time("ipopt", {}, -3.0)[0]["max_wall_time"] > 0  # IPOPT needs > 0
