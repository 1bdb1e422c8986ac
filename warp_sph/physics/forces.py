"""Sweep 2: momentum equation, viscous entropy generation and signal velocity (one pass).

    dv_i/dt = -sum_j m_j [ P_i/rho_i^2 grad_i W(r_ij, h_i) + P_j/rho_j^2 grad_i W(r_ij, h_j)
                           + Pi_ij grad_i W_ij(mean) ]
    dA_i/dt = 1/2 (gamma - 1) / rho_i^(gamma - 1) sum_j m_j Pi_ij v_ij . grad_i W_ij(mean)
with grad_i W_ij(mean) = (grad_i W(r_ij, h_i) + grad_i W(r_ij, h_j)) / 2.

For one h this is exactly dv_i/dt = -sum_j m_j (P_i/rho_i^2 + P_j/rho_j^2 + Pi_ij) grad_i W_ij of
Springel (2010, ARA&A 48, 391). With per-particle h the pressure term is written with each particle's
own kernel (Springel & Hernquist 2002 with f_i = 1): it is the form consistent with the density sum,
so the pairwise forces stay antisymmetric (momentum exact) and dE/dt = 0 without viscosity.
The signal velocity v_sig,i = max_j (c_i + c_j min(1, h_i / h_j) - 3 min(w_ij, 0)) (Monaghan 1997, with
the sparser neighbour's sound speed weighted by the h ratio) sets the time step. With adaptive h and
the solver's local reach each particle queries its own radius (smoothing_length.py: neighbour_h).
Artificial viscosity, its switches and its reconstruction (viscosity.py) and artificial conductivity
and its switch (conductivity.py) are compiled in only when enabled; their pair terms are the wp.funcs
of their modules. With
adaptive h the pressure terms carry the grad-h factors: P_i / (Omega_i rho_i^2) (Springel &
Hernquist 2002; Price 2012), which keeps energy conservation exact in the time-continuous limit.
With `smoothing.gradient = "integral"` the pressure terms use the integral-approximation gradients
C_i (r_j - r_i) W instead, and the entropy takes up the difference of the two compression rates
(gradient.py).
With `physics.formulation = "pressure_entropy"` (formulation.py, Hopkins 2013 eq. 21) the pressure
terms become (a_j - G_i / m_j) / a_i P_i / rho_i^2 grad_i W(h_i) + (a_i - G_j / m_i) / a_j P_j / rho_j^2
grad_i W(h_j), a = A^(1/gamma), and the heating enters as dA_i/dt = m_i du_i/dt / (dE/dA_i), whose
sum over the neighbours k of x_k y_k^(gamma-2) W(r_ik, h_k) this sweep adds up.
The kernel takes the grid, the parameters (`params.<term>.<key>`) and the state's arrays as one struct,
`fields.core.<field>` and `fields.<term>.<field>` (physics/spec.py sweep_arrays_type, derived from the
Field declarations). Ghosts (slots >= params.core.owned_count, other processes' particles) are
neighbours j only; their threads return at once.
"""

import functools

import warp as wp

from ..neighbours import grid_point_function
from ..precision import scalar_type, tensor_type, vector_type
from ..smoothing import get_smoothing_kernel
from ..space import space_functions
from .conductivity import conductivity_functions, switch_functions
from .formulation import pressure_entropy_functions
from .gradient import integral_gradient_functions
from .spec import PhysicsSpec, physics_parameters_type, sweep_arrays_type
from .viscosity import reconstruction_functions, viscosity_functions


