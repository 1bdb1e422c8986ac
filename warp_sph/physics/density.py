"""Sweep 1: density by summation and the equation of state (fused: one pass over the neighbours).

    rho_i = sum_j m_j W(|r_i - r_j|, h_i)                      (self term included)
    P_i   = A_i rho_i^gamma,   c_i = sqrt(gamma P_i / rho_i)   (entropy formulation)
Springel & Hernquist (2002, MNRAS 333, 649); Springel (2010, ARA&A 48, 391).

Adaptive h (Springel & Hernquist 2002; Price 2012, JCP 231, 759; smoothing_length.py): h_i solves
    rho_i(h_i) = m_i (eta / h_i)^d
by Newton-Raphson inside a bisection bracket, starting from the previous h, to a relative
tolerance; then Omega_i = 1 + h_i / (d rho_i) sum_j m_j dW(r_ij, h_i)/dh enters the forces.
h is capped at `params.core.h_max` (the neighbour grid's reach); the solver enlarges the grid between
batches when particles approach the cap (see solver.py).

With `physics.formulation = "pressure_entropy"` (formulation.py, Hopkins 2013) the same pass also
sums y_i = sum_j m_j A_j^(1/gamma) W(r_ij, h_i) and stores P_i = y_i^gamma, rho_i = y_i / A_i^(1/gamma),
a_i = A_i^(1/gamma) and the grad-h term G_i = h_i dy_i/dh_i / (d n_i Omega_i); adaptive h then solves the
number density's n_i(h_i) = (eta / h_i)^d, n_i = sum_j W(r_ij, h_i), and Omega_i is its grad-h factor.

Viscosity switches need the velocity gradients, estimated in the same pass (Monaghan 1992):
    (div v)_i = -1/rho_i sum_j m_j v_ij . grad_i W_ij,   (curl v)_i = -1/rho_i sum_j m_j v_ij x grad_i W_ij
The Cullen-Dehnen switch instead sums the matrices of its linearly exact gradients of v and of the
previous acceleration (viscosity.py) and sets alpha_local,i and d alpha_i/dt here, from the converged h;
the viscosity's reconstruction stores the same gradient of v for the force sweep.
Threads run in hash-grid cell order so that neighbouring threads read neighbouring memory. On
several processes the grid also holds ghosts (slots >= params.core.owned_count, see state.py):
they are neighbours j only, and their threads return at once.
The kernel takes the grid, the parameters, the state's arrays as one struct (`fields.core.<field>`,
`fields.<term>.<field>`: physics/spec.py sweep_arrays_type) and the h-solve's status counters.
"""

import functools

import warp as wp

from ..neighbours import grid_point_function
from ..precision import scalar_type, vector_type
from ..smoothing import get_smoothing_kernel
from ..space import space_functions
from .conductivity import conductivity_functions
from .gradient import integral_gradient_functions
from .eos import eos_functions
from .formulation import pressure_entropy_functions
from .smoothing_length import AT_CAP, UNCONVERGED, eta_power_function
from .viscosity import cullen_dehnen_functions, reconstruction_functions, viscosity_functions
from .spec import PhysicsSpec, physics_parameters_type, sweep_arrays_type


