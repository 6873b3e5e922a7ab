"""The optimal-control problem definition: phases, states, controls, costs, constraints.

A :class:`Problem` holds one or more :class:`Phase` objects, static parameters (decision
variables constant in time), constants (fixed values that can be changed between solves
without rebuilding the NLP) and linkage constraints between phases. Every user function
receives CasADi symbols wrapped in :class:`Vars`, which can be indexed by name
(``x["v"]`` or ``x.v``), by position (``x[0]``) or used whole (``x.vec``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from .mesh import Mesh

__all__ = [
    "Problem",
    "Phase",
    "Variable",
    "Free",
    "Vars",
    "Endpoint",
    "PhaseEnds",
    "ProblemError",
]


class ProblemError(ValueError):
    """An invalid problem definition; the message names the field and the fix."""


#: a fixed value, a (lower, upper) pair (None: unbounded on that side), or None (free)
Bound = float | tuple[float | None, float | None] | None


@dataclass(frozen=True)
class Free:
    """A free time (initial or final) with bounds and a guess."""

    lower: float
    upper: float
    guess: float | None = None
    scale: float | None = None

    def __post_init__(self) -> None:
        if not (math.isfinite(self.lower) and math.isfinite(self.upper)):
            raise ProblemError("a free time needs finite lower and upper bounds")
        if self.upper < self.lower:
            raise ProblemError(f"free time: upper ({self.upper}) < lower ({self.lower})")

    @property
    def guess_value(self) -> float:
        return 0.5 * (self.lower + self.upper) if self.guess is None else float(self.guess)


def _bound_pair(b: Bound, what: str) -> tuple[float, float] | None:
    """Normalise a boundary spec: value -> (v, v); (lo, hi); None -> None (free)."""
    if b is None:
        return None
    if isinstance(b, int | float | np.floating | np.integer):
        v = float(b)
        if not math.isfinite(v):
            raise ProblemError(f"{what} must be finite (got {b}); use None for a free value")
        return (v, v)
    try:
        lo, hi = b
    except (TypeError, ValueError):
        raise ProblemError(
            f"{what} must be a number (fixed), a (lower, upper) pair or None (got {b!r})"
        ) from None
    lo = -math.inf if lo is None else float(lo)
    hi = math.inf if hi is None else float(hi)
    if hi < lo:
        raise ProblemError(f"{what}: upper ({hi}) < lower ({lo})")
    return (lo, hi)


@dataclass
class Variable:
    """A named state, control or parameter with bounds, unit and scale."""

    name: str
    lower: float = -math.inf
    upper: float = math.inf
    unit: str = ""
    scale: float | None = None
    initial: tuple[float, float] | None = None
    final: tuple[float, float] | None = None
    guess: float | None = None

    @property
    def ref(self) -> float:
        """Scale used by the transcription: the given scale, else the largest finite bound."""
        if self.scale is not None:
            return float(self.scale)
        mags = [abs(v) for v in (self.lower, self.upper) if math.isfinite(v)]
        for pair in (self.initial, self.final):
            if pair is not None:
                mags.extend(abs(v) for v in pair if math.isfinite(v))
        m = max(mags, default=1.0)
        return m if m > 0 else 1.0


class Vars:
    """Named view of a CasADi column vector (states, controls or parameters)."""

    __slots__ = ("vec", "_index")

    def __init__(self, vec: Any, names: Sequence[str]):
        object.__setattr__(self, "vec", vec)
        object.__setattr__(self, "_index", {n: i for i, n in enumerate(names)})

    def __getitem__(self, key: str | int | slice) -> Any:
        if isinstance(key, str):
            try:
                return self.vec[self._index[key]]
            except KeyError:
                raise KeyError(f"no variable named {key!r}; known: {list(self._index)}") from None
        return self.vec[key]

    def __getattr__(self, name: str) -> Any:
        try:
            return self.vec[self._index[name]]
        except KeyError:
            raise AttributeError(name) from None

    def __len__(self) -> int:
        return len(self._index)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self._index)


@dataclass
class Endpoint:
    """The start or end of a phase as seen by event and linkage functions."""

    t: Any
    x: Vars


@dataclass
class PhaseEnds:
    """What a problem-level objective sees of one phase: its start and end, and the
    Gauss quadrature of its Lagrange term (``None`` when the phase has none)."""

    start: Endpoint
    end: Endpoint
    integral: Any


@dataclass
class _Constraint:
    name: str
    fun: Callable[..., Any]
    lower: np.ndarray
    upper: np.ndarray
    scale: np.ndarray | None
    group: str = ""


@dataclass
class _Guess:
    t: np.ndarray | None = None
    x: np.ndarray | None = None
    u: np.ndarray | None = None
    function: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]] | None = None
    solution: Any = None
    t0: float | None = None
    tf: float | None = None


def _as_bounds(lower: Any, upper: Any, what: str) -> tuple[np.ndarray, np.ndarray]:
    lo = np.atleast_1d(np.asarray(-np.inf if lower is None else lower, dtype=float))
    hi = np.atleast_1d(np.asarray(np.inf if upper is None else upper, dtype=float))
    if lo.ndim != 1 or hi.ndim != 1:
        raise ProblemError(f"{what}: bounds must be scalars or 1-D")
    if lo.size != hi.size:
        if lo.size == 1:
            lo = np.full(hi.size, lo[0])
        elif hi.size == 1:
            hi = np.full(lo.size, hi[0])
        else:
            raise ProblemError(f"{what}: lower has {lo.size} entries, upper {hi.size}")
    if np.any(hi < lo):
        raise ProblemError(f"{what}: upper bound below lower bound")
    return lo, hi


class Phase:
    """One phase of a problem: its variables, dynamics, costs, constraints, mesh and guess.

    Create phases with :meth:`Problem.add_phase`.
    """

    def __init__(self, problem: Problem, name: str, t0: float | Free, tf: float | Free):
        self.problem = problem
        self.name = name
        self.t0 = self._time(t0, "t0")
        self.tf = self._time(tf, "tf")
        if not isinstance(self.t0, Free) and not isinstance(self.tf, Free) and self.tf <= self.t0:
            raise ProblemError(f"phase {name!r}: tf ({self.tf}) must be > t0 ({self.t0})")
        self.states: list[Variable] = []
        self.controls: list[Variable] = []
        self.dynamics: Callable[..., Any] | None = None
        self.lagrange: Callable[..., Any] | None = None
        self.mayer: Callable[..., Any] | None = None
        self.path: list[_Constraint] = []
        self.events: list[_Constraint] = []
        self.mesh: Mesh = Mesh.uniform(4, 8)
        self.guess = _Guess()
        self.segment_end_checks = False
        self.segment_end_path: Any = "all"

    def _time(self, v: float | Free, what: str) -> float | Free:
        if isinstance(v, Free):
            return v
        try:
            f = float(v)
        except (TypeError, ValueError):
            raise ProblemError(
                f"phase {self.name!r}: {what} must be a number or ocp.Free(lower, upper)"
            ) from None
        if not math.isfinite(f):
            raise ProblemError(f"phase {self.name!r}: {what} must be finite")
        return f

    # ------------------------------------------------------------------ variables
    def _check_name(self, name: str, kind: str) -> None:
        if not isinstance(name, str) or not name.isidentifier():
            raise ProblemError(f"phase {self.name!r}: {kind} name {name!r} must be an identifier")
        if name in {v.name for v in self.states + self.controls}:
            raise ProblemError(f"phase {self.name!r}: {kind} {name!r} is already defined")

    def add_state(
        self,
        name: str,
        *,
        lower: float = -math.inf,
        upper: float = math.inf,
        initial: Bound = None,
        final: Bound = None,
        unit: str = "",
        scale: float | None = None,
    ) -> Phase:
        """Add a state. ``initial``/``final``: a number (fixed), ``(lo, hi)`` or None (free)."""
        self._check_name(name, "state")
        if upper < lower:
            raise ProblemError(f"state {name!r}: upper ({upper}) < lower ({lower})")
        if scale is not None and not scale > 0:
            raise ProblemError(f"state {name!r}: scale must be > 0 (got {scale})")
        ini = _bound_pair(initial, f"state {name!r} initial")
        fin = _bound_pair(final, f"state {name!r} final")
        for what, pair in (("initial", ini), ("final", fin)):
            if pair is not None and (pair[1] < lower or pair[0] > upper):
                raise ProblemError(
                    f"state {name!r}: {what} value {pair} lies outside its bounds "
                    f"[{lower}, {upper}]; widen the bounds or move the {what} value"
                )
        self.states.append(Variable(name, lower, upper, unit, scale, ini, fin))
        return self

    def add_control(
        self,
        name: str,
        *,
        lower: float = -math.inf,
        upper: float = math.inf,
        unit: str = "",
        scale: float | None = None,
    ) -> Phase:
        """Add a control with bounds."""
        self._check_name(name, "control")
        if upper < lower:
            raise ProblemError(f"control {name!r}: upper ({upper}) < lower ({lower})")
        if scale is not None and not scale > 0:
            raise ProblemError(f"control {name!r}: scale must be > 0 (got {scale})")
        self.controls.append(Variable(name, lower, upper, unit, scale))
        return self

    @property
    def state_names(self) -> tuple[str, ...]:
        return tuple(v.name for v in self.states)

    @property
    def control_names(self) -> tuple[str, ...]:
        return tuple(v.name for v in self.controls)

    # ------------------------------------------------------------------ functions
    def set_dynamics(self, fun: Callable[..., Any]) -> Phase:
        """``fun(t, x, u, p)`` returns dx/dt: a list, a CasADi column or a dict by state name."""
        self.dynamics = fun
        return self

    def set_lagrange(self, fun: Callable[..., Any]) -> Phase:
        """Running cost ``fun(t, x, u, p)`` (a scalar), integrated by Gauss quadrature."""
        self.lagrange = fun
        return self

    def set_mayer(self, fun: Callable[..., Any]) -> Phase:
        """Endpoint cost ``fun(start: Endpoint, end: Endpoint, p)`` (a scalar)."""
        self.mayer = fun
        return self

    def add_path_constraint(
        self,
        name: str,
        fun: Callable[..., Any],
        *,
        lower: Any = None,
        upper: Any = None,
        scale: Any = None,
        group: str = "",
    ) -> Phase:
        """``lower <= fun(t, x, u, p) <= upper`` at every collocation node.

        ``group``: the path constraints of one group are one node function (and one
        compiled file, with its derivatives); "" is the phase's main group. A large,
        separate row family in its own group keeps each function's Hessian, and its
        compile time (superlinear in its size), small.
        """
        lo, hi = _as_bounds(lower, upper, f"path constraint {name!r}")
        sc = None if scale is None else np.atleast_1d(np.asarray(scale, dtype=float))
        self.path.append(_Constraint(name, fun, lo, hi, sc, str(group)))
        return self

    def add_event_constraint(
        self,
        name: str,
        fun: Callable[..., Any],
        *,
        lower: Any = None,
        upper: Any = None,
        scale: Any = None,
    ) -> Phase:
        """``lower <= fun(start: Endpoint, end: Endpoint, p) <= upper``."""
        lo, hi = _as_bounds(lower, upper, f"event constraint {name!r}")
        sc = None if scale is None else np.atleast_1d(np.asarray(scale, dtype=float))
        self.events.append(_Constraint(name, fun, lo, hi, sc))
        return self

    def enforce_at_segment_ends(self, on: bool = True, path: Any = "all") -> Phase:
        """Also impose path constraints and bounds at both ends of every mesh segment.

        LG collocation has no control at a segment's ends, and nothing keeps the control
        polynomial, extrapolated there, within bounds. With this on, the path constraints
        and the control bounds (on the extrapolated controls) are added at every segment
        start and end: a plan then holds its constraints wherever a user samples it, at the
        price of 2 S more evaluations of the rows that depend on the control and S + 1 of
        the others (imposed once per boundary). The state bounds need no rows: a segment's
        ends are support points (its start, and the next start or the final point, equal to
        the state polynomial at tau = 1 by the quadrature row), bounded like every point.

        Parameters
        ----------
        on : bool
        path : "all" or sequence of str
            Which path constraints (by name) to impose at the ends too; the control bounds
            always are.
            Cheap linear ones are the usual choice: nonlinear ones double the build time.
        """
        self.segment_end_checks = bool(on)
        names = {c.name for c in self.path}
        if path != "all":
            unknown = set(path) - names
            if unknown:
                raise ProblemError(
                    f"phase {self.name!r}: enforce_at_segment_ends: no path constraint "
                    f"{sorted(unknown)}; add them first (known: {sorted(names)})"
                )
        self.segment_end_path = path if path == "all" else tuple(path)
        return self

    def set_mesh(self, mesh: Mesh) -> Phase:
        if not isinstance(mesh, Mesh):
            raise ProblemError(f"phase {self.name!r}: mesh must be an ocp.Mesh")
        self.mesh = mesh
        return self

    def set_guess(
        self,
        *,
        t: Any = None,
        x: Any = None,
        u: Any = None,
        function: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]] | None = None,
        solution: Any = None,
        t0: float | None = None,
        tf: float | None = None,
    ) -> Phase:
        """Set the initial guess: sampled arrays, a function of time, or a previous solution.

        Parameters
        ----------
        t : array, shape (m,)
            Sample times of ``x`` and ``u``.
        x : array, shape (m, nx), or dict name -> array (m,)
        u : array, shape (m, nu), or dict name -> array (m,)
        function : callable
            ``function(t: ndarray (m,)) -> (x (m, nx), u (m, nu))``.
        solution : Solution or PhaseSolution
            A previous solution; interpolated on the new mesh.
        t0, tf : float
            Guess of free phase times.
        """
        g = _Guess(t0=t0, tf=tf, function=function, solution=solution)
        if t is not None:
            g.t = np.asarray(t, dtype=float).ravel()
            if g.t.size < 1 or np.any(np.diff(g.t) <= 0):
                raise ProblemError(f"phase {self.name!r} guess: t must be strictly increasing")
            g.x = self._guess_array(x, self.states, g.t.size, "x")
            g.u = self._guess_array(u, self.controls, g.t.size, "u")
        elif x is not None or u is not None:
            raise ProblemError(f"phase {self.name!r} guess: x and u need the sample times t")
        self.guess = g
        return self

    def _guess_array(self, a: Any, vars_: list[Variable], m: int, what: str) -> np.ndarray | None:
        if a is None:
            return None
        n = len(vars_)
        if isinstance(a, dict):
            unknown = set(a) - {v.name for v in vars_}
            if unknown:
                raise ProblemError(f"phase {self.name!r} guess {what}: unknown names {unknown}")
            out = np.full((m, n), np.nan)
            for j, v in enumerate(vars_):
                if v.name in a:
                    out[:, j] = np.broadcast_to(np.asarray(a[v.name], dtype=float), (m,))
            return out
        arr = np.asarray(a, dtype=float)
        if arr.ndim == 1 and n == 1:
            arr = arr[:, None]
        if arr.shape != (m, n):
            raise ProblemError(
                f"phase {self.name!r} guess {what}: expected shape ({m}, {n}), got {arr.shape}"
            )
        return arr

    # ------------------------------------------------------------------ checks
    def validate(self) -> None:
        if not self.states:
            raise ProblemError(f"phase {self.name!r}: add at least one state (add_state)")
        if self.dynamics is None:
            raise ProblemError(f"phase {self.name!r}: set the dynamics (set_dynamics)")
        if isinstance(self.t0, Free) or isinstance(self.tf, Free):
            lo0 = self.t0.lower if isinstance(self.t0, Free) else self.t0
            hi_f = self.tf.upper if isinstance(self.tf, Free) else self.tf
            if hi_f <= lo0:
                raise ProblemError(f"phase {self.name!r}: tf can never exceed t0 with these bounds")


@dataclass
class _Linkage:
    name: str
    a: Phase
    b: Phase
    fun: Callable[..., Any]
    lower: np.ndarray
    upper: np.ndarray


class Problem:
    """An optimal-control problem of one or more phases.

    Examples
    --------
    >>> from gpmform import ocp
    >>> prob = ocp.Problem("double integrator")
    >>> ph = prob.add_phase("main", t0=0.0, tf=1.0)
    >>> _ = ph.add_state("x", initial=0.0, final=1.0).add_state("v", initial=0.0, final=0.0)
    >>> _ = ph.add_control("a", lower=-10, upper=10)
    >>> _ = ph.set_dynamics(lambda t, x, u, p: [x.v, u.a])
    >>> _ = ph.set_lagrange(lambda t, x, u, p: u.a**2)
    """

    def __init__(self, name: str = "problem", *, maximize: bool = False):
        self.name = name
        #: maximise the objective: the NLP minimises its negative; ``Solution.objective``
        #: is the maximised value, costates and Hamiltonian those of the minimised negative
        self.maximize = bool(maximize)
        #: problem-level objective ``fun(ends: dict[str, PhaseEnds], p)``, see set_objective
        self.objective: Callable[..., Any] | None = None
        self.phases: list[Phase] = []
        self.parameters: list[Variable] = []
        self.constants: dict[str, np.ndarray] = {}
        self.linkages: list[_Linkage] = []

    def add_phase(self, name: str, *, t0: float | Free = 0.0, tf: float | Free) -> Phase:
        if name in {p.name for p in self.phases}:
            raise ProblemError(f"phase {name!r} is already defined")
        ph = Phase(self, name, t0, tf)
        self.phases.append(ph)
        return ph

    def phase(self, name: str) -> Phase:
        for p in self.phases:
            if p.name == name:
                return p
        raise KeyError(f"no phase named {name!r}; known: {[p.name for p in self.phases]}")

    def add_parameter(
        self,
        name: str,
        *,
        lower: float = -math.inf,
        upper: float = math.inf,
        guess: float | None = None,
        unit: str = "",
        scale: float | None = None,
    ) -> Problem:
        """A static parameter: a decision variable constant over all phases."""
        if name in {v.name for v in self.parameters} or name in self.constants:
            raise ProblemError(f"parameter {name!r} is already defined")
        if upper < lower:
            raise ProblemError(f"parameter {name!r}: upper ({upper}) < lower ({lower})")
        self.parameters.append(Variable(name, lower, upper, unit, scale, guess=guess))
        return self

    def add_constant(self, name: str, value: Any) -> Problem:
        """A fixed value (scalar or 1-D) seen by all functions as ``p[name]``.

        Constants are NLP parameters: :meth:`Transcription.solve` can change them without
        rebuilding (a warm re-plan with a new forecast, say).
        """
        if name in {v.name for v in self.parameters} or name in self.constants:
            raise ProblemError(f"constant {name!r} is already defined")
        self.constants[name] = np.atleast_1d(np.asarray(value, dtype=float)).ravel()
        return self

    def link(
        self, a: Phase, b: Phase, states: Sequence[str] | None = None, time: bool = True
    ) -> Problem:
        """Continuity ``x_a(tf) = x_b(t0)`` for the named (default: all shared) states and time."""
        names = [n for n in a.state_names if n in b.state_names] if states is None else list(states)
        for n in names:
            if n not in a.state_names or n not in b.state_names:
                raise ProblemError(f"link {a.name!r}->{b.name!r}: state {n!r} not in both phases")

        def fun(end_a: Endpoint, start_b: Endpoint, p: Vars) -> Any:
            parts = [end_a.x[n] - start_b.x[n] for n in names]
            if time:
                parts.append(end_a.t - start_b.t)
            return ca.vertcat(*parts)

        rows = len(names) + int(time)
        return self.add_linkage_constraint(
            f"link_{a.name}_{b.name}", a, b, fun, lower=np.zeros(rows), upper=np.zeros(rows)
        )

    def add_linkage_constraint(
        self,
        name: str,
        a: Phase,
        b: Phase,
        fun: Callable[..., Any],
        *,
        lower: Any = 0.0,
        upper: Any = 0.0,
    ) -> Problem:
        """``lower <= fun(end_of_a: Endpoint, start_of_b: Endpoint, p) <= upper``."""
        lo, hi = _as_bounds(lower, upper, f"linkage {name!r}")
        self.linkages.append(_Linkage(name, a, b, fun, lo, hi))
        return self

    def set_objective(self, fun: Callable[..., Any]) -> Problem:
        """The objective as one function of every phase's ends and integral.

        ``fun(ends, p)`` returns a scalar; ``ends[name]`` is a :class:`PhaseEnds` (the
        phase's start and end :class:`Endpoint` and the quadrature of its Lagrange term).
        With a problem objective the phases' Lagrange terms enter the cost only through
        ``integral`` (so an integral may enter nonlinearly, or mixed with other phases'
        boundary values), and phases may not set Mayer terms of their own.
        """
        self.objective = fun
        return self

    @property
    def parameter_names(self) -> tuple[str, ...]:
        return tuple(v.name for v in self.parameters) + tuple(self.constants)

    def validate(self) -> None:
        if not self.phases:
            raise ProblemError(f"problem {self.name!r}: add a phase (add_phase)")
        for ph in self.phases:
            ph.validate()
        if self.objective is not None:
            with_mayer = [ph.name for ph in self.phases if ph.mayer is not None]
            if with_mayer:
                raise ProblemError(
                    f"problem {self.name!r}: phases {with_mayer} set Mayer terms as well as "
                    "the problem objective; write their terms into set_objective"
                )
        elif not any(ph.lagrange or ph.mayer for ph in self.phases):
            raise ProblemError(
                f"problem {self.name!r}: no cost; set a Lagrange or Mayer term (set_lagrange)"
            )
