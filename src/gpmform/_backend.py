"""Private helpers of the model packages: the CasADi/NumPy backend switch (the same model
code runs on CasADi symbols and NumPy arrays) and scalar parameter validation.

A model function asks :func:`ops_for` for the operation set matching its inputs. Any
CasADi value (``SX``, ``MX`` or ``DM``) among the inputs selects CasADi operations and the
result is a CasADi value; otherwise NumPy operations are used and the result is a NumPy
array (or float).
"""

from __future__ import annotations

import math
import numbers

import casadi as ca
import numpy as np

_CASADI_TYPES = (ca.SX, ca.MX, ca.DM)


def is_casadi(*values: object) -> bool:
    """Return True if any of ``values`` is a CasADi ``SX``, ``MX`` or ``DM``."""
    return any(isinstance(v, _CASADI_TYPES) for v in values)


class _NumpyOps:
    casadi = False
    sin = staticmethod(np.sin)
    cos = staticmethod(np.cos)
    tan = staticmethod(np.tan)
    sqrt = staticmethod(np.sqrt)
    exp = staticmethod(np.exp)
    log = staticmethod(np.log)
    fmin = staticmethod(np.minimum)
    fmax = staticmethod(np.maximum)
    logic_and = staticmethod(np.logical_and)

    @staticmethod
    def if_else(cond, a, b):
        return np.where(cond, a, b)

    @staticmethod
    def stack(parts):
        arrays = np.broadcast_arrays(*[np.asarray(p, dtype=float) for p in parts])
        return np.stack(arrays)


class _CasadiOps:
    casadi = True
    sin = staticmethod(ca.sin)
    cos = staticmethod(ca.cos)
    tan = staticmethod(ca.tan)
    sqrt = staticmethod(ca.sqrt)
    exp = staticmethod(ca.exp)
    log = staticmethod(ca.log)
    fmin = staticmethod(ca.fmin)
    fmax = staticmethod(ca.fmax)
    logic_and = staticmethod(ca.logic_and)

    @staticmethod
    def if_else(cond, a, b):
        return ca.if_else(cond, a, b)

    @staticmethod
    def stack(parts):
        return ca.vertcat(*parts)


NUMPY = _NumpyOps()
CASADI = _CasadiOps()


def ops_for(*values: object):
    """Operation set (NumPy or CasADi) matching the kind of ``values``."""
    return CASADI if is_casadi(*values) else NUMPY


def casadi_like(value: ca.DM | float, *refs: object) -> ca.DM | ca.SX | ca.MX:
    """Convert a numeric CasADi value to the symbolic kind of ``refs`` (MX > SX > DM)."""
    if any(isinstance(r, ca.MX) for r in refs):
        return ca.MX(value)
    if any(isinstance(r, ca.SX) for r in refs):
        return ca.SX(value)
    return ca.DM(value)


def shown(value: object, limit: int = 60) -> str:
    """``repr(value)`` cut to about ``limit`` characters, for one-line error messages."""
    text = repr(value)
    return text if len(text) <= limit else f"{text[: limit - 15]}... ({len(text)} characters)"


def check_real(where: str, name: str, value: object, rule: str = "any") -> float:
    """Validate one scalar parameter; ``rule`` is ``"any"``, ``">0"`` or ``">=0"``.

    Raises ``ValueError("<where>.<name> must ... (got ...)")``, one line naming the field.
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{where}.{name} must be a number (got {shown(value)})")
    x = float(value)
    if not math.isfinite(x):
        raise ValueError(f"{where}.{name} must be finite (got {shown(value)})")
    if rule == ">0" and not x > 0:
        raise ValueError(f"{where}.{name} must be > 0 (got {shown(value)})")
    if rule == ">=0" and not x >= 0:
        raise ValueError(f"{where}.{name} must be >= 0 (got {shown(value)})")
    return x
