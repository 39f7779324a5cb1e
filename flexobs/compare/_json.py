"""JSON conversion of the comparison's records (shared by the tuning, the results and the run)."""

from __future__ import annotations

import math

import numpy as np


def _jsonable(value):
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None  # JSON has no inf or NaN: no filter, diverged, not measured
    if isinstance(value, (str, int, float, bool)) or value is None:
        return value
    if hasattr(value, "describe"):
        return _jsonable(value.describe())
    return repr(value)
