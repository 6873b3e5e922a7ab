"""Where the leader's quantities sit in the transformed problem's phase vectors.

In the ``world`` frame the phase is the leader itself: 12 states, U1..U4. In the
``heading`` frame every follower's attitude follows from the leader's acceleration and
the formation's yaw acceleration, so its attitude rates and angular accelerations need
their first and second time derivatives: the leader's thrust U1 and yaw moment U4 are
states there, with their rates, and their second derivatives are the controls (a
*chained* control; docs/model.md, "Exact followers"). A reconfiguring formation's scale
s carries s', s'', s''' as states and s'''' as its control for the same reason.

``heading`` frame phase vectors (``scaling``: the formation scale's chain appended)::

    x = [x_L (12), U1, U4, U1', U4', (s, s', s'', s''')]
    u = [U2, U3, U1'', U4'', (s'''')]

Every function here takes a CasADi column vector or a NumPy array of samples (one row
each) and returns the same kind.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

__all__ = ["LeaderLayout"]


def _col(a: Any, i: int) -> Any:
    return a[..., i] if isinstance(a, np.ndarray) else a[i]


def _stack(parts: list[Any], like: Any) -> Any:
    if isinstance(like, np.ndarray):
        return np.stack([np.broadcast_to(p, np.shape(parts[0])) for p in parts], axis=-1)
    return ca.vertcat(*parts)


@dataclass(frozen=True)
class LeaderLayout:
    """The transformed phase's layout: ``chained`` (heading frame) and ``scaling``."""

    chained: bool = False
    scaling: bool = False

    @property
    def nx(self) -> int:
        return 12 + 4 * self.chained + 4 * self.scaling

    @property
    def nu(self) -> int:
        return 4 + self.scaling

    @property
    def scale_index(self) -> int:
        """Index of s in x (the chain s, s', s'', s''' follows it)."""
        return 12 + 4 * self.chained

    def state(self, x: Any) -> Any:
        """The leader's 12 states."""
        return x[..., 0:12] if isinstance(x, np.ndarray) else x[0:12]

    def controls(self, x: Any, u: Any) -> Any:
        """The leader's U1..U4."""
        if not self.chained:
            return u[..., 0:4] if isinstance(u, np.ndarray) else u[0:4]
        return _stack([_col(x, 12), _col(u, 0), _col(u, 1), _col(x, 13)], x)

    def chain_rates(self, x: Any, u: Any) -> tuple[Any, Any, Any, Any]:
        """(U1', U4', U1'', U4'') of the chained controls."""
        return _col(x, 14), _col(x, 15), _col(u, 2), _col(u, 3)

    def scale(self, x: Any, u: Any) -> tuple[Any, ...] | None:
        """(s, s', s'', s''', s'''') of a reconfiguring formation, else None."""
        if not self.scaling:
            return None
        k = self.scale_index
        return (_col(x, k), _col(x, k + 1), _col(x, k + 2), _col(x, k + 3), _col(u, 4))

    def extra_rhs(self, x: Any, u: Any) -> list[Any]:
        """The time derivatives of the states after the leader's 12 (chain, then scale)."""
        out = []
        if self.chained:
            out += [_col(x, 14), _col(x, 15), _col(u, 2), _col(u, 3)]
        if self.scaling:
            k = self.scale_index
            out += [_col(x, k + 1), _col(x, k + 2), _col(x, k + 3), _col(u, 4)]
        return out

    def phase_rhs(self, leader_rhs: Any, t: Any, x: Any, u: Any) -> Any:
        """dx/dt of the whole phase vector (CasADi), ``leader_rhs(t, x12, u4)`` the
        leader's 12-state model."""
        xdot = leader_rhs(t, self.state(x), self.controls(x, u))
        return ca.vertcat(xdot, *self.extra_rhs(x, u))

    def from_leader(self, x: np.ndarray, u: np.ndarray, t: np.ndarray) -> tuple:
        """Phase samples (x (m, nx), u (m, nu)) from the leader's (x (m, 12), u (m, 4)) at
        times ``t`` (m,): the chain's rates by finite differences, the scale at 1 and at
        rest. For guesses."""
        cols_x, cols_u = [x], [u[:, 1:3] if self.chained else u]
        if self.chained:
            chain = u[:, [0, 3]]
            rate = np.gradient(chain, t, axis=0) if t.size > 1 else np.zeros_like(chain)
            acc = np.gradient(rate, t, axis=0) if t.size > 1 else np.zeros_like(chain)
            cols_x += [chain, rate]
            cols_u += [acc]
        if self.scaling:
            cols_x.append(np.column_stack((np.ones(t.size), np.zeros((t.size, 3)))))
            cols_u.append(np.zeros((t.size, 1)))
        return np.hstack(cols_x), np.hstack(cols_u)
