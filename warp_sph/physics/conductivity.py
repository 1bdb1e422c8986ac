"""Artificial conductivity of thermal energy at contact discontinuities (Price 2008, JCP 227, 10040).

    du_i/dt = sum_j m_j alpha_u v_sig,u (u_i - u_j) / rho_ij grad_i W_ij(mean) . r_hat,
    u_i = P_i / ((gamma - 1) rho_i), with the signal velocity (`signal`)
    pressure: v_sig,u = sqrt(|P_i - P_j| / rho_ij)   (Price 2008: drives a contact to pressure balance)
    velocity: v_sig,u = |v_ij . r_hat|             (Wadsley et al. 2008; Price et al. 2018, Phantom)
The pressure signal diffuses heat down any pressure gradient, so it heats and cools gas held in
hydrostatic equilibrium by gravity; the velocity signal is zero in gas at rest (the atmosphere and
Rayleigh-Taylor stay in equilibrium) and acts where the flow shears or converges, as across the
Kelvin-Helmholtz interface, where the pressure is uniform and the pressure signal is zero.

Switch (`switch = "laplacian"`; Price 2008, Sec. 4.2; the form of SPHENIX, Borrow et al. 2022):
alpha_u becomes per particle, raised where u has curvature on the kernel scale (a contact) and
decaying elsewhere,
    d alpha_u,i/dt = beta h_i |lap u|_i / sqrt(u_i) - (alpha_u,i - alpha_min) decay v_sig,i / h_i,
    lap u_i = 2 sum_j m_j / rho_j (u_i - u_j) (dW/dr)(r_ij, h_i) / r_ij   (Brookshaw 1985),
kept within [alpha_min, alpha] by the integrator; a pair uses alpha_ij = (alpha_u,i + alpha_u,j) / 2.
With a time-dependent viscosity alpha (Morris-Monaghan, Cullen-Dehnen) the pair's alpha_ij is cut by
max(0, 1 - max(alpha_i, alpha_j) / alpha_max) of the viscosity (SPHENIX's limiter, made pairwise so
that it stays antisymmetric): shocks, where u also jumps, are left to the viscosity, so conduction
does not spread heat ahead of them.

applied through the entropy: dA_i/dt = (gamma - 1) / rho_i^(gamma-1) du_i/dt. It is pairwise
antisymmetric, so it conserves total thermal energy. The `[physics.conductivity]` table's presence
enables it; sweep 1 stores u_i (`specific_energy`), sweep 2 sums the pair term (and the Laplacian
of u that drives the switch, read by the next step).
"""

import functools
from dataclasses import dataclass
from types import SimpleNamespace

import warp as wp
from pydantic import model_validator

from ..precision import scalar_type
from ..schema import Table, at_least, invalid, option, positive
from ..state import Field, Integrated
from .terms import Term

SIGNALS = ("pressure", "velocity")
SWITCHES = ("none", "laplacian")


class ConductivityConfig(Table):
    """[physics.conductivity]: artificial conductivity; the table's presence enables it."""

    alpha: float = option(1.0, "alpha_u of Price (2008): strength of the thermal-energy diffusion; with a switch, "
                          "its maximum", check=positive)
    signal: str = option("pressure", "signal velocity: pressure, sqrt(|P_i - P_j| / rho_ij) (Price 2008); velocity, "
                         "|v_ij . r_hat| (Price et al. 2018): zero in gas at rest, so hydrostatic gas stays in "
                         "equilibrium", choices=SIGNALS)
    switch: str = option("none", "none: constant alpha; laplacian: per-particle alpha_u in [alpha_min, alpha] raised "
                         "by h |lap u| / sqrt(u) (Price 2008; SPHENIX, Borrow et al. 2022), so that it acts at "
                         "contacts and decays elsewhere", choices=SWITCHES)
    alpha_min: float = option(0.0, "laplacian switch: floor of alpha_u", check=at_least(0.0))
    beta: float = option(1.0, "laplacian switch: strength of the source beta h |lap u| / sqrt(u)", check=positive)
    decay: float = option(1.0, "laplacian switch: alpha_u decays on the time scale h / (decay v_sig)",
                          check=positive)

    @model_validator(mode="after")
    def _floor_below_maximum(self):
        if self.switch != "none" and self.alpha_min > self.alpha:
            raise invalid("alpha_min", self.alpha_min, f"at most alpha = {self.alpha} (the switch's maximum)")
        return self


