"""The solver registry: one :class:`SolverSpec` per NLP solver, and the one merge of option layers.

A solver is known by its registered name (:data:`gpmform.ocp.solvers.REGISTRY`). Its spec owns
what differs between solvers, so no caller compares solver names:

* its defaults (:attr:`SolverSpec.defaults`) and the option sets it stacks on a cold solve's
  options when a solve starts from a solution (:attr:`~SolverSpec.restart`, refined meshes)
  or from a primal-dual solution (:attr:`~SolverSpec.warm`);
* how it is built, how its options are checked before a solve, and what its statistics say
  (:meth:`~SolverSpec.make`, :meth:`~SolverSpec.check`, :meth:`~SolverSpec.stats`);
* what the transcription needs to know of it (:attr:`~SolverSpec.lift`,
  :attr:`~SolverSpec.full_hessian`, :attr:`~SolverSpec.start_multipliers`), its wall-clock
  option and the options whose limits stop it (:attr:`~SolverSpec.limits`);
* presets per planning stage, attached from above the engine
  (:meth:`Registry.attach_presets`; the planner's are in :mod:`gpmform.options`).

Option layers are merged by :func:`merge` alone, lowest first: the solver's defaults < a
stage's preset < the scenario's ``solver.options`` < a call's own. Nested tables (such as
``qpsol_options``) merge key by key at every depth; ``None`` as a value removes what a lower
layer set (:func:`pruned` drops it before the solver sees the options).

Adding a solver: a subclass of :class:`SolverSpec` (its own module, or
:mod:`gpmform.ocp.solvers`), and one entry in :data:`gpmform.ocp.solvers.REGISTRY`.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Iterator, Mapping
from types import MappingProxyType
from typing import Any

__all__ = [
    "OptionError",
    "Registry",
    "SolverError",
    "SolverSpec",
    "UnknownSolver",
    "flat",
    "merge",
    "pruned",
]


class SolverError(RuntimeError):
    """The NLP solver could not run (not: could not converge; that is a status)."""


class OptionError(SolverError):
    """A solver option the solver refuses; ``key`` names it, the message says why."""

    def __init__(self, key: str, reason: str):
        super().__init__(f"{key}: {reason}")
        self.key = key
        self.reason = reason


class UnknownSolver(SolverError, KeyError):
    """A solver name the registry does not know; the message lists the names it does."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else ""


def merge(*layers: Mapping[str, Any] | None) -> dict[str, Any]:
    """The option layers merged, lowest first: a later layer's value wins; where both
    values are tables they merge key by key (at every depth). A copy: no layer is changed.

    ``None`` as a value is kept (it removes a lower layer's value once :func:`pruned`).
    """
    out: dict[str, Any] = {}
    for layer in layers:
        for key, value in (layer or {}).items():
            below = out.get(key)
            if isinstance(value, Mapping) and isinstance(below, Mapping):
                out[key] = merge(below, value)
            elif isinstance(value, Mapping):
                out[key] = merge(value)
            else:
                out[key] = copy.deepcopy(value)
    return out


def pruned(options: Mapping[str, Any]) -> dict[str, Any]:
    """``options`` without the keys whose value is ``None`` (at every depth)."""
    return {
        k: pruned(v) if isinstance(v, Mapping) else v for k, v in options.items() if v is not None
    }


def flat(options: Mapping[str, Any], prefix: tuple[str, ...] = ()) -> dict[tuple[str, ...], Any]:
    """Every leaf of nested ``options`` by its key path (a tuple: keys may hold dots)."""
    out: dict[tuple[str, ...], Any] = {}
    for k, v in options.items():
        if isinstance(v, Mapping) and v:
            out.update(flat(v, (*prefix, k)))
        else:
            out[(*prefix, k)] = v
    return out