@functools.cache
def density_kernel(spec: PhysicsSpec):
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
    half = scalar(0.5)
    one = scalar(1.0)
    dim = scalar(spec.dimension)
    adaptive = spec.adaptive_h
    cullen_dehnen = spec.viscosity is not None and spec.viscosity.cullen_dehnen
    reconstruction = spec.viscosity is not None and spec.viscosity.reconstruction
    # The linearly exact velocity gradient (Cullen-Dehnen's trigger, the reconstruction's slopes).
    corrected = spec.viscosity is not None and spec.viscosity.corrected_gradients
    raised_alpha = viscosity_functions(spec.viscosity, spec.precision).raised_alpha if cullen_dehnen else None
    # The standard SPH estimates of div v and |curl v|, unless the corrected gradient gives them.
    gradients = spec.velocity_gradients and not corrected
    cd = cullen_dehnen_functions(spec.dimension, spec.precision) if corrected else None
    flatten = reconstruction_functions(spec.dimension, spec.precision).flatten if reconstruction else None
    matrix = cd.matrix if corrected else wp.types.matrix(shape=(1, 1), dtype=scalar)  # unused placeholder
    conductivity = spec.conductivity is not None
    grad3 = wp.types.vector(3, scalar)
    dimension = spec.dimension
    eos_pressure, eos_sound_speed = eos_functions(spec.precision)
    specific_energy_of = conductivity_functions(spec.precision)[0] if conductivity else None
    eta_power = eta_power_function(spec.dimension, spec.precision)
    integral = spec.integral_gradient
    ia = integral_gradient_functions(spec.dimension, spec.precision)
    # Pressure-entropy (formulation.py): y = sum_j m_j A_j^(1/gamma) W smoothed, h from the number density.
    pe = spec.pressure_entropy
    pe_weight = pressure_entropy_functions(spec.precision)[0] if pe else None

    @wp.func
    def curl_term(v: vec, d: vec):
        """v x d, as a 3-vector (z only in 2D, zero in 1D)."""
        c = grad3(zero, zero, zero)
        if wp.static(dimension == 2):
            c[2] = v[0] * d[1] - v[1] * d[0]
        if wp.static(dimension == 3):
            c[0] = v[1] * d[2] - v[2] * d[1]
            c[1] = v[2] * d[0] - v[0] * d[2]
            c[2] = v[0] * d[1] - v[1] * d[0]
        return c

    @wp.kernel(module="unique", enable_backward=False)
    def compute_density(
        grid: wp.uint64,
        params: params_type,
        fields: arrays_type,
        h_status: wp.array(dtype=wp.int32),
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
        v_i = vec()
        if wp.static(gradients or corrected):
            v_i = core.velocity[i]
        a_i = vec()
        if wp.static(cullen_dehnen):
            a_i = visc.previous_acceleration[i]
        div_sum = scalar(0.0)
        curl_sum = grad3(zero, zero, zero)
        c_sum = matrix()
        dv_sum = matrix()
        da_sum = matrix()
        tau_sum = ia.matrix()
        p_i = grid_point(x_i, params.core.grid_lower, params.core.grid_scale)
        h = scalar(core.smoothing_length[i])
        rho = scalar(0.0)
        y_sum = scalar(0.0)
        dy_dh = scalar(0.0)
        count = scalar(0.0)
        dcount_dh = scalar(0.0)
        if wp.static(adaptive):
            m_i = core.mass[i]
            h = wp.min(h, params.core.h_max)
            # Dynamic (mutable) loop variables must be declared with a constructor in Warp.
            h_lo = scalar(0.0)
            h_hi = scalar(params.core.h_max)
            drho_dh = scalar(0.0)
            converged = bool(False)
            for iteration in range(params.adaptive_h.max_iterations):
                rho = zero
                drho_dh = zero
                if wp.static(pe):
                    y_sum = zero
                    dy_dh = zero
                    count = zero
                    dcount_dh = zero
                div_sum = zero
                curl_sum = grad3(zero, zero, zero)
                if wp.static(corrected):
                    c_sum = matrix()
                    dv_sum = matrix()
                    da_sum = matrix()
                if wp.static(integral):
                    tau_sum = ia.matrix()
                reach = support * h
                query = wp.hash_grid_query(grid, p_i, reach * params.core.grid_max_scale)
                for j in query:
                    d = displacement(x_i, core.position[j], params.core.box_length)
                    r2 = wp.dot(d, d)
                    if r2 < reach * reach:
                        r = wp.sqrt(r2)
                        w = kernel_value(r, h)
                        dw = kernel_derivative(r, h)
                        rho += core.mass[j] * w
                        drho_dh -= core.mass[j] * (dim * w + r * dw) / h
                        if wp.static(pe):
                            x_j = core.mass[j] * pe_weight(core.entropy[j], params.core.gamma)
                            y_sum += x_j * w
                            dy_dh -= x_j * (dim * w + r * dw) / h
                            count += w
                            dcount_dh -= (dim * w + r * dw) / h
                        if wp.static(integral):
                            tau_sum += ia.moment(d, core.mass[j] * w)
                        if wp.static(gradients):
                            if r > zero:
                                v_ij = v_i - core.velocity[j]
                                scale = core.mass[j] * dw / r
                                div_sum += scale * wp.dot(v_ij, d)
                                curl_sum += scale * curl_term(v_ij, d)
                        if wp.static(corrected):
                            if r > zero:
                                grad_w = d * (core.mass[j] * dw / r)
                                c_sum += wp.outer(-d, grad_w)
                                dv_sum += wp.outer(core.velocity[j] - v_i, grad_w)
                                if wp.static(cullen_dehnen):
                                    da_sum += wp.outer(visc.previous_acceleration[j] - a_i, grad_w)
                # The h constraint: rho(h) = m_i (eta / h)^d; with pressure-entropy the number density's
                # n(h) = (eta / h)^d (Hopkins 2013), the same for equal masses.
                psi = rho
                dpsi_dh = drho_dh
                m_target = m_i
                if wp.static(pe):
                    psi = count
                    dpsi_dh = dcount_dh
                    m_target = one
                target = m_target * eta_power(params.adaptive_h.eta / h)
                mismatch = psi - target
                if wp.abs(mismatch) <= params.adaptive_h.tolerance * target:
                    converged = True
                    break
                # rho - target grows with h: a positive mismatch means h is too large.
                if mismatch > zero:
                    h_hi = h
                else:
                    h_lo = h
                if iteration + 1 < params.adaptive_h.max_iterations:
                    slope = dpsi_dh + dim * target / h
                    h_next = h - mismatch / slope
                    if not (h_next > h_lo and h_next < h_hi):
                        h_next = half * (h_lo + h_hi)
                    h = h_next
            if not converged:
                if h >= params.core.h_max * scalar(0.999):
                    wp.atomic_add(h_status, AT_CAP, 1)
                else:
                    wp.atomic_add(h_status, UNCONVERGED, 1)
            core.smoothing_length[i] = h
            grad_h.neighbour_h[i] = h  # the reach sweep raises it to the largest h_j that reaches i
            om = one
            if wp.static(pe):
                om = one + h / (dim * count) * dcount_dh
            if wp.static(not pe):
                om = one + h / (dim * rho) * drho_dh
            pinned = not converged and h >= params.core.h_max * scalar(0.999)
            if pinned:
                # h is pinned at the cap and no longer a function of rho: no grad-h term.
                om = one
            grad_h.omega[i] = wp.max(om, scalar(0.1))
            if wp.static(pe):
                g_term = h * dy_dh / (dim * count * wp.max(om, scalar(0.1)))
                if pinned:
                    g_term = zero
                form.pressure_grad_h[i] = g_term
        else:
            reach = support * h
            reach2 = reach * reach
            query = wp.hash_grid_query(grid, p_i, params.core.query_radius)
            for j in query:
                d = displacement(x_i, core.position[j], params.core.box_length)
                r2 = wp.dot(d, d)
                # Most candidates from the query's cells lie outside the support: test r^2 first.
                if r2 < reach2:
                    r = wp.sqrt(r2)
                    w = kernel_value(r, h)
                    rho += core.mass[j] * w
                    if wp.static(pe):
                        y_sum += core.mass[j] * pe_weight(core.entropy[j], params.core.gamma) * w
                    if wp.static(integral):
                        tau_sum += ia.moment(d, core.mass[j] * w)
                    if wp.static(gradients):
                        if r > zero:
                            v_ij = v_i - core.velocity[j]
                            scale = core.mass[j] * kernel_derivative(r, h) / r
                            div_sum += scale * wp.dot(v_ij, d)
                            curl_sum += scale * curl_term(v_ij, d)
                    if wp.static(corrected):
                        if r > zero:
                            grad_w = d * (core.mass[j] * kernel_derivative(r, h) / r)
                            c_sum += wp.outer(-d, grad_w)
                            dv_sum += wp.outer(core.velocity[j] - v_i, grad_w)
                            if wp.static(cullen_dehnen):
                                da_sum += wp.outer(visc.previous_acceleration[j] - a_i, grad_w)
        if wp.static(gradients):
            visc.velocity_divergence[i] = -div_sum / rho
            visc.velocity_curl[i] = wp.length(curl_sum) / rho
        if wp.static(integral):
            ia_arrays.gradient_matrix[i] = ia.store(tau_sum, rho, h)
        p = eos_pressure(core.entropy[i], rho, params.core.gamma)
        # The state's density: the mass sum, or with pressure-entropy the formulation's y / A^(1/gamma).
        rho_state = rho
        if wp.static(pe):
            weight_i = pe_weight(core.entropy[i], params.core.gamma)
            form.entropy_weight[i] = weight_i
            p = wp.pow(y_sum, params.core.gamma)
            rho_state = y_sum / weight_i
            if wp.static(not adaptive):
                form.pressure_grad_h[i] = zero  # a fixed h: f_ij = 1
        core.density[i] = rho_state
        core.pressure[i] = p
        if wp.static(conductivity):
            cond.specific_energy[i] = specific_energy_of(p, rho_state, params.core.gamma)
        c = eos_sound_speed(p, rho_state, params.core.gamma)
        core.sound_speed[i] = c
        if wp.static(corrected):
            grad_v = cd.gradient(c_sum, dv_sum, rho)
            if wp.static(reconstruction):
                visc.velocity_gradient[i] = flatten(grad_v)
            if wp.static(spec.velocity_gradients):
                visc.velocity_divergence[i] = cd.divergence(grad_v)
                visc.velocity_curl[i] = cd.curl_magnitude(grad_v)
        if wp.static(cullen_dehnen):
            grad_a = cd.gradient(c_sum, da_sum, rho)
            alpha_loc = cd.local_alpha(params.viscosity, grad_v, grad_a, c, h)
            # alpha itself is state: the step raises it to alpha_local (integrators.py), so that an
            # evaluation (also one for output) is a function of the state only.
            visc.alpha_local[i] = alpha_loc
            alpha_i = raised_alpha(params.viscosity, visc.alpha[i], alpha_loc)
            visc.alpha_rate[i] = cd.decay_rate(params.viscosity, alpha_i, alpha_loc, c, h)

    return compute_density
