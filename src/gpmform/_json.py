"""Strict JSON for gpmform's output files."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["finite_or_null"]


def finite_or_null(obj: Any) -> Any:
    """``obj`` with NumPy scalars as Python numbers and every non-finite float as None.

    The files stay strict JSON (``json.dump(..., allow_nan=False)``); an infinite value
    means there was nothing to measure (no keep-out, a single vehicle), NaN a failed one.
    """
    if isinstance(obj, dict):
        return {k: finite_or_null(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [finite_or_null(v) for v in obj]
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj
