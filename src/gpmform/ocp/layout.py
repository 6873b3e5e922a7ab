"""Where a transcribed problem's unknowns and constraint rows sit in the NLP.

:func:`layout_variables` places each phase's unknowns (states at the support points,
controls at the nodes, free times, lifted copies) and the static parameters in the NLP
vector; :class:`PhaseLayout` keeps those positions with the phase's mesh constants and,
once the rows are written, their positions too. :class:`Rows` collects the constraint rows
in order, each with its bounds, scale and kind, so that they cannot fall out of step.
Both :mod:`.transcription` (which writes the NLP) and :mod:`.solution` (which reads a
solved one back) use this module; it imports neither.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

import casadi as ca
import numpy as np

from .mesh import Mesh
from .nodes import lg_nodes
from .problem import Free, Phase, Problem

__all__ = ["PhaseLayout", "RowSet", "Rows", "Transcribed", "fixed", "layout_variables"]


@dataclass
class PhaseLayout:
    """Where one phase's unknowns and constraints sit in the NLP, and its mesh constants."""

    phase: Phase
    mesh: Mesh
    nx: int
    nu: int
    n_nodes: int
    n_points: int
    x_slice: slice
    u_slice: slice
    t0_index: int | None
    tf_index: int | None
    n_lift: int  # lifted global unknowns per node (free t0, free tf, parameters); 0: none
    lift_slice: slice  # their per-node copies, node-major, shape (n_lift, N) column-major
    x_ref: np.ndarray
    u_ref: np.ndarray
    t0_ref: float
    tf_ref: float
    node_frac: np.ndarray
    point_frac: np.ndarray
    node_points: np.ndarray  # index of each node among the support points, shape (N,)
    quad_weights: np.ndarray  # (dsigma_s / 2) w_k per node; times (tf - t0) gives dt weights
    defect_rows: slice
    quad_rows: slice
    path_rows: slice
    event_rows: slice
    n_path: int
    path_bounds: tuple[np.ndarray, np.ndarray] | None = None  # scaled (lower, upper)
    segment_end_rows: slice | None = None  # rows imposed at segment ends, if enabled
    end_c: Any = None  # (function, lower, upper, scale) of path rows at segment ends
    path_names: tuple[str, ...] = ()  # the path constraint of each of the n_path rows
    event_names: tuple[str, ...] = ()  # the event constraint of each event row
    f_fun: Any = None  # casadi.Function (t, x, u, p) -> dx/dt of one node
    l_fun: Any = None  # casadi.Function (t, x, u, p) -> running cost of one node, or None
    c_fun: Any = None  # casadi.Function (t, x, u, p) -> scaled path constraints, or None

    def times(self, t0: float, tf: float) -> tuple[np.ndarray, np.ndarray]:
        return t0 + (tf - t0) * self.point_frac, t0 + (tf - t0) * self.node_frac


class Transcribed(Protocol):
    """What a solution reads of the transcription that produced it."""

    problem: Problem
    layouts: list[PhaseLayout]
    p_slice: slice
    p_ref: np.ndarray
    g_scale: np.ndarray
    objective_scale: float

    def row_violations(self, z: np.ndarray, constants: np.ndarray) -> list[dict[str, Any]]: ...

    def path_rows(
        self,
        z: np.ndarray,
        constants: np.ndarray,
        lam_g: np.ndarray,
        phase: str,
        name: str,
        objective_scale: float | None = None,
    ) -> dict[str, np.ndarray]: ...


def layout_variables(problem: Problem, lift: bool) -> tuple[list[PhaseLayout], slice, int]:
    """Place the unknowns: phase after phase, then the static parameters.

    Each phase holds its scaled states at the support points (point-major), its scaled
    controls at the nodes (node-major), its free t0 and tf, and with ``lift`` the per-node
    copies of its global unknowns. The row slices of the layouts are empty until the rows
    are written.

    Returns
    -------
    layouts : list of PhaseLayout
    p_slice : slice
        The static parameters.
    nz : int
        The number of unknowns.
    """
    layouts: list[PhaseLayout] = []
    nz = 0
    for ph in problem.phases:
        layouts.append(_phase_layout(ph, nz, len(problem.parameters) if lift else None))
        nz = layouts[-1].lift_slice.stop
    p_slice = slice(nz, nz + len(problem.parameters))
    return layouts, p_slice, p_slice.stop


def _phase_layout(ph: Phase, start: int, n_lifted_parameters: int | None) -> PhaseLayout:
    """One phase's unknowns from index ``start``: states, controls, free t0, free tf, then
    (``n_lifted_parameters`` not None) the per-node copies of the free times and parameters."""
    nx, nu = len(ph.states), len(ph.controls)
    m = ph.mesh
    xs = slice(start, start + nx * m.n_points)
    us = slice(xs.stop, xs.stop + nu * m.n_nodes)
    nz = us.stop
    t0i = tfi = None
    if isinstance(ph.t0, Free):
        t0i, nz = nz, nz + 1
    if isinstance(ph.tf, Free):
        tfi, nz = nz, nz + 1
    n_lift = 0
    if n_lifted_parameters is not None:
        n_lift = (t0i is not None) + (tfi is not None) + n_lifted_parameters
    offs = m.point_offsets()
    node_points = np.concatenate([offs[s] + 1 + np.arange(k) for s, k in enumerate(m.orders)])
    qw = np.concatenate(
        [
            0.5 * (m.fractions[s + 1] - m.fractions[s]) * lg_nodes(k)[1]
            for s, k in enumerate(m.orders)
        ]
    )
    return PhaseLayout(
        phase=ph,
        mesh=m,
        nx=nx,
        nu=nu,
        n_nodes=m.n_nodes,
        n_points=m.n_points,
        x_slice=xs,
        u_slice=us,
        t0_index=t0i,
        tf_index=tfi,
        n_lift=n_lift,
        lift_slice=slice(nz, nz + n_lift * m.n_nodes),
        x_ref=np.array([v.ref for v in ph.states]),
        u_ref=np.array([v.ref for v in ph.controls]),
        t0_ref=time_ref(ph.t0),
        tf_ref=time_ref(ph.tf),
        node_frac=m.node_fractions(),
        point_frac=m.point_fractions(),
        node_points=node_points,
        quad_weights=qw,
        defect_rows=slice(0),
        quad_rows=slice(0),
        path_rows=slice(0),
        event_rows=slice(0),
        n_path=0,
    )


def fixed(t: float | Free) -> float:
    """A fixed phase time's value. A free time is an unknown (its layout has an index for
    it), so asking for its fixed value is a bug of the caller."""
    if isinstance(t, Free):
        raise TypeError("a free phase time has no fixed value; read it from the unknowns")
    return float(t)


def time_ref(t: float | Free) -> float:
    """The scale of a phase time: a free time's own scale, else its largest bound."""
    if isinstance(t, Free):
        if t.scale is not None:
            return float(t.scale)
        m = max(abs(t.lower), abs(t.upper))
        return m if m > 0 else 1.0
    return 1.0


@dataclass(frozen=True)
class RowSet:
    """The finished constraint rows: ``lower <= g <= upper`` with g in scaled units."""

    g: Any  # MX column, the rows in order
    lower: np.ndarray
    upper: np.ndarray
    scale: np.ndarray  # a row times its scale is in the constraint's own units
    kinds: np.ndarray  # what each row is ("defect", "path", "event", ...)


@dataclass
class Rows:
    """The NLP's constraint rows, collected in order with their bounds, scales and kinds.

    Every row enters through :meth:`add`, which checks that the bounds and scales match
    the expression's size: one call per block of rows keeps them aligned by construction.
    """

    _exprs: list[Any] = field(default_factory=list)
    _lower: list[np.ndarray] = field(default_factory=list)
    _upper: list[np.ndarray] = field(default_factory=list)
    _scale: list[np.ndarray] = field(default_factory=list)
    _kinds: list[str] = field(default_factory=list)
    _sizes: list[int] = field(default_factory=list)
    n: int = 0  # rows so far: the index the next row gets

    def add(self, expr: Any, lower: Any, upper: Any, scale: Any, kind: str) -> slice:
        """Append the column ``expr`` as rows ``lower <= expr <= upper``; return their slice.

        ``lower``, ``upper`` (in the units of ``expr``) and ``scale`` are scalars or one
        value per row.
        """
        if expr.shape[1] != 1:
            raise ValueError(f"{kind} rows: expected a column, got shape {expr.shape}")
        size = int(expr.shape[0])
        lo, hi, sc = (
            self._per_row(v, size, kind, what)
            for v, what in ((lower, "lower bounds"), (upper, "upper bounds"), (scale, "scales"))
        )
        self._exprs.append(expr)
        self._lower.append(lo)
        self._upper.append(hi)
        self._scale.append(sc)
        self._kinds.append(kind)
        self._sizes.append(size)
        start, self.n = self.n, self.n + size
        return slice(start, self.n)

    @staticmethod
    def _per_row(value: Any, size: int, kind: str, what: str) -> np.ndarray:
        arr = np.asarray(value, dtype=float)
        if arr.ndim > 1 or arr.size not in (1, size):
            raise ValueError(f"{kind} rows: {arr.size} {what} for {size} rows")
        return np.broadcast_to(arr.ravel(), (size,))

    def finish(self) -> RowSet:
        """All rows as one column with their bounds, scales and kinds."""
        if not self._exprs:
            empty = np.zeros(0)
            return RowSet(ca.MX(0, 1), empty, empty, empty, np.zeros(0, dtype=object))
        return RowSet(
            g=ca.vertcat(*self._exprs),
            lower=np.concatenate(self._lower),
            upper=np.concatenate(self._upper),
            scale=np.concatenate(self._scale),
            kinds=np.repeat(np.array(self._kinds, dtype=object), self._sizes),
        )
