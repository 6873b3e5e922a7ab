"""Open-loop propagation of each mesh interval: a check of the transcription, not of flight.

Each segment s of a solved phase is integrated from its start support point x(t_s) with the
segment's own control polynomial (the degree-(K-1) Lagrange polynomial through its K LG
nodes) by ``scipy.integrate.solve_ivp`` at tight tolerances, and the result is compared
with the state polynomial's value at the segment's end, x(t_{s+1}). The mismatch is the
defect the collocation left in that segment. The vehicle is an open-loop
unstable chain of integrators, so the mismatch grows quickly with the segment length; read
it per segment (short spans), never as a whole-flight integration.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

from gpmform.ocp.nodes import lagrange_matrix, lg_nodes

__all__ = ["PropagationReport", "phase_rhs", "propagation_check"]

Rhs = Callable[[float, np.ndarray, np.ndarray], np.ndarray]


@dataclass(frozen=True)
class PropagationReport:
    """Per-segment end mismatch of the open-loop propagation.

    Attributes
    ----------
    t_start, t_end : ndarray, shape (S,)
        Segment times [s].
    mismatch : ndarray, shape (S, nx)
        Propagated minus polynomial state at each segment's end (SI units per state).
    success : ndarray of bool, shape (S,)
        ``solve_ivp`` reached the segment end.
    state_names : tuple of str
    """

    t_start: np.ndarray
    t_end: np.ndarray
    mismatch: np.ndarray
    success: np.ndarray
    state_names: tuple[str, ...]

    @property
    def max_abs(self) -> np.ndarray:
        """Largest |mismatch| over the states of each segment, shape (S,)."""
        return np.abs(self.mismatch).max(axis=1)

    @property
    def worst_segment(self) -> int:
        return int(np.argmax(self.max_abs))

    def position_mismatch_m(self, blocks: int = 1) -> np.ndarray:
        """Largest |position mismatch| [m] per segment over ``blocks`` 12-state vehicle blocks."""
        idx = [12 * b + j for b in range(blocks) for j in range(3)]
        return np.abs(self.mismatch[:, idx]).max(axis=1)

    def as_dict(self) -> dict[str, Any]:
        return {
            "t_start_s": self.t_start.tolist(),
            "t_end_s": self.t_end.tolist(),
            "max_abs_mismatch": self.max_abs.tolist(),
            "mismatch": self.mismatch.tolist(),
            "success": self.success.tolist(),
            "state_names": list(self.state_names),
        }


def phase_rhs(model: Any, formulation: str) -> Rhs:
    """The dynamics of a formation phase as ``rhs(t, x, u) -> xdot`` (NumPy).

    ``"transformed"``: the phase as ``model.layout`` has it (the leader's 12 states and
    ``model.rhs_fun``, then the heading frame's chained controls and a reconfiguring
    formation's scale chain). ``"joint"``: 12 states and 4 controls per vehicle, the same
    function for every block. This is the planner's own CasADi function, so the check and
    the optimiser share one model.
    """
    f = model.rhs_fun
    if formulation == "transformed":
        lay = model.layout

        def rhs_t(t: float, x: np.ndarray, u: np.ndarray) -> np.ndarray:
            lead = np.asarray(f(t, lay.state(x), lay.controls(x, u))).ravel()
            return np.concatenate([lead, np.asarray(lay.extra_rhs(x, u), dtype=float)])

        return rhs_t
    if formulation == "joint":
        n_v = model.n_vehicles
        fm = f.map(n_v)

        def rhs(t: float, x: np.ndarray, u: np.ndarray) -> np.ndarray:
            out = fm(np.full((1, n_v), t), x.reshape(n_v, 12).T, u.reshape(n_v, 4).T)
            return np.asarray(out).T.ravel()

        return rhs
    raise ValueError(f"formulation must be 'transformed' or 'joint' (got {formulation!r})")


def propagation_check(
    phase: Any,
    rhs: Rhs,
    *,
    rtol: float = 1e-10,
    atol: float = 1e-10,
    method: str = "DOP853",
    segments: Any = None,
) -> PropagationReport:
    """Integrate every mesh segment open loop and report the state mismatch at its end.

    Parameters
    ----------
    phase : gpmform.ocp.PhaseSolution
        Needs ``mesh``, ``t0``, ``tf``, ``x_points`` (P, nx), ``u_nodes`` (N, nu) and
        ``state_names``.
    rhs : callable
        ``rhs(t, x (nx,), u (nu,)) -> xdot (nx,)``; see :func:`phase_rhs`.
    rtol, atol : float
        ``solve_ivp`` tolerances.
    method : str
        ``solve_ivp`` method (an explicit high-order one by default).
    segments : iterable of int, optional
        Only these segments (default all).

    Returns
    -------
    PropagationReport
    """
    mesh = phase.mesh
    span = float(phase.tf - phase.t0)
    offs, noffs = mesh.point_offsets(), mesh.node_offsets()
    seg_ids = list(range(mesh.n_segments)) if segments is None else [int(s) for s in segments]
    nx = phase.x_points.shape[1]
    t_a, t_b = np.empty(len(seg_ids)), np.empty(len(seg_ids))
    mism = np.full((len(seg_ids), nx), np.nan)
    ok = np.zeros(len(seg_ids), dtype=bool)
    for row, s in enumerate(seg_ids):
        k = mesh.orders[s]
        a = phase.t0 + span * mesh.fractions[s]
        b = phase.t0 + span * mesh.fractions[s + 1]
        t_a[row], t_b[row] = a, b
        nodes = lg_nodes(k)[0]
        u_seg = phase.u_nodes[noffs[s] : noffs[s] + k]
        x0 = phase.x_points[offs[s]]
        x_end = phase.x_points[offs[s + 1]]

        def f(t: float, x: np.ndarray, a=a, b=b, nodes=nodes, u_seg=u_seg) -> np.ndarray:
            tau = np.array([2.0 * (t - a) / (b - a) - 1.0])
            u = (lagrange_matrix(nodes, tau) @ u_seg)[0]
            return rhs(t, x, u)

        sol = solve_ivp(f, (a, b), x0, method=method, rtol=rtol, atol=atol)
        ok[row] = bool(sol.success)
        if sol.success:
            mism[row] = sol.y[:, -1] - x_end
    return PropagationReport(t_a, t_b, mism, ok, tuple(phase.state_names))
