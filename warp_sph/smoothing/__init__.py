"""Smoothing kernels W(r, h) ("smoothing" so that nobody confuses them with @wp.kernel).

A smoothing kernel is a compile-time choice: `get_smoothing_kernel(name)` returns a description whose
`warp_functions(dimension, precision)` builds the specialised `wp.func`s W(r, h) and dW/dr(r, h).

Each kernel module spells its polynomial out as its own wp.func rather than sharing a generic
polynomial loop over coefficient tuples: a `wp.static` that indexes a tuple with a loop variable is
resolved after Warp hashes the function, so two kernels would share one cache entry.
"""

from __future__ import annotations

from .base import SmoothingKernel
from .cubic_spline import CUBIC_SPLINE
from .quartic_spline import QUARTIC_SPLINE
from .quintic_spline import QUINTIC_SPLINE
from .wendland_c2 import WENDLAND_C2
from .wendland_c4 import WENDLAND_C4
from .wendland_c6 import WENDLAND_C6

SMOOTHING_KERNELS: dict[str, SmoothingKernel] = {
    k.name: k for k in (CUBIC_SPLINE, QUARTIC_SPLINE, QUINTIC_SPLINE, WENDLAND_C2, WENDLAND_C4, WENDLAND_C6)
}


def get_smoothing_kernel(name: str) -> SmoothingKernel:
    try:
        return SMOOTHING_KERNELS[name]
    except KeyError:
        allowed = ", ".join(repr(k) for k in SMOOTHING_KERNELS)
        raise ValueError(f"smoothing kernel {name!r} is unknown: must be one of {allowed}") from None


__all__ = ["SMOOTHING_KERNELS", "SmoothingKernel", "get_smoothing_kernel"]
