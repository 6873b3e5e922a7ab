"""Multi-interval (hp) meshes: segment boundaries as fractions of a phase and LG orders.

A phase [t0, tf] is cut into S segments at fractions ``0 = s_0 < s_1 < ... < s_S = 1``;
segment i holds ``orders[i]`` Legendre-Gauss nodes. With fixed phase times the boundaries
can be given as times (:meth:`Mesh.with_breaks`) so that known non-smooth instants, such
as the onset of a gust, fall on a segment boundary.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .nodes import lg_nodes

__all__ = ["Mesh"]


@dataclass(frozen=True)
class Mesh:
    """An hp mesh of one phase.

    Parameters
    ----------
    fractions : tuple of float, length S + 1
        Segment boundaries as fractions of the phase duration, strictly increasing from 0
        to 1.
    orders : tuple of int, length S
        Number of LG nodes in each segment (>= 1).
    """

    fractions: tuple[float, ...]
    orders: tuple[int, ...]

    def __post_init__(self) -> None:
        fr = tuple(float(f) for f in self.fractions)
        od = tuple(self.orders)
        if len(fr) < 2:
            raise ValueError("mesh.fractions needs at least two entries (0 and 1)")
        if abs(fr[0]) > 1e-12 or abs(fr[-1] - 1.0) > 1e-12:
            raise ValueError(f"mesh.fractions must start at 0 and end at 1 (got {fr[0]}, {fr[-1]})")
        if any(b <= a for a, b in zip(fr[:-1], fr[1:], strict=False)):
            raise ValueError("mesh.fractions must be strictly increasing")
        if len(od) != len(fr) - 1:
            raise ValueError(
                f"mesh.orders needs one entry per segment ({len(fr) - 1}), got {len(od)}"
            )
        for i, k in enumerate(od):
            if isinstance(k, bool) or int(k) != k or k < 1:
                raise ValueError(f"mesh.orders[{i}] must be an integer >= 1 (got {k!r})")
        fr = (0.0,) + fr[1:-1] + (1.0,)
        object.__setattr__(self, "fractions", fr)
        object.__setattr__(self, "orders", tuple(int(k) for k in od))

    # ------------------------------------------------------------------ constructors
    @classmethod
    def uniform(cls, segments: int, order: int) -> Mesh:
        """``segments`` equal segments of ``order`` LG nodes each."""
        if int(segments) != segments or segments < 1:
            raise ValueError(f"mesh segments must be an integer >= 1 (got {segments!r})")
        return cls(tuple(np.linspace(0.0, 1.0, int(segments) + 1)), (int(order),) * int(segments))

    @classmethod
    def with_breaks(
        cls,
        t0: float,
        tf: float,
        break_times: Sequence[float],
        order: int,
        segments: int,
    ) -> Mesh:
        """About ``segments`` near-equal segments with boundaries forced at ``break_times``.

        Break times outside (t0, tf) are ignored. Each span between forced breaks gets a
        number of segments proportional to its length (at least one).
        """
        if not tf > t0:
            raise ValueError(f"mesh needs tf > t0 (got t0={t0}, tf={tf})")
        span = tf - t0
        forced = sorted({(float(b) - t0) / span for b in break_times if t0 < b < tf})
        edges = [0.0, *forced, 1.0]
        edges = [e for i, e in enumerate(edges) if i == 0 or e - edges[i - 1] > 1e-9]
        if edges[-1] < 1.0:
            edges[-1] = 1.0
        fr: list[float] = [0.0]
        for a, b in zip(edges[:-1], edges[1:], strict=False):
            n = max(1, round(segments * (b - a)))
            fr.extend(np.linspace(a, b, n + 1)[1:])
        return cls(tuple(fr), (int(order),) * (len(fr) - 1))

    # ------------------------------------------------------------------ queries
    @property
    def n_segments(self) -> int:
        return len(self.orders)

    @property
    def n_nodes(self) -> int:
        """Total number of LG collocation nodes."""
        return int(sum(self.orders))

    @property
    def n_points(self) -> int:
        """Number of state support points: each segment's start and nodes, plus the end."""
        return self.n_nodes + self.n_segments + 1

    def node_fractions(self) -> np.ndarray:
        """Phase fraction in [0, 1] of every LG node, shape (n_nodes,)."""
        out: list[np.ndarray] = []
        for i, k in enumerate(self.orders):
            a, b = self.fractions[i], self.fractions[i + 1]
            tau, _ = lg_nodes(k)
            out.append(a + (b - a) * (tau + 1.0) / 2.0)
        return np.concatenate(out)

    def point_fractions(self) -> np.ndarray:
        """Phase fraction of every state support point, shape (n_points,)."""
        out: list[np.ndarray] = []
        for i, k in enumerate(self.orders):
            a, b = self.fractions[i], self.fractions[i + 1]
            tau, _ = lg_nodes(k)
            out.append(np.concatenate(([a], a + (b - a) * (tau + 1.0) / 2.0)))
        out.append(np.ones(1))
        return np.concatenate(out)

    def point_offsets(self) -> np.ndarray:
        """Index of each segment's start point in the support-point list, shape (S + 1,).

        The last entry is the index of the phase's final point.
        """
        return np.concatenate(([0], np.cumsum(np.asarray(self.orders) + 1)))

    def node_offsets(self) -> np.ndarray:
        """Index of each segment's first node in the node list, shape (S + 1,)."""
        return np.concatenate(([0], np.cumsum(self.orders)))

    def segment_of(self, fraction: np.ndarray) -> np.ndarray:
        """Segment index containing each phase fraction (boundaries go to the later one)."""
        f = np.asarray(fraction, dtype=float)
        idx = np.searchsorted(np.asarray(self.fractions), f, side="right") - 1
        return np.clip(idx, 0, self.n_segments - 1)

    def __str__(self) -> str:
        return f"Mesh({self.n_segments} segments, {self.n_nodes} LG nodes)"
