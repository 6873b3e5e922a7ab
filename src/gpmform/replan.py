"""Warm re-planning: the rest of a mission re-solved on the NLP built once.

A :class:`Replanner` takes a verified transformed :class:`~gpmform.planning.Plan`, builds
the re-plan family of its problem on the plan's final mesh once
(:func:`gpmform.formation.build_transformed` with ``replan=True``: mission clock
``t = t_shift + time_scale * tau``, wind ``ForecastWind(wind, t_shift, wind_bias)``, start
state a constant), and then answers :meth:`Replanner.replan` by changing those constants
only: no expression building, no derivative generation. Each re-plan starts from the
previous trajectory, moved onto the new clock, with the previous re-plan's multipliers,
and is verified on the dense grid like any plan (against the derived scenario: start at
the re-plan state, duration ``T - t_now``, the corrected wind). The solve is a fast pass
(IPOPT ``tol`` :data:`FAST_TOL`, constraint violation 1e-8); only a fast plan that fails
its verification is polished with the planner's tolerance (``summary["replan"]`` says).
"""

from __future__ import annotations

import time
from dataclasses import replace
from typing import Any

import numpy as np

from gpmform import ocp
from gpmform.formation import build_model, build_transformed
from gpmform.options import stage_options, warm_options
from gpmform.planfolder import Plan
from gpmform.planning import PlanningError, Progress, make_plan
from gpmform.scenario import Scenario
from gpmform.wind import ForecastWind

__all__ = ["Replanner", "FAST_TOL"]

#: The re-planner's solver: IPOPT, for its primal-dual warm start (``SolverSpec.warm``)
SOLVER = "ipopt"

#: IPOPT ``tol`` of a re-plan's fast pass (the planner's is 1e-7).
FAST_TOL = stage_options("replan-fast", SOLVER)["tol"]


