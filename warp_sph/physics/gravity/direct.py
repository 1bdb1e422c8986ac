"""Self-gravity by exact direct summation, O(N^2): the reference the tree is measured against.

    a_i += -G sum_{j != i} m_j grad phi(r_ij, eps)        (softened as in shared.py)

plus the external field, in one thread per particle after the hydro force sweep. Compiled only with
`[physics.gravity]` and method = "direct" (or an external field alone).
"""

import functools

import warp as wp

from ...precision import scalar_type, vector_type
from .shared import external_field_function, gravity_parameters_type, softened_pair_function


@functools.cache
def direct_sum_function(dimension: int, precision: str, softening_kind: str):
    """wp.func (params, i, count, position, mass) -> (phi_i, a_i): the exact softened self-gravity
    of particle i from every other particle (O(N) per particle)."""
    scalar = scalar_type(precision)
    vec = vector_type(dimension, precision)
    params_type = gravity_parameters_type(dimension, precision)
    pair = softened_pair_function(dimension, precision, softening_kind)
    zero, one = scalar(0.0), scalar(1.0)

    @wp.func
    def direct_sum(params: params_type, i: int, count: int, position: wp.array(dtype=vec),
                   mass: wp.array(dtype=scalar)):
        xi = position[i]
        a = vec()
        phi = zero
        eps = params.softening
        inv_eps = one / eps
        for j in range(count):
            if j != i:
                phi_j, a_j = pair(xi - position[j], params.G * mass[j], eps, inv_eps)
                phi += phi_j
                a += a_j
        return phi, a

    return direct_sum


@functools.cache
def gravity_kernel(dimension: int, precision: str, external: str, self_gravity: bool, softening_kind: str):
    """The direct-summation gravity sweep for one combination of compile-time choices (cached)."""
    scalar = scalar_type(precision)
    vec = vector_type(dimension, precision)
    params_type = gravity_parameters_type(dimension, precision)
    direct_sum = direct_sum_function(dimension, precision, softening_kind)
    field = external_field_function(dimension, precision, external)
    has_external = external != "none"
    zero, half = scalar(0.0), scalar(0.5)

    @wp.kernel(module="unique", enable_backward=False)
    def add_gravity(
        params: params_type, count: int, position: wp.array(dtype=vec), mass: wp.array(dtype=scalar),
        acceleration: wp.array(dtype=vec), potential: wp.array(dtype=scalar), energy: wp.array(dtype=scalar),
    ):
        i = wp.tid()
        xi = position[i]
        a = vec()
        phi_self = zero
        phi_ext = zero
        if wp.static(self_gravity):
            phi_self, a = direct_sum(params, i, count, position, mass)
        if wp.static(has_external):
            a_ext, phi_e = field(params, xi)
            a += a_ext
            phi_ext = phi_e
        acceleration[i] = acceleration[i] + a
        potential[i] = phi_self + phi_ext
        energy[i] = half * phi_self + phi_ext

    return add_gravity


@functools.cache
def gravity_block_kernel(dimension: int, precision: str, external: str, softening_kind: str):
    """Self-gravity (and the external field) of a block of the sources: thread k is source offset + k.

    On several processes the sources are every process's particles (gathered in process order) and
    the block is this process's owned particles: the same sum over j != i as `gravity_kernel`, in
    the order of the gathered sources."""
    scalar = scalar_type(precision)
    vec = vector_type(dimension, precision)
    params_type = gravity_parameters_type(dimension, precision)
    direct_sum = direct_sum_function(dimension, precision, softening_kind)
    field = external_field_function(dimension, precision, external)
    has_external = external != "none"
    zero, half = scalar(0.0), scalar(0.5)

    @wp.kernel(module="unique", enable_backward=False)
    def add_gravity_block(
        params: params_type, offset: int, count: int, source_position: wp.array(dtype=vec),
        source_mass: wp.array(dtype=scalar), acceleration: wp.array(dtype=vec), potential: wp.array(dtype=scalar),
        energy: wp.array(dtype=scalar),
    ):
        k = wp.tid()
        i = offset + k
        phi_self, a = direct_sum(params, i, count, source_position, source_mass)
        phi_ext = zero
        if wp.static(has_external):
            a_ext, phi_e = field(params, source_position[i])
            a += a_ext
            phi_ext = phi_e
        acceleration[k] = acceleration[k] + a
        potential[k] = phi_self + phi_ext
        energy[k] = half * phi_self + phi_ext

    return add_gravity_block


@functools.cache
def sampled_direct_kernel(dimension: int, precision: str, softening_kind: str):
    """Exact self-gravity (acceleration, potential) at a subset of the particles, by direct summation.

    One thread per sample index; O(samples x N). The reference of the tree's force-error checks at
    particle counts where the full O(N^2) sum is unaffordable (tests, benchmarks/gravity_throughput.py).
    """
    scalar = scalar_type(precision)
    vec = vector_type(dimension, precision)
    params_type = gravity_parameters_type(dimension, precision)
    direct_sum = direct_sum_function(dimension, precision, softening_kind)

    @wp.kernel(module="unique", enable_backward=False)
    def direct_self_gravity_at(
        params: params_type, count: int, samples: wp.array(dtype=wp.int32), position: wp.array(dtype=vec),
        mass: wp.array(dtype=scalar), acceleration: wp.array(dtype=vec), potential: wp.array(dtype=scalar),
    ):
        k = wp.tid()
        phi, a = direct_sum(params, samples[k], count, position, mass)
        acceleration[k] = a
        potential[k] = phi

    return direct_self_gravity_at