@dataclass(frozen=True)
class ConductivitySpec:
    """The compile-time choice of the conductivity (part of PhysicsSpec)."""

    signal: str = "pressure"
    switch: str = "none"

    @property
    def switched(self) -> bool:
        """alpha_u is per particle and integrated (conduction_alpha)."""
        return self.switch != "none"


def _labels(key: ConductivitySpec) -> list[str]:
    labels = ["artificial_conductivity" if key.signal == "pressure" else f"artificial_conductivity:{key.signal}"]
    if key.switched:
        labels.append(f"conductivity_switch:{key.switch}")
    return labels


TERM = Term(
    name="conductivity",
    table="physics.conductivity",
    key=lambda table: None if table is None else ConductivitySpec(table.signal, table.switch),
    fields=(
        Field("specific_energy", "scalar", "artificial conductivity: u = A rho^(gamma-1) / (gamma-1) [energy/mass]",
              neighbours="forces"),
        Field("conduction_alpha", "scalar", "conductivity switch: per-particle alpha_u [1]", persistent=True,
              rk2_start=True, neighbours="forces", when=lambda key: key.switched,
              integrated=Integrated(rate="conduction_alpha_rate", lower="conductivity.alpha_min",
                                    upper="conductivity.alpha"),
              initial=lambda table: table.alpha_min),
        Field("conduction_alpha_rate", "scalar", "conductivity switch: d alpha_u / dt [1/time]",
              when=lambda key: key.switched),
    ),
    table_type=ConductivityConfig,
    parameters=("alpha", "alpha_min", "beta", "decay"),
    labels=_labels,
    changes_entropy=True,
)


@functools.cache
def conductivity_functions(precision: str, signal: str = "pressure"):
    """wp.funcs specific_energy(P, rho, gamma) -> u and pair(alpha_ij, m_j, P_i, P_j, rho_i, rho_j, u_i, u_j,
    dW_i, dW_j, w) -> the pair's term of du_i/dt (w = v_ij . r_hat)."""
    if signal not in SIGNALS:
        raise ValueError(f"conductivity signal {signal!r} is unknown")
    pressure_signal = signal == "pressure"
    scalar = scalar_type(precision)
    one = scalar(1.0)
    half = scalar(0.5)

    @wp.func
    def specific_energy(p: scalar, rho: scalar, gamma: scalar):
        return p / ((gamma - one) * rho)

    @wp.func
    def pair(alpha_ij: scalar, m_j: scalar, p_i: scalar, p_j: scalar, rho_i: scalar, rho_j: scalar, u_i: scalar,
             u_j: scalar, dw_i: scalar, dw_j: scalar, w: scalar):
        rho_mean = half * (rho_i + rho_j)
        v_sig_u = wp.abs(w)
        if wp.static(pressure_signal):
            v_sig_u = wp.sqrt(wp.abs(p_i - p_j) / rho_mean)
        return m_j * alpha_ij * v_sig_u * (u_i - u_j) / rho_mean * half * (dw_i + dw_j)

    return specific_energy, pair


@functools.cache
def switch_functions(precision: str):
    """wp.funcs of the laplacian switch: laplacian_pair(m_j, rho_j, u_i, u_j, dW_i, r) -> the pair's term of
    lap u_i, alpha_rate(params, lap_u, alpha_u, u, v_sig, h) -> d alpha_u / dt, and viscous_cut(alpha_i,
    alpha_j, alpha_max) -> the pairwise limiter in viscous flow."""
    scalar = scalar_type(precision)
    params_type = TERM.parameters_type(0, precision)
    zero = scalar(0.0)
    one = scalar(1.0)
    two = scalar(2.0)

    @wp.func
    def laplacian_pair(m_j: scalar, rho_j: scalar, u_i: scalar, u_j: scalar, dw_i: scalar, r: scalar):
        return two * m_j / rho_j * (u_i - u_j) * dw_i / r

    @wp.func
    def alpha_rate(params: params_type, lap_u: scalar, alpha_u: scalar, u: scalar, v_sig: scalar, h: scalar):
        source = params.beta * h * wp.abs(lap_u) / wp.sqrt(wp.max(u, scalar(1.0e-30)))
        return source - (alpha_u - params.alpha_min) * params.decay * v_sig / h

    @wp.func
    def viscous_cut(alpha_i: scalar, alpha_j: scalar, alpha_max: scalar):
        if alpha_max <= zero:
            return one  # no viscosity to limit conduction by
        return wp.max(zero, one - wp.max(alpha_i, alpha_j) / alpha_max)

    return SimpleNamespace(laplacian_pair=laplacian_pair, alpha_rate=alpha_rate, viscous_cut=viscous_cut)