class SolverSpec:
    """One NLP solver: what it is called, its options, how it is built and what it reports.

    Subclasses set the class attributes and implement :meth:`make` and :meth:`check`.
    """

    #: the registered name (``Transcription(problem, name)``)
    name: str = ""
    #: one line: what the solver is
    title: str = ""
    #: gpmform's defaults of the solver's options (the lowest layer of :func:`merge`)
    defaults: Mapping[str, Any] = MappingProxyType({})
    #: options stacked on a cold solve's when it starts from a previous mesh's solution
    #: (``RefineOptions.restart_options`` replaces them); None: the solver takes none
    restart: Mapping[str, Any] | None = None
    #: options stacked on a cold solve's for a primal-dual warm re-solve
    #: (``warm_options`` replaces them); None: the solver takes none
    warm: Mapping[str, Any] | None = None
    #: the option that bounds one solve's wall-clock time [s]
    wall_time_key: str = ""
    #: solve status -> (the option whose limit stopped the solve, its unit)
    limits: Mapping[str, tuple[str, str]] = MappingProxyType({})
    #: options gpmform reads itself (not passed to the solver's plugin)
    own_keys: tuple[str, ...] = ()
    #: the option naming an engine that runs instead (``engines``: its values -> names)
    engine_key: str = "engine"
    engines: Mapping[str, str] = MappingProxyType({})
    #: options set for IPOPT as the QP solver: a caller's own ``qpsol`` goes without them
    qp_bound: tuple[str, ...] = ()
    #: the transcription lifts global unknowns by default (per-node copies of t0, tf, p)
    lift: bool = False
    #: the solver reads the full Lagrangian Hessian (else the upper triangle)
    full_hessian: bool = False
    #: whose start multipliers: "solver" (it fits its own), "any" (gpmform's least-squares
    #: fit from any start), "solution" (the fit only where the start is a solution's)
    start_multipliers: str = "solver"

    def __init__(self) -> None:
        #: planning-stage presets attached from above the engine (stage -> preset)
        self.presets: dict[str, Any] = {}

    def __repr__(self) -> str:
        return f"<solver {self.name!r}: {self.title}>"

    # ------------------------------------------------------------------ options
    def default_options(self) -> dict[str, Any]:
        """gpmform's defaults of the solver's options (a copy)."""
        return merge(self.defaults)

    def plugin_options(self, options: Mapping[str, Any]) -> dict[str, Any]:
        """The options the solver runs with: its defaults < ``options``, ``None`` dropped."""
        return pruned(merge(self.defaults, options))

    def resolve(self, options: Mapping[str, Any], registry: Registry) -> SolverSpec:
        """The spec that runs with ``options``: this one, or the engine they name."""
        if not self.engines:
            return self
        engine = options.get(self.engine_key, next(iter(self.engines)))
        if engine not in self.engines:
            names = " or ".join(repr(e) for e in self.engines)
            raise OptionError(self.engine_key, f"must be {names} (got {engine!r})")
        target = registry[self.engines[engine]]
        return self if target is self else target.resolve(options, registry)

    def known_options(self) -> tuple[str, ...] | None:
        """The option names the solver takes (None: the solver's own check decides)."""
        return None

    def check(self, options: Mapping[str, Any], base: Mapping[str, Any]) -> None:
        """Raise :class:`~gpmform.ocp.solvers.OptionError` for the first of ``options``
        (over ``base``, the caller's other options) the solver refuses."""
        raise NotImplementedError

    def capped_wall_time(
        self, options: Mapping[str, Any], left_s: float
    ) -> tuple[dict[str, Any], bool]:
        """``options`` with the wall-clock option at most ``left_s`` [s], and whether
        ``left_s`` is the binding limit (the options' own shorter limit stays)."""
        key = self.wall_time_key
        own = options.get(key, self.defaults.get(key, math.inf))
        own = math.inf if own is None else float(own)
        cap = max(float(left_s), LEAST_WALL_S)
        if own <= cap:
            return dict(options), False
        return {**options, key: cap}, True

    # ------------------------------------------------------------------ running
    def make(
        self,
        nlp: dict[str, Any],
        options: Mapping[str, Any],
        *,
        expand: bool,
        derivatives: dict[str, Any] | None = None,
    ) -> Any:
        """The solver for ``nlp``: an object with ``solve(args, warm, from_solution)``,
        ``stats()``, ``spec`` and ``start_multipliers``."""
        raise NotImplementedError

    def stats(self, solver: Any, res: Mapping[str, Any]) -> dict[str, Any]:
        """``status``, ``success``, ``iterations`` of the last solve (and the solver's own)."""
        st = solver.stats()
        return {
            "status": str(st.get("return_status", "unknown")),
            "success": bool(st.get("success", False)),
            "iterations": int(st.get("iter_count", -1)),
        }


#: The least wall time a capped solve is given [s]: IPOPT refuses ``max_wall_time <= 0``,
#: and a solve stopped at once still returns its start as the last iterate
LEAST_WALL_S = 1e-6


class Registry(Mapping[str, SolverSpec]):
    """The solvers by name (a read-only mapping); :meth:`resolve` follows ``engine``."""

    def __init__(self, *specs: SolverSpec):
        self._specs: dict[str, SolverSpec] = {}
        for spec in specs:
            self.register(spec)

    def register(self, spec: SolverSpec) -> SolverSpec:
        """Add ``spec`` under its name (a name registered twice is an error)."""
        if not spec.name or spec.name in self._specs:
            raise ValueError(f"solver name {spec.name!r} empty or registered twice")
        self._specs[spec.name] = spec
        return spec

    def unregister(self, name: str) -> SolverSpec:
        """Remove solver ``name`` (a caller's own, registered for a while)."""
        spec = self[name]
        del self._specs[name]
        return spec

    def __getitem__(self, name: str) -> SolverSpec:
        try:
            return self._specs[name]
        except (KeyError, TypeError):
            raise UnknownSolver(
                f"unknown solver {name!r}; choose one of {', '.join(self._specs)}"
            ) from None

    def __iter__(self) -> Iterator[str]:
        return iter(self._specs)

    def __len__(self) -> int:
        return len(self._specs)

    def resolve(self, name: str, options: Mapping[str, Any] | None = None) -> SolverSpec:
        """The spec that runs as solver ``name`` with ``options`` (its ``engine``)."""
        return self[name].resolve(options or {}, self)

    def attach_presets(self, name: str, presets: Mapping[str, Any]) -> None:
        """Attach planning-stage presets (stage -> preset) to solver ``name``."""
        self[name].presets.update(presets)

    def choices(self) -> tuple[str, ...]:
        """The names a caller chooses among: every solver but those reached through
        another's ``engine`` option (``"sqpmethod"``: ``"sqp"`` with ``engine``)."""
        reached = {t for s in self._specs.values() for t in s.engines.values() if t != s.name}
        return tuple(n for n in self._specs if n not in reached)
