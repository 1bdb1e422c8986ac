"""Artificial conductivity of thermal energy at contact discontinuities (Price 2008, JCP 227, 10040).

    du_i/dt = sum_j m_j alpha_u v_sig,u (u_i - u_j) / rho_ij grad_i W_ij(mean) . r_hat,
    u_i = P_i / ((gamma - 1) rho_i), with the signal velocity (`signal`)
    pressure: v_sig,u = sqrt(|P_i - P_j| / rho_ij)   (Price 2008: drives a contact to pressure balance)
    velocity: v_sig,u = |v_ij . r_hat|             (Wadsley et al. 2008; Price et al. 2018, Phantom)
The pressure signal diffuses heat down any pressure gradient, so it heats and cools gas held in
hydrostatic equilibrium by gravity; the velocity signal is zero in gas at rest (the atmosphere and
Rayleigh-Taylor stay in equilibrium) and acts where the flow shears or converges, as across the
Kelvin-Helmholtz interface, where the pressure is uniform and the pressure signal is zero.

applied through the entropy: dA_i/dt = (gamma - 1) / rho_i^(gamma-1) du_i/dt. It is pairwise
antisymmetric, so it conserves total thermal energy. The `[physics.conductivity]` table's presence
enables it; sweep 1 stores u_i (`specific_energy`), sweep 2 sums the pair term.
"""

import functools
from dataclasses import dataclass

import warp as wp

from ..precision import scalar_type
from ..schema import Table, option, positive
from .terms import Field, Term

SIGNALS = ("pressure", "velocity")


class ConductivityConfig(Table):
    """[physics.conductivity]: artificial conductivity; the table's presence enables it."""

    alpha: float = option(1.0, "alpha_u of Price (2008): strength of the thermal-energy diffusion", check=positive)
    signal: str = option("pressure", "signal velocity: pressure, sqrt(|P_i - P_j| / rho_ij) (Price 2008); velocity, "
                         "|v_ij . r_hat| (Price et al. 2018): zero in gas at rest, so hydrostatic gas stays in "
                         "equilibrium", choices=SIGNALS)


@dataclass(frozen=True)
class ConductivitySpec:
    """The compile-time choice of the conductivity (part of PhysicsSpec)."""

    signal: str = "pressure"


def parameters_type(dimension: int, precision: str):
    """The wp.struct of the runtime parameters (the same for every dimension)."""
    return _parameters_type(precision)


@functools.cache
def _parameters_type(precision: str):
    scalar = scalar_type(precision)

    @wp.struct
    class ConductivityParameters:
        alpha: scalar

    return ConductivityParameters


TERM = Term(
    name="conductivity",
    table="physics.conductivity",
    key=lambda table: None if table is None else ConductivitySpec(table.signal),
    fields=(Field("specific_energy", "scalar",
                  "artificial conductivity: u = A rho^(gamma-1) / (gamma-1) [energy/mass]",
                  neighbours="forces"),),
    parameters_type=parameters_type,
    parameters=lambda table: {"alpha": table.alpha},
    labels=lambda key: ["artificial_conductivity" if key.signal == "pressure" else f"artificial_conductivity:{key.signal}"],
    changes_entropy=True,
)


@functools.cache
def conductivity_functions(precision: str, signal: str = "pressure"):
    """wp.funcs specific_energy(P, rho, gamma) -> u and pair(params, m_j, P_i, P_j, rho_i, rho_j, u_i, u_j,
    dW_i, dW_j, w) -> the pair's term of du_i/dt (w = v_ij . r_hat)."""
    if signal not in SIGNALS:
        raise ValueError(f"conductivity signal {signal!r} is unknown")
    pressure_signal = signal == "pressure"
    scalar = scalar_type(precision)
    params_type = _parameters_type(precision)
    one = scalar(1.0)
    half = scalar(0.5)

    @wp.func
    def specific_energy(p: scalar, rho: scalar, gamma: scalar):
        return p / ((gamma - one) * rho)

    @wp.func
    def pair(params: params_type, m_j: scalar, p_i: scalar, p_j: scalar, rho_i: scalar, rho_j: scalar, u_i: scalar,
             u_j: scalar, dw_i: scalar, dw_j: scalar, w: scalar):
        rho_mean = half * (rho_i + rho_j)
        v_sig_u = wp.abs(w)
        if wp.static(pressure_signal):
            v_sig_u = wp.sqrt(wp.abs(p_i - p_j) / rho_mean)
        return m_j * params.alpha * v_sig_u * (u_i - u_j) / rho_mean * half * (dw_i + dw_j)

    return specific_energy, pair
