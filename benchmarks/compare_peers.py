"""gpmform against rockit and SciPy SLSQP on the seed scenario's leader problem, in one run.

    pip install -e ".[bench]"            # rockit-meco, the optional peer
    python benchmarks/compare_peers.py [--runs 3] [--peer-runs 1] [--rockit-dc 100 200 400]
        [--rockit-ms 200 400] [--slsqp SEGMENTS ORDER] [--budget S]

Every method solves the same problem: the transformed (leader-only) seed problem as
gpmform builds it — the same CasADi dynamics, wind, obstacle/terrain/bank/rotor
constraints, bounds, start and goal, fixed 350 s, cost J = sum over vehicles of
integral |U|^2 dt. The rockit formulations are generated from the gpmform Problem object
(its dynamics, path constraints, bounds and Lagrange term, evaluated on rockit's MX
symbols), started from the same obstacle-aware guess, and solved by the same IPOPT
(MUMPS) with the planner's options.

Accuracy is judged the same way for every method, by gpmform's dense-grid verification
(:func:`gpmform.verify.verify_samples`, 20 samples per second and vehicle) with state
rates by central differences of a 100 Hz sample (the same for every method, so no method
gets its own polynomial derivative): "equal accuracy" means every check passes and the
objective is within 0.1 % of gpmform's.

Each time is the median of ``--runs`` (gpmform transformed) or ``--peer-runs`` (each
rockit configuration) runs in this process; gpmform joint, gpmform SQP and SLSQP run once,
the last two under a wall-clock budget. Prints a Markdown table.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import casadi as ca  # noqa: E402
import numpy as np  # noqa: E402

import gpmform  # noqa: E402
from gpmform import ocp  # noqa: E402
from gpmform.formation import build_model, build_transformed, guess_function  # noqa: E402
from gpmform.ocp.problem import Vars  # noqa: E402
from gpmform.ocp.transcription import _column, _n_rows, _ref_of_bounds  # noqa: E402
from gpmform.options import stage_options  # noqa: E402
from gpmform.planning import (  # noqa: E402
    formation_samples,
    initial_guess,
    planning_mesh,
)
from gpmform.scenario import load_scenario  # noqa: E402
from gpmform.verify import verify_samples  # noqa: E402


# ----------------------------------------------------------------------------- checking
def dense_check(model, t_fun, T: float) -> tuple[bool, float, float, list[str]]:
    """(verified, max dynamics residual, J on the dense grid, failed checks) of a leader
    trajectory ``t_fun(t) -> (x (m, 12), u (m, 4))``."""
    ts = np.linspace(0.0, T, int(math.ceil(20 * T)) + 1)
    xs, us = t_fun(ts)
    # one-sided differences over 1e-5 s, inside the interval that starts at the sample (a
    # central difference straddling a control-interval boundary would average the jump
    # of dx/dt there, legitimate for both kinds of method)
    h = 1e-5
    xh, _ = t_fun(np.minimum(ts + h, T))
    xb, _ = t_fun(ts - h)
    rs = (xh - xs) / h
    rs[-1] = (xs[-1] - xb[-1]) / h
    states, controls, rates = formation_samples(model, ts, xs, us, rs)
    checks, details = verify_samples(model, ts, states, controls, rates)
    j_dense = float(np.sum(np.trapezoid(np.sum(controls**2, axis=2), ts, axis=1)))
    failed = [c.name for c in checks if not c.passed]
    return not failed, float(details["max_dynamics_residual"]), j_dense, failed


# ----------------------------------------------------------------------------- gpmform
def run_gpmform(scn, formulation: str, solver: str, budget_s: float | None = None) -> dict:
    if budget_s is not None:
        scn = scn.with_solver(options={"max_wall_time_s": budget_s})
    t0 = time.perf_counter()
    p = gpmform.plan(scn, formulation=formulation, solver=solver)
    wall = time.perf_counter() - t0
    s = p.summary
    ps = p.solution.phase()
    if formulation == "transformed":
        ok, res, jd, failed = dense_check(p.model, ps.interpolate, scn.mission.duration_s)
    else:  # the joint plan's own verification (all vehicles' own trajectories)
        ok, res, jd = (
            s["status"] == "verified",
            s["max_dynamics_residual"],
            s["objective_dense_grid"],
        )
        failed = [c.name for c in p.checks if not c.passed]
    return {
        "status": s["status"],
        "nlp": f"{s['nlp_variables']} x {s['nlp_constraints']}",
        "iterations": s["iterations"],
        "build_s": s["build_time_s"],
        "solve_s": s["solve_time_s"],
        "wall_s": wall,
        "objective": s["objective"],
        "j_dense": jd,
        "residual": res,
        "verified": ok,
        "failed": failed,
        "note": f"{s['nodes']} nodes, {s['mesh_iterations']} meshes",
    }


# ----------------------------------------------------------------------------- rockit
def run_rockit(scn, method: str, n: int) -> dict:
    import rockit

    model = build_model(scn)
    T = scn.mission.duration_s
    prob = build_transformed(model, ocp.Mesh.uniform(1, 2))
    ph = prob.phases[0]
    tg, xg, ug = initial_guess(model)
    guess = guess_function(tg, xg, ug)
    t_build = time.perf_counter()
    o = rockit.Ocp(t0=0.0, T=T)
    nx, nu = len(ph.states), len(ph.controls)
    xs, us = o.state(nx), o.control(nu)
    xref = np.array([v.ref for v in ph.states])
    uref = np.array([v.ref for v in ph.controls])
    x, u = xs * ca.DM(xref), us * ca.DM(uref)
    xv, uv = Vars(x, ph.state_names), Vars(u, ph.control_names)
    pv = Vars(ca.MX(0, 1), [])
    f = _column(ph.dynamics(o.t, xv, uv, pv), nx, "dynamics")
    o.set_der(xs, f / ca.DM(xref))
    for j, v in enumerate(ph.states):
        if math.isfinite(v.lower):
            o.subject_to(xs[j] >= v.lower / xref[j])
        if math.isfinite(v.upper):
            o.subject_to(xs[j] <= v.upper / xref[j])
        for at, pair in ((o.at_t0, v.initial), (o.at_tf, v.final)):
            if pair is not None:
                o.subject_to(at(xs[j]) == pair[0] / xref[j])
    for j, v in enumerate(ph.controls):
        o.subject_to(us[j] >= v.lower / uref[j])
        o.subject_to(us[j] <= v.upper / uref[j])
    for con in ph.path:
        raw = con.fun(o.t, xv, uv, pv)
        e = _column(raw, _n_rows(raw), con.name)
        lo = np.broadcast_to(con.lower, (e.shape[0],))
        hi = np.broadcast_to(con.upper, (e.shape[0],))
        sc = _ref_of_bounds(lo, hi, con.scale)  # the transcription's own row scaling
        # not at t0: the seed's start (60 deg roll) breaks the bank limit there, and the
        # LG nodes of gpmform are interior points too
        for r in range(e.shape[0]):
            if math.isfinite(lo[r]):
                o.subject_to(e[r] / sc[r] >= lo[r] / sc[r], include_first=False)
            if math.isfinite(hi[r]):
                o.subject_to(e[r] / sc[r] <= hi[r] / sc[r], include_first=False)
    lag = ph.lagrange(o.t, xv, uv, pv)
    j_scale = 1e-4
    j_expr = o.integral(lag)
    o.add_objective(j_scale * j_expr)
    # rockit gets gpmform's graded planning grid (short intervals where the 60 deg start
    # roll relaxes and at the hover arrival, boundaries at the wind's corners), each
    # planning segment split evenly so that there are about n intervals; on a uniform
    # grid no configuration tried was feasible (piecewise-constant controls over seconds
    # cannot level the start roll before the vehicle drops through the ground)
    fr = np.asarray(planning_mesh(scn).fractions)
    pieces = [
        np.linspace(a, b, max(1, round((b - a) * n)) + 1)[:-1]
        for a, b in zip(fr[:-1], fr[1:], strict=True)
    ]
    grid = [*np.concatenate(pieces).tolist(), 1.0]
    n = len(grid) - 1
    fgrid = rockit.sampling_method.FunctionGrid(lambda _n: grid)
    if method == "DirectCollocation":
        o.method(rockit.DirectCollocation(N=n, degree=3, scheme="legendre", grid=fgrid))
        label = f"rockit DirectCollocation N={n}, degree 3 (Legendre)"
    else:
        o.method(rockit.MultipleShooting(N=n, M=4, intg="rk", grid=fgrid))
        label = f"rockit MultipleShooting N={n}, RK4 x 4 steps"
    tgrid = np.linspace(0.0, T, 20 * n + 1)
    gx, gu = (np.asarray(a) for a in guess(tgrid))

    def curve(values):  # the guess as an expression of rockit's time symbol
        fn = ca.interpolant("guess", "linear", [tgrid], values)
        return fn(o.t)

    o.set_initial(xs, ca.vertcat(*[curve(gx[:, j] / xref[j]) for j in range(nx)]))
    o.set_initial(us, ca.vertcat(*[curve(gu[:, j] / uref[j]) for j in range(nu)]))
    ipopt = {**stage_options("first"), "print_level": 0, "sb": "yes", "max_iter": 3000}
    o.solver("ipopt", {"ipopt": ipopt, "print_time": False, "expand": True, "error_on_fail": False})
    t0 = time.perf_counter()
    try:
        sol = o.solve()
    except RuntimeError:  # rockit raises when IPOPT does not succeed; keep its last iterate
        sol = o.non_converged_solution
    wall = time.perf_counter() - t_build
    stats = sol.stats
    # rockit transcribes inside solve(): IPOPT's own wall time is the solve, the rest build
    solve_s = float(stats.get("t_wall_total", time.perf_counter() - t0))
    build_s = wall - solve_s
    status = str(stats.get("return_status", "?"))
    its = int(stats.get("iter_count", -1))
    ts, xs_v = sol.sample(xs, grid="integrator", refine=200)
    _, us_v = sol.sample(us, grid="integrator", refine=200)
    xs_v = np.asarray(xs_v) * xref
    us_v = np.asarray(us_v) * uref
    ts = np.asarray(ts)
    keep = np.concatenate(([True], np.diff(ts) > 1e-12))
    ts, xs_v, us_v = ts[keep], xs_v[keep], us_v[keep]

    def traj(t):
        x_i = np.stack([np.interp(t, ts, xs_v[:, j]) for j in range(nx)], axis=1)
        u_i = np.stack([np.interp(t, ts, us_v[:, j]) for j in range(nu)], axis=1)
        return x_i, u_i

    ok, res, jd, failed = dense_check(model, traj, T)
    n_var = int(o._method.opti.nx) if hasattr(o._method, "opti") else -1
    n_con = int(o._method.opti.ng) if hasattr(o._method, "opti") else -1
    return {
        "label": label,
        "status": status,
        "nlp": f"{n_var} x {n_con}",
        "iterations": its,
        "build_s": build_s,
        "solve_s": solve_s,
        "wall_s": wall,
        "objective": float(sol.value(j_expr)),
        "j_dense": jd,
        "residual": res,
        "verified": ok,
        "failed": failed,
        "note": "",
    }


# ----------------------------------------------------------------------------- SLSQP
def run_slsqp(scn, segments: int, order: int, budget_s: float) -> dict:
    from scipy.optimize import minimize

    model = build_model(scn)
    T = scn.mission.duration_s
    mesh = ocp.Mesh.with_breaks(0.0, T, scn.wind.breakpoints(), order, segments)
    prob = build_transformed(model, mesh)
    tg, xg, ug = initial_guess(model)
    prob.phases[0].set_guess(function=guess_function(tg, xg, ug))
    t_build = time.perf_counter()
    tr = ocp.Transcription(prob, "ipopt", derivatives="casadi", expand=True)
    c = tr.constants_vector()
    z0 = tr.initial_vector()
    j0 = float(tr._obj_fun(z0, c))
    f = ca.Function("f", [tr._z], [tr._obj_fun(tr._z, c) / j0]).expand()
    g = ca.Function("g", [tr._z], [tr._g_fun(tr._z, c)]).expand()
    lbg, ubg = tr.lbg, tr.ubg
    eq = np.flatnonzero(lbg == ubg)
    lo = np.flatnonzero((lbg != ubg) & np.isfinite(lbg))
    hi = np.flatnonzero((lbg != ubg) & np.isfinite(ubg))

    def gv(z):
        return np.asarray(g(z)).ravel()

    cons = [
        {"type": "eq", "fun": lambda z: gv(z)[eq] - lbg[eq]},
        {
            "type": "ineq",
            "fun": lambda z: np.concatenate((gv(z)[lo] - lbg[lo], ubg[hi] - gv(z)[hi])),
        },
    ]
    bounds = list(
        zip(
            np.where(np.isfinite(tr.lbz), tr.lbz, None),
            np.where(np.isfinite(tr.ubz), tr.ubz, None),
            strict=True,
        )
    )
    build_s = time.perf_counter() - t_build
    state = {"it": 0, "start": time.perf_counter()}

    def cb(zk):
        state["it"] += 1
        if time.perf_counter() - state["start"] > budget_s:
            raise StopIteration

    t0 = time.perf_counter()
    res = minimize(
        lambda z: float(f(z)),
        z0,
        method="SLSQP",
        bounds=bounds,
        constraints=cons,
        callback=cb,
        options={"maxiter": 500, "ftol": 1e-9},
    )
    solve_s = time.perf_counter() - t0
    z = res.x
    gz = gv(z)
    viol = float(np.max(np.maximum(lbg - gz, 0) + np.maximum(gz - ubg, 0)))
    return {
        "label": f"SciPy SLSQP, finite differences, gpmform transcription ({mesh.n_nodes} nodes)",
        "status": ("converged" if res.success else f"stopped: {res.message}")
        + f", max violation {viol:.1e}",
        "nlp": f"{tr.nz} x {tr.n_constraints}",
        "iterations": int(res.get("nit", state["it"])),
        "build_s": build_s,
        "solve_s": solve_s,
        "wall_s": build_s + solve_s,
        "objective": float(res.fun) * j0,
        "j_dense": float("nan"),
        "residual": float("nan"),
        "verified": False,
        "failed": ["not converged (not checked)"],
        "note": f"budget {budget_s:g} s",
    }


# ----------------------------------------------------------------------------- driver
def median_of(fn, runs: int) -> dict:
    rows = [fn() for _ in range(runs)]
    out = dict(rows[-1])
    for k in ("build_s", "solve_s", "wall_s"):
        out[k] = statistics.median(r[k] for r in rows)
    out["runs"] = runs
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3, help="runs of gpmform transformed")
    ap.add_argument("--peer-runs", type=int, default=1, help="runs of each rockit configuration")
    ap.add_argument("--rockit-dc", type=int, nargs="*", default=[100, 200, 400])
    ap.add_argument("--rockit-ms", type=int, nargs="*", default=[200, 400])
    ap.add_argument("--slsqp", type=int, nargs=2, default=[5, 3], metavar=("SEGMENTS", "ORDER"))
    ap.add_argument("--budget", type=float, default=120.0, help="wall budget of SLSQP / SQP, s")
    ap.add_argument("--no-joint", action="store_true")
    ap.add_argument("--no-sqp", action="store_true")
    ap.add_argument("--no-slsqp", action="store_true")
    args = ap.parse_args(argv)
    scn = load_scenario("seed-world")
    rows: list[dict] = []

    def add(label, row):
        row.setdefault("label", label)
        rows.append(row)
        print(
            f"... {row['label']}: {row['status']}, solve {row['solve_s']:.2f} s, "
            f"J {row['objective']:.1f}, verified {row['verified']} {row['failed']}",
            flush=True,
        )

    add(
        "gpmform transformed, IPOPT",
        median_of(lambda: run_gpmform(scn, "transformed", "ipopt"), args.runs),
    )
    if not args.no_joint:
        add("gpmform joint, IPOPT", median_of(lambda: run_gpmform(scn, "joint", "ipopt"), 1))
    if not args.no_sqp:
        add(
            "gpmform transformed, SQP",
            median_of(lambda: run_gpmform(scn, "transformed", "sqp", args.budget), 1),
        )
    try:
        import rockit  # noqa: F401
    except ImportError:
        print("rockit not installed (pip install -e '.[bench]'): its rows are skipped")
    else:
        for n in args.rockit_dc:
            add("", median_of(lambda n=n: run_rockit(scn, "DirectCollocation", n), args.peer_runs))
        for n in args.rockit_ms:
            add("", median_of(lambda n=n: run_rockit(scn, "MultipleShooting", n), args.peer_runs))
    if not args.no_slsqp:
        add("", run_slsqp(scn, args.slsqp[0], args.slsqp[1], args.budget))

    ref = rows[0]
    j_ref = ref["objective"]
    print()
    print(
        f"Machine: {platform.machine()}, {os.cpu_count()} cores, "
        f"Python {platform.python_version()}, CasADi {ca.__version__}; "
        f"OMP_NUM_THREADS={os.environ['OMP_NUM_THREADS']}"
    )
    print()
    print(
        "| method | status | NLP vars x cons | iterations | build s | solve s | objective J | "
        "J gap vs gpmform | max dyn. residual | verified | equal accuracy | "
        "solve time / gpmform |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        gap = (r["objective"] - j_ref) / j_ref
        equal = r["verified"] and abs(gap) <= 1e-3
        verified = "yes" if r["verified"] else "no: " + ", ".join(r["failed"])
        print(
            f"| {r['label']} | {r['status']} | {r['nlp']} | {r['iterations']} | "
            f"{r['build_s']:.2f} | {r['solve_s']:.2f} | {r['objective']:.1f} | "
            f"{100 * gap:+.3f} % | {r['residual']:.2e} | {verified} | "
            f"{'yes' if equal else 'no'} | {r['solve_s'] / ref['solve_s']:.2f} |"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
