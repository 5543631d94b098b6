"""Values in plain JSON types."""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np


def jsonable(value):
    """``value`` in plain JSON types; non-finite floats become null (e.g. a settling time never reached)."""
    if isinstance(value, Mapping):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple | np.ndarray):
        return [jsonable(v) for v in value]
    if isinstance(value, bool | np.bool_):
        return bool(value)
    if isinstance(value, int | np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        return float(value) if math.isfinite(value) else None
    return value
