"""The SPH formulation: which volume element the equations of motion are built on
(`physics.formulation`).

density_entropy (the default; density.py, forces.py): the volume m_i / rho_i of the mass sum,
    rho_i = sum_j m_j W(r_ij, h_i),   P_i = A_i rho_i^gamma.
At a contact between gases of different density at equal pressure rho is smooth across the
kernel while A jumps, so P = A rho^gamma has a blip there: a spurious surface tension that rounds a
dense region at rest and stirs the gas around it, at any resolution (Agertz et al. 2007; Saitoh &
Makino 2013, ApJ 768, 44; Hopkins 2013).

pressure_entropy (Hopkins 2013, MNRAS 428, 2840, Sec. 2-3; the density-independent SPH of Saitoh &
Makino 2013 written for the entropy): the particle weight x_i = m_i A_i^(1/gamma) instead of m_i,
so that the smoothed quantity is the pressure, which is continuous at a contact:
    y_i = P_i^(1/gamma) = sum_j m_j A_j^(1/gamma) W(r_ij, h_i)              (Hopkins 2013 eq. 19)
    rho_i = y_i / A_i^(1/gamma)     (P_i = A_i rho_i^gamma: the volume x_i / y_i of the Lagrangian)
The equation of motion follows from the Lagrangian L = sum_i m_i v_i^2 / 2 - sum_i E_i with
E_i = x_i y_i^(gamma-1) / (gamma - 1) (the thermal energy of volume x_i / y_i at pressure y_i^gamma):
    dv_i/dt = -sum_j m_j (A_i A_j)^(1/gamma) [ f_ij P_i / y_i^2 grad_i W(r_ij, h_i)
                                              + f_ji P_j / y_j^2 grad_i W(r_ij, h_j) ]   (eq. 21)
            = -sum_j m_j [ (a_j - G_i / m_j) / a_i P_i / rho_i^2 grad_i W(r_ij, h_i)
                         + (a_i - G_j / m_i) / a_j P_j / rho_j^2 grad_i W(r_ij, h_j) ],
with a_i = A_i^(1/gamma) and the grad-h terms
    f_ij = 1 - G_i / x_j,   G_i = h_i / (d n_i Omega_i) dy_i/dh_i,
    n_i = sum_j W(r_ij, h_i),   Omega_i = 1 + h_i / (d n_i) dn_i/dh_i              (eq. 22)
where h is set, as Hopkins does, by the number density: n_i(h_i) = (eta / h_i)^d (density.py
solves it in place of rho_i(h_i) = m_i (eta / h_i)^d, the same constraint for equal masses; on a
lattice of equal spacing and unequal masses it keeps h uniform across a contact). With a fixed h
(uniform or per particle) G_i = 0. The pairwise forces are antisymmetric (momentum exact) and
dE/dt = 0 in the time-continuous limit without dissipation; the entropy A is then conserved exactly
(dA/dt = 0), and on a lattice of equal spacing a contact at equal pressure has x_j, y_i and P_i
exactly uniform: it is in equilibrium.

Dissipation (artificial viscosity and conductivity, with their existing forms and switches) gives
each particle a heating rate du_i/dt. Since E depends on A_i also through the neighbours' y_k, the
entropy rate that adds exactly m_i du_i/dt to the total energy is
    dA_i/dt = m_i du_i/dt / (dE/dA_i),
    dE/dA_i = (m_i / gamma) A_i^(1/gamma - 1) [ y_i^(gamma-1) / (gamma - 1) + sum_k x_k y_k^(gamma-2) W(r_ik, h_k) ]
(the sum includes k = i); where A is uniform over the kernel it is the usual
dA_i/dt = (gamma - 1) / rho_i^(gamma-1) du_i/dt (Springel & Hernquist 2002). So the total energy stays
exact in the time-continuous limit with dissipation too.

The sound speed is c_i = sqrt(gamma P_i / rho_i) and the viscosity and conductivity read rho_i and
P_i of the formulation; the switches' velocity gradients keep the mass-weighted estimates. The
state's `density` and `pressure` hold rho_i and P_i, so output and the energy diagnostic
(E_th = sum m_i A_i rho_i^(gamma-1) / (gamma - 1) = sum E_i) need nothing else.

Shocks: y_i is continuous where P is, but a shock raises A of the shocked particles while the
weights x_j = m_j A_j^(1/gamma) of the unshocked ones in the same kernel stay low. GIZMO's PSPH
(Hopkins 2015, MNRAS 450, 53) pairs the formulation with a viscosity switch that acts at shocks only
(here `switch = "cullen_dehnen"`, as the shipped tubes use) and an artificial conductivity
(`[physics.conductivity]`); both keep their forms here. No further treatment at shocks is
implemented: on the strong shocks of Toro 3-5 the formulation is 24-59 % worse in L1(rho) than
density-entropy, and the conductivity does not recover it (validation/RESULTS.md).

Not combined with `smoothing.gradient = "integral"` (the energy-consistent correction there is
derived for the mass-sum density).
"""

import functools

import warp as wp

from ..precision import scalar_type
from ..schema import ConfigError
from ..state import Field
from .terms import Term

FORMULATIONS = ("density_entropy", "pressure_entropy")
FORMULATION_DOC = ("density_entropy: volume m / rho of the mass sum, P = A rho^gamma (Springel & Hernquist 2002); "
                   "pressure_entropy: the pressure smoothed with weights m A^(1/gamma) and its Lagrangian equation "
                   "of motion with grad-h terms (Hopkins 2013): no surface tension at contacts")


def _key(table):
    if table is None or table.formulation == "density_entropy":
        return None
    return table.formulation


def _check(table, initial):
    # The entropies are the weights: each must be positive (a cold particle has no volume).
    if (initial.entropies <= 0).any() and initial.pressures is None and initial.internal_energies is None:
        raise ConfigError("physics.formulation", table.formulation,
                          "needs a positive entropy on every particle (its weight m A^(1/gamma))")


TERM = Term(
    name="formulation",
    table="physics",
    key=_key,
    fields=(
        Field("entropy_weight", "scalar", "pressure-entropy: a = A^(1/gamma), the weight x = m a per unit mass "
              "[(pressure / density^gamma)^(1/gamma)]", saved=False, neighbours="forces"),
        Field("pressure_grad_h", "scalar", "pressure-entropy: the grad-h term G = h dy/dh / (d n Omega) of "
              "f_ij = 1 - G_i / x_j (zero with fixed h) [mass pressure^(1/gamma) / density]", saved=False,
              neighbours="forces"),
    ),
    labels=lambda key: [f"{key}_formulation"],
    check=_check,
    reads_of_neighbours=(("entropy", "density"),),
)


@functools.cache
def pressure_entropy_functions(precision: str):
    """wp.funcs weight(A, gamma) -> A^(1/gamma) and pair_factor(a_i, a_j, G_i, m_j) -> (a_j - G_i / m_j) / a_i,
    the factor of P_i / rho_i^2 grad_i W(r_ij, h_i) in the pair force (f_ij x_j / (m_j a_i))."""
    scalar = scalar_type(precision)
    one = scalar(1.0)

    @wp.func
    def weight(entropy: scalar, gamma: scalar):
        return wp.pow(entropy, one / gamma)

    @wp.func
    def pair_factor(a_i: scalar, a_j: scalar, g_i: scalar, m_j: scalar):
        return (a_j - g_i / m_j) / a_i

    return weight, pair_factor