@functools.cache
def force_kernel(spec: PhysicsSpec):
    scalar = scalar_type(spec.precision)
    vec = vector_type(spec.dimension, spec.precision)
    params_type = physics_parameters_type(spec.dimension, spec.precision)
    arrays_type = sweep_arrays_type(spec.dimension, spec.precision)
    smoothing = get_smoothing_kernel(spec.smoothing_kernel)
    kernel_value, kernel_derivative = smoothing.warp_functions(spec.dimension, spec.precision)
    displacement, _ = space_functions(spec.dimension, spec.precision, spec.periodic)
    grid_point = grid_point_function(spec.dimension, spec.precision)
    support = scalar(smoothing.support)
    zero = scalar(0.0)
    one = scalar(1.0)
    half = scalar(0.5)
    three = scalar(3.0)
    # The compile-time choices (wp.static below drops what they switch off) and the terms' wp.funcs.
    viscous = spec.viscosity is not None
    adaptive = spec.adaptive_h
    balsara = viscous and spec.viscosity.balsara
    time_dependent = viscous and spec.viscosity.time_dependent_alpha
    # Cullen-Dehnen: the density sweep sets alpha_local and the rate; a pair uses max(alpha, alpha_local).
    cullen_dehnen = viscous and spec.viscosity.cullen_dehnen
    reconstruction = viscous and spec.viscosity.reconstruction
    conductivity = spec.conductivity is not None
    conduction_switch = conductivity and spec.conductivity.switched
    # The conductivity switch's limiter reads the viscosity's per-particle alpha (SPHENIX).
    conduction_viscous_cut = conduction_switch and time_dependent
    entropy_changes = spec.entropy_changes
    single_h = spec.single_h
    viscosity = viscosity_functions(spec.viscosity, spec.precision) if viscous else None
    conduction_pair = conductivity_functions(spec.precision, spec.conductivity.signal)[1] if conductivity else None
    switch = switch_functions(spec.precision) if conduction_switch else None
    slopes = reconstruction_functions(spec.dimension, spec.precision) if reconstruction else None
    tensor = tensor_type(spec.dimension, spec.precision)
    inverse_dim = scalar(1.0 / spec.dimension)
    integral = spec.integral_gradient
    ia = integral_gradient_functions(spec.dimension, spec.precision)
    # Pressure-entropy (formulation.py): Hopkins' pair factors with their own grad-h terms G_i instead
    # of 1 / Omega_i, and the energy-exact conversion of the heating into dA/dt.
    pe = spec.pressure_entropy
    pe_factor = pressure_entropy_functions(spec.precision)[1] if pe else None
    grad_h_omega = adaptive and not pe

    @wp.kernel(module="unique", enable_backward=False)
    def compute_forces(
        grid: wp.uint64,
        params: params_type,
        fields: arrays_type,
    ):
        i = wp.hash_grid_point_id(grid, wp.tid())
        core = fields.core
        if wp.static(spec.viscosity is not None):
            visc = fields.viscosity
        if wp.static(spec.conductivity is not None):
            cond = fields.conductivity
        if wp.static(spec.adaptive_h):
            grad_h = fields.adaptive_h
        if wp.static(spec.integral_gradient):
            ia_arrays = fields.integral_gradient
        if wp.static(pe):
            form = fields.formulation
        if i >= params.core.owned_count:
            return  # a ghost: its owner computes it
        x_i = core.position[i]
        v_i = core.velocity[i]
        h_i = core.smoothing_length[i]
        rho_i = core.density[i]
        c_i = core.sound_speed[i]
        p_over_rho2_i = core.pressure[i] / (rho_i * rho_i)
        # The IA pairs take P / rho^2 without the grad-h factor (gradient.py).
        p_over_rho2_ia_i = p_over_rho2_i
        if wp.static(grad_h_omega):
            p_over_rho2_i = p_over_rho2_i / grad_h.omega[i]
        a_i = one
        grad_h_i = zero
        m_i = one
        energy_weight = zero
        if wp.static(pe):
            a_i = form.entropy_weight[i]
            grad_h_i = form.pressure_grad_h[i]
            m_i = core.mass[i]
            # dE/dA_i's sum over k (formulation.py): here its k = i term, x_i y_i^(gamma-2) W(0, h_i).
            if wp.static(entropy_changes):
                energy_weight = m_i * p_over_rho2_i / a_i * kernel_value(zero, h_i)
        accel = vec()
        ia_matrix_i = tensor()
        if wp.static(integral):
            ia_matrix_i = ia_arrays.gradient_matrix[i]
        compression_excess = zero
        heating = zero
        conduction = zero
        u_i = zero
        alpha_u_i = zero
        laplacian_u = zero
        if wp.static(conductivity):
            u_i = cond.specific_energy[i]
            alpha_u_i = params.conductivity.alpha
        if wp.static(conduction_switch):
            alpha_u_i = cond.conduction_alpha[i]
        f_i = one
        alpha_i = zero
        if wp.static(viscous):
            alpha_i = params.viscosity.alpha
        if wp.static(balsara):
            f_i = viscosity.balsara_factor(visc.velocity_divergence[i], visc.velocity_curl[i], c_i, h_i)
        if wp.static(time_dependent):
            alpha_i = viscosity.particle_alpha(params.viscosity, visc.alpha, visc.alpha_local, i)
        v_sig_max = c_i
        grad_v_i = tensor()
        spacing_i = zero
        if wp.static(reconstruction):
            grad_v_i = visc.velocity_gradient[i]
            spacing_i = wp.pow(core.mass[i] / rho_i, inverse_dim) / h_i
        query_radius = params.core.query_radius
        if wp.static(adaptive):
            if params.core.local_reach != 0:
                query_radius = support * grad_h.neighbour_h[i] * params.core.grid_max_scale
        query = wp.hash_grid_query(
            grid, grid_point(x_i, params.core.grid_lower, params.core.grid_scale), query_radius
        )
        for j in query:
            if j != i:
                d = displacement(x_i, core.position[j], params.core.box_length)
                r2 = wp.dot(d, d)
                h_j = h_i
                reach = support * h_i
                if wp.static(not single_h):
                    h_j = core.smoothing_length[j]
                    reach = support * wp.max(h_i, h_j)
                # r == 0 (coincident particles) has no direction and zero kernel gradient.
                if r2 < reach * reach and r2 > zero:
                    r = wp.sqrt(r2)
                    unit = d / r
                    dw_i = kernel_derivative(r, h_i)
                    dw_j = dw_i
                    if wp.static(not single_h):
                        dw_j = kernel_derivative(r, h_j)
                    rho_j = core.density[j]
                    m_j = core.mass[j]
                    c_j = core.sound_speed[j]
                    w = wp.dot(v_i - core.velocity[j], unit)
                    p_over_rho2_j = core.pressure[j] / (rho_j * rho_j)
                    p_over_rho2_ia_j = p_over_rho2_j
                    if wp.static(grad_h_omega):
                        p_over_rho2_j = p_over_rho2_j / grad_h.omega[j]
                    scale = p_over_rho2_i * dw_i + p_over_rho2_j * dw_j
                    if wp.static(pe):
                        a_j = form.entropy_weight[j]
                        scale = (pe_factor(a_i, a_j, grad_h_i, m_j) * p_over_rho2_i * dw_i
                                 + pe_factor(a_j, a_i, form.pressure_grad_h[j], m_i) * p_over_rho2_j * dw_j)
                        if wp.static(entropy_changes):
                            w_j = kernel_value(r, h_j)
                            energy_weight += m_j * p_over_rho2_j / a_j * w_j
                    if wp.static(integral):
                        ia_matrix_j = ia_arrays.gradient_matrix[j]
                        if ia.usable(ia_matrix_i) and ia.usable(ia_matrix_j):
                            w_i = kernel_value(r, h_i)
                            w_j = w_i
                            if wp.static(not single_h):
                                w_j = kernel_value(r, h_j)
                            g_i = ia.pair_gradient(ia_matrix_i, d, w_i)
                            g_j = ia.pair_gradient(ia_matrix_j, d, w_j)
                            accel -= m_j * (p_over_rho2_ia_i * g_i + p_over_rho2_ia_j * g_j)
                            # IA's rate of compression of i less the density sum's (gradient.py).
                            compression_excess += m_j * (p_over_rho2_ia_i * wp.dot(v_i - core.velocity[j], g_i)
                                                         - p_over_rho2_i * dw_i * w)
                            scale = zero
                    approaching = wp.min(w, zero)
                    # A sparser neighbour's sound speed counts at h_i / h_j: its pressure, seen through
                    # its kernel, changes on its time scale h_j / c_j, not h_i / c_j (else a dense
                    # particle at a 1000:1 contact would step 1000x too finely).
                    c_j_signal = c_j
                    if wp.static(not single_h):
                        c_j_signal = c_j * wp.min(one, h_i / h_j)
                    v_sig_max = wp.max(v_sig_max, c_i + c_j_signal - three * approaching)
                    w_pair = w
                    if wp.static(reconstruction):
                        if w < zero:
                            # eta_crit of the pair is symmetric in i and j, so Pi_ij = Pi_ji (momentum exact).
                            eta_crit = half * (spacing_i + wp.pow(m_j / rho_j, inverse_dim) / h_j)
                            w_pair = wp.min(zero, slopes.approach(grad_v_i, visc.velocity_gradient[j],
                                                                  v_i - core.velocity[j], d, r, h_i, h_j, eta_crit))
                    if wp.static(viscous):
                        if w_pair < zero:
                            dw_mean = half * (dw_i + dw_j)
                            alpha_j = zero
                            if wp.static(time_dependent):
                                alpha_j = viscosity.particle_alpha(params.viscosity, visc.alpha, visc.alpha_local, j)
                            pi = viscosity.pair(params.viscosity, w_pair, r, half * (h_i + h_j), c_i, c_j, rho_i,
                                                rho_j, alpha_i, alpha_j)
                            if wp.static(balsara):
                                f_j = viscosity.balsara_factor(visc.velocity_divergence[j], visc.velocity_curl[j],
                                                               c_j, h_j)
                                pi = pi * half * (f_i + f_j)
                            scale += pi * dw_mean
                            heating += m_j * pi * w * dw_mean
                    if wp.static(conductivity):
                        u_j = cond.specific_energy[j]
                        alpha_u = alpha_u_i
                        if wp.static(conduction_switch):
                            alpha_u = half * (alpha_u_i + cond.conduction_alpha[j])
                            laplacian_u += switch.laplacian_pair(m_j, rho_j, u_i, u_j, dw_i, r)
                        if wp.static(conduction_viscous_cut):
                            alpha_j_cut = viscosity.particle_alpha(params.viscosity, visc.alpha, visc.alpha_local, j)
                            alpha_u = alpha_u * switch.viscous_cut(alpha_i, alpha_j_cut, params.viscosity.alpha)
                        conduction += conduction_pair(alpha_u, m_j, core.pressure[i], core.pressure[j], rho_i, rho_j,
                                                      u_i, u_j, dw_i, dw_j, w)
                    accel -= (m_j * scale) * unit
        core.acceleration[i] = accel
        core.signal_velocity[i] = v_sig_max
        if wp.static(entropy_changes):
            gamma = params.core.gamma
            rate = half * heating + conduction
            if wp.static(integral):
                rate += compression_excess
            if wp.static(pe):
                # dA_i/dt = m_i du_i/dt / (dE/dA_i): the heating adds exactly m_i du_i/dt to the energy.
                thermal = core.pressure[i] / ((gamma - one) * a_i * rho_i)
                core.entropy_rate[i] = gamma * core.entropy[i] / a_i * rate / (thermal + energy_weight)
            if wp.static(not pe):
                core.entropy_rate[i] = (gamma - one) / wp.pow(rho_i, gamma - one) * rate
        if wp.static(time_dependent and not cullen_dehnen):
            visc.alpha_rate[i] = viscosity.alpha_rate(params.viscosity, visc.velocity_divergence[i], alpha_i, f_i, c_i,
                                                      h_i)
        if wp.static(conduction_switch):
            cond.conduction_alpha_rate[i] = switch.alpha_rate(params.conductivity, laplacian_u, alpha_u_i, u_i,
                                                              v_sig_max, h_i)

    return compute_forces
