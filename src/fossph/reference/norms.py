"""Error measures and observed orders of accuracy."""

from __future__ import annotations

import numpy as np


def observed_order(spacing, errors) -> float:
    """Least-squares slope of ``log(error)`` against ``log(spacing)``: the measured order."""
    spacing = np.asarray(spacing, dtype=float)
    errors = np.asarray(errors, dtype=float)
    if spacing.shape != errors.shape or spacing.size < 2:
        raise ValueError("need matching spacing and error arrays of at least 2 entries")
    if np.any(errors <= 0) or np.any(spacing <= 0):
        raise ValueError("spacings and errors must be positive to fit an order")
    return float(np.polyfit(np.log(spacing), np.log(errors), 1)[0])