class _Clocked:
    """A phase solution seen on the re-plan clock: ``tau -> src(t0_src + shift + s tau)``."""

    def __init__(self, src: Any, shift: float, scale: float, span: float):
        self._src, self._shift, self._scale = src, shift, scale
        self.t0, self.tf = 0.0, span

    def phase(self, name: str | None = None) -> _Clocked:
        return self

    def interpolate(self, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        t = np.clip(self._shift + self._scale * np.asarray(tau), self._src.t0, self._src.tf)
        return self._src.interpolate(t)


class Replanner:
    """Re-plans the rest of a transformed plan's mission, reusing one built NLP.

    Parameters
    ----------
    plan : Plan
        A plan of the transformed formulation.
    options : dict, optional
        Extra IPOPT options.

    Attributes
    ----------
    build_time_s : float
        Time to build the re-plan NLP (once).
    """

    def __init__(self, plan: Plan, *, options: dict[str, Any] | None = None):
        if plan.formulation != "transformed":
            raise PlanningError(
                f"replan: needs a transformed plan (got {plan.formulation!r}); plan with "
                "--formulation transformed"
            )
        if plan.model.scaling:
            raise PlanningError(
                f"replan: formation.scale_min = {plan.scenario.formation.scale_min:g} "
                "(a reconfiguring formation) cannot be re-planned; plan with "
                "formation.scale_min = 1 to re-plan"
            )
        if plan.model.has_ground_phases:
            raise PlanningError(
                "replan: mission.takeoff / mission.landing: a mission with take-off or "
                "landing phases cannot be re-planned; re-plan its formation flight without them"
            )
        self.scenario: Scenario = plan.scenario
        self.model = plan.model
        mesh = plan.solution.phase().mesh
        self.problem = build_transformed(self.model, mesh, replan=True)
        user = dict(options or {})
        # a fast pass with a looser optimality tolerance, and the planner's tolerance only
        # where the fast plan fails its verification (presets in gpmform.options)
        self._polish_options = {
            **stage_options("replan-polish", SOLVER, user),
            "warm_options": warm_options("replan-polish", user, SOLVER),
        }
        fast = {
            **stage_options("replan-fast", SOLVER, user),
            "warm_options": warm_options("replan-fast", user, SOLVER),
        }
        t0 = time.perf_counter()
        self.transcription = ocp.Transcription(self.problem, SOLVER, fast)
        self.build_time_s = time.perf_counter() - t0
        self._polish: ocp.Transcription | None = None  # built on first need
        self._last_nlp: ocp.Solution | None = None  # on the re-plan clock (warm multipliers)
        self._last_polish: ocp.Solution | None = None
        self._last_phase = plan.solution.phase()  # the current trajectory, physical clock
        self._last_start = 0.0  # mission time of its t = 0

    def replan(
        self,
        t_now: float,
        *,
        wind_bias: Any = (0.0, 0.0, 0.0),
        start_state: Any = None,
        progress: Progress | None = None,
    ) -> Plan:
        """The verified plan of the rest of the mission, from mission time ``t_now``.

        Parameters
        ----------
        t_now : float
            Mission time of the re-plan [s], ``0 <= t_now < T``; the new plan's clock
            starts there (its ``t = 0`` is mission time ``t_now``).
        wind_bias : sequence of 3 floats
            Forecast correction [m/s], world axes, added to the scenario's wind.
        start_state : sequence of 12 floats, optional
            The leader's state at ``t_now`` (SI units, radians); default: where the
            current plan is at ``t_now`` (the start moved along the old plan).
        """
        T = self.scenario.mission.duration_s
        if not 0.0 <= t_now < T:
            raise PlanningError(f"replan: t_now must be in [0, {T:g}) s (got {t_now:g})")
        bias = np.asarray(wind_bias, dtype=float).reshape(-1)
        if bias.size != 3 or not np.all(np.isfinite(bias)):
            raise PlanningError("replan: wind_bias needs 3 finite values (m/s, world axes)")
        local = t_now - self._last_start
        if start_state is None:
            x_now = self._last_phase.interpolate(np.array([local]))[0][0][0:12]
        else:
            x_now = np.asarray(start_state, dtype=float).reshape(-1)
            if x_now.size != 12 or not np.all(np.isfinite(x_now)):
                raise PlanningError("replan: start_state needs the 12 leader states (SI, rad)")
        scale = (T - t_now) / T
        constants = {"t_shift": t_now, "time_scale": scale, "wind_bias": bias, "x_start": x_now}
        guess = _Clocked(self._last_phase, local, scale, T)
        say = progress or (lambda msg: None)
        scn = _derived_scenario(self.scenario, t_now, x_now, bias)
        model = build_model(scn)
        warm = self._last_nlp is not None
        t0 = time.perf_counter()
        sol = self.transcription.solve(guess=guess, constants=constants, warm=self._last_nlp)
        fast_s = time.perf_counter() - t0
        fast_its = sol.stats["iterations"]
        result = self._result(model, scn, sol, scale, fast_s, say)
        polished = False
        if sol.success:
            self._last_nlp = sol
        if result.status != "verified":
            say("re-plan: fast pass not verified; polishing with the planner's tolerance")
            t1 = time.perf_counter()
            if self._polish is None:
                self._polish = ocp.Transcription(self.problem, SOLVER, self._polish_options)
            sol = self._polish.solve(
                guess=sol if sol.success else guess, constants=constants, warm=self._last_polish
            )
            polish_s = time.perf_counter() - t1
            result = self._result(model, scn, sol, scale, fast_s + polish_s, say)
            polished = True
            if sol.success:
                self._last_polish = sol
        result.summary["replan"] = {
            "t_now_s": float(t_now),
            "wind_bias_mps": bias.tolist(),
            "start_state": x_now.tolist(),
            "warm_multipliers": warm,
            "fast_iterations": int(fast_its),
            "fast_solve_s": fast_s,
            "polished": polished,
        }
        result.summary["iterations"] = int(fast_its + (sol.stats["iterations"] if polished else 0))
        if sol.success:
            self._last_phase = result.solution.phase()
            self._last_start = t_now
        return result

    def _result(self, model, scn, sol, scale, solve_s, say) -> Plan:
        sol.stats.update(total_build_time_s=0.0, total_solve_time_s=solve_s)
        timings = {"replan_solve_s": solve_s, "nlp_build_s_once": self.build_time_s}
        return make_plan(model, scn, sol.retimed(0.0, scale), timings, say)


def _derived_scenario(scn: Scenario, t_now: float, x: np.ndarray, bias: np.ndarray) -> Scenario:
    """The rest of the mission as a scenario of its own (for the verification)."""
    m = scn.mission
    mission = replace(
        m,
        duration_s=m.duration_s - t_now,
        start_m=_triple(x[0:3]),
        start_velocity_mps=_triple(x[3:6]),
        start_attitude_deg=_triple(np.degrees(x[6:9])),
        start_rates_degps=_triple(np.degrees(x[9:12])),
    )
    return replace(scn, mission=mission, wind=ForecastWind(scn.wind, t_now, bias))


def _triple(v: np.ndarray) -> tuple[float, float, float]:
    a, b, c = (float(x) for x in v)
    return a, b, c
