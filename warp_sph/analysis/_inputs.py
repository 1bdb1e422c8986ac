"""Input checks shared by the analytic solutions: a ValueError that names the quantity."""

import math


def real_number(value, name: str) -> float:
    """`value` as a finite float, or ValueError naming `name`."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number, got {value!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {v!r}")
    return v
