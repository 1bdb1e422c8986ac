"""Ideal-gas equation of state in the entropy formulation (Springel & Hernquist 2002; Springel 2010).

    P = A rho^gamma,   c = sqrt(gamma P / rho),   u = P / ((gamma - 1) rho) = A rho^(gamma-1) / (gamma - 1)

with A the entropic function each particle carries. The `[eos]` table sets gamma.
"""

import functools

import warp as wp

from ..precision import scalar_type
from ..schema import Table, greater_than, option


class EosConfig(Table):
    """[eos]: equation of state."""

    gamma: float = option(5.0 / 3.0, "adiabatic index of the ideal gas", check=greater_than(1.0))


@functools.cache
def eos_functions(precision: str):
    """wp.funcs pressure(A, rho, gamma) and sound_speed(P, rho, gamma)."""
    scalar = scalar_type(precision)

    @wp.func
    def pressure(entropy: scalar, rho: scalar, gamma: scalar):
        return entropy * wp.pow(rho, gamma)

    @wp.func
    def sound_speed(p: scalar, rho: scalar, gamma: scalar):
        return wp.sqrt(gamma * p / rho)

    return pressure, sound_speed
