"""Barnes-Hut tree self-gravity: O(N log N), rebuilt on the device at every force evaluation.

Compiled only with `[physics.gravity] self_gravity = true, method = "tree"`. The acceleration of
particle i is the direct sum over the near particles plus, for every tree node far enough away,
the node's multipole expansion about its centre of mass c (Barnes & Hut 1986):

    phi_i ~= sum_near G m_j phi(r_ij, eps) + sum_nodes G [M f(u) + tr(Q) f'(u) + 2 r.Q.r f''(u)]
    a_i    = -grad_i phi_i,  r = x_i - c,  u = r^2 + e^2,  f(u) = -u^(-1/2),  Q = sum m_j s_j s_j^T

with s_j = x_j - c (the dipole vanishes about c). e = eps for Plummer softening, so that a node is
the Taylor expansion of its members' softened potentials; e = 0 for kernel softening, where a node
is accepted only when all of its mass lies beyond 2 eps (the exactly Newtonian range). Leaves are
single particles and use the same pair function as the direct sum (`softened_pair_function`).

Opening criterion (the "b_max" criterion of Salmon & Warren 1994): accept a node when
|x_i - c| > b_max / theta, with b_max the distance from c to the farthest corner of the node's box,
and never when i belongs to the node (a test on the node's range of sorted indices). Unlike l / d < theta
with d measured to c, this is safe for big nodes whose centre of mass sits near one face: all the
node's mass is inside the sphere of radius b_max about c, so for theta <= 1 the expansion converges.
Measured RMS force error ~ theta^4 with the quadrupole term (theta^2.7 with monopoles only, ~4x
larger at theta = 0.5); the quadrupole costs 9 more numbers per node and ~30 flops per accepted
node, and at equal error it is ~1.5x cheaper than monopoles at a smaller theta.

Build, at each evaluation, entirely on the device (arrays of capacity N allocated once):
 1. the bounding box of the positions (strided partial reductions, then atomic min/max),
 2. Morton keys in the bounding cube: 21 bits per axis in 3D (63-bit keys), 31 in 2D (a native
    2D Morton order: the binary radix tree of 2D keys is a quadtree refined one bit at a time),
 3. a radix sort of (key, index) pairs (`wp.utils.radix_sort_pairs`),
 4. gather of positions and masses in key order, with each particle's moment vector
    (m, m x, m x x^T about the box centre, float64) and one inclusive scan of those vectors,
 5. Karras (2012) binary radix tree: N - 1 internal nodes built in parallel (one thread each finds
    its range of sorted particles and its split); each node's mass, centre of mass and quadrupole
    tensor come from the scanned moments (a difference of two prefix sums), or, for nodes of at
    most DIRECT_MOMENT_COUNT particles, from a direct loop over them (the prefix difference loses
    digits for small compact nodes). Geometry: the exact bounding box for those small nodes, the
    Morton cell of the node's common key prefix (clipped to the bounding box) for the others.
 6. traversal: one thread per particle, in key order (neighbouring threads walk similar paths),
    stackless: depth first, left child first, and a skipped (accepted) subtree continues at its
    "rope", the right child of the node that splits after the subtree's last particle (every split
    position belongs to exactly one node, so the build records the ropes without any sweep).

Why prefix sums instead of the usual bottom-up pass with atomic visit counters: the bottom-up pass
needs a memory fence between a child's stores and its parent's loads on CUDA, which Warp's kernel
language does not expose, while prefix sums need no communication between threads of a launch
(each node is independent, the result is deterministic, and one vector scan replaces N - 1
dependent steps). The cost is the Morton-cell geometry of big nodes (the cells of a classic
octree, refined per bit), which opens them a little more often than tight boxes would.
"""

import functools

import warp as wp

from ...precision import scalar_type, vector_type
from .shared import external_field_function, gravity_parameters_type, softened_pair_function

BITS_PER_AXIS = {2: 31, 3: 21}
"""Morton bits per axis: 62 / 63-bit keys, below the 64 bits of the sort keys."""

DIRECT_MOMENT_COUNT = 32
"""Nodes with at most this many particles sum their moments directly (work <= N log2 of it)."""


_END = 2147483647  # rope of the last particle: the traversal is over
_BOUNDS_THREADS = 4096  # partial reductions of the bounding box (then 4096 atomics per axis, not N)


def moment_count(dimension: int) -> int:
    """Length of a particle's moment vector: m, m x (d), m x_a x_b with a <= b (d (d + 1) / 2)."""
    return 1 + dimension + dimension * (dimension + 1) // 2


@functools.cache
def _tree_functions(dimension: int):
    """Morton quantisation, key interleaving and the Karras common-prefix length (dimension-specific)."""
    bits = BITS_PER_AXIS[dimension]
    max_cell = wp.float64(float(2**bits - 1))
    cells = wp.float64(float(2**bits))
    zero64 = wp.float64(0.0)
    u0, u1 = wp.uint64(0), wp.uint64(1)

    @wp.func
    def clz64(x: wp.uint64) -> int:
        """Leading zero bits of a 64-bit word (binary search; Warp has no clz builtin)."""
        if x == u0:
            return 64
        n = int(0)
        if (x >> wp.uint64(32)) == u0:
            n += 32
            x = x << wp.uint64(32)
        if (x >> wp.uint64(48)) == u0:
            n += 16
            x = x << wp.uint64(16)
        if (x >> wp.uint64(56)) == u0:
            n += 8
            x = x << wp.uint64(8)
        if (x >> wp.uint64(60)) == u0:
            n += 4
            x = x << wp.uint64(4)
        if (x >> wp.uint64(62)) == u0:
            n += 2
            x = x << wp.uint64(2)
        if (x >> wp.uint64(63)) == u0:
            n += 1
        return n

    @wp.func
    def common_prefix(keys: wp.array(dtype=wp.uint64), count: int, i: int, j: int) -> int:
        """Karras' delta(i, j): common leading bits of keys i and j, ties broken by the index; -1 outside."""
        if j < 0 or j >= count:
            return -1
        x = keys[i] ^ keys[j]
        if x == u0:
            return 32 + clz64(wp.uint64(i ^ j))
        return clz64(x)

    @wp.func
    def cube_scale(bounds: wp.array(dtype=wp.float64)) -> wp.float64:
        """Morton cells per unit length: 2^bits over the longest side of the bounding box (0 if a point)."""
        side = zero64
        for axis in range(wp.static(dimension)):
            side = wp.max(side, bounds[dimension + axis] - bounds[axis])
        if side > zero64:
            return cells / side
        return zero64

    @wp.func
    def quantize(x: wp.float64, lower: wp.float64, scale: wp.float64) -> wp.uint64:
        return wp.uint64(wp.clamp((x - lower) * scale, zero64, max_cell))

    @wp.func
    def spread_bits(q: wp.uint64, axis: int) -> wp.uint64:
        """Bit b of q moved to bit b * dimension + axis of the key."""
        code = u0
        for b in range(bits):
            code = code | (((q >> wp.uint64(b)) & u1) << wp.uint64(b * dimension + axis))
        return code

    return clz64, common_prefix, cube_scale, quantize, spread_bits


@functools.cache
def tree_build_kernels(dimension: int, precision: str):
    """The kernels that rebuild the tree from positions and masses (independent of softening and field)."""
    if dimension not in BITS_PER_AXIS:
        raise ValueError(f"tree gravity: dimension {dimension} not supported (2 or 3)")
    scalar = scalar_type(precision)
    vec = vector_type(dimension, precision)
    vec64 = vector_type(dimension, "float64")
    mat = wp.types.matrix(shape=(dimension, dimension), dtype=scalar)
    mat64 = wp.types.matrix(shape=(dimension, dimension), dtype=wp.float64)
    moments = wp.types.vector(length=moment_count(dimension), dtype=wp.float64)
    bits = BITS_PER_AXIS[dimension]
    key_bits = bits * dimension
    _, common_prefix, cube_scale, quantize, spread_bits = _tree_functions(dimension)
    big = wp.float64(1.0e300)
    zero64, half64, one64 = wp.float64(0.0), wp.float64(0.5), wp.float64(1.0)
    direct_count = DIRECT_MOMENT_COUNT
    bounds_threads = _BOUNDS_THREADS

    @wp.kernel(module="unique", enable_backward=False)
    def reset_bounds(bounds: wp.array(dtype=wp.float64)):
        for axis in range(wp.static(dimension)):
            bounds[axis] = big
            bounds[dimension + axis] = -big

    @wp.kernel(module="unique", enable_backward=False)
    def reduce_bounds(count: int, position: wp.array(dtype=vec), bounds: wp.array(dtype=wp.float64)):
        t = wp.tid()
        lower = vec64()
        upper = vec64()
        for axis in range(wp.static(dimension)):
            lower[axis] = big
            upper[axis] = -big
        k = t
        while k < count:
            x = position[k]
            for axis in range(wp.static(dimension)):
                lower[axis] = wp.min(lower[axis], wp.float64(x[axis]))
                upper[axis] = wp.max(upper[axis], wp.float64(x[axis]))
            k += bounds_threads
        for axis in range(wp.static(dimension)):
            wp.atomic_min(bounds, axis, lower[axis])
            wp.atomic_max(bounds, dimension + axis, upper[axis])

    @wp.kernel(module="unique", enable_backward=False)
    def compute_keys(
        position: wp.array(dtype=vec), bounds: wp.array(dtype=wp.float64), keys: wp.array(dtype=wp.uint64),
        order: wp.array(dtype=wp.int32),
    ):
        i = wp.tid()
        x = position[i]
        scale = cube_scale(bounds)
        code = wp.uint64(0)
        for axis in range(wp.static(dimension)):
            code = code | spread_bits(quantize(wp.float64(x[axis]), bounds[axis], scale), axis)
        keys[i] = code
        order[i] = i

    @wp.kernel(module="unique", enable_backward=False)
    def gather_sorted(
        position: wp.array(dtype=vec), mass: wp.array(dtype=scalar), order: wp.array(dtype=wp.int32),
        bounds: wp.array(dtype=wp.float64), sorted_position: wp.array(dtype=vec),
        sorted_mass: wp.array(dtype=scalar), particle_moments: wp.array(dtype=moments),
    ):
        s = wp.tid()
        i = order[s]
        x = position[i]
        m = mass[i]
        sorted_position[s] = x
        sorted_mass[s] = m
        # Moments about the box centre (float64): the prefix differences of nodes then cancel less.
        xc = vec64()
        for axis in range(wp.static(dimension)):
            xc[axis] = wp.float64(x[axis]) - half64 * (bounds[axis] + bounds[dimension + axis])
        m64 = wp.float64(m)
        v = moments()
        v[0] = m64
        k = int(1 + dimension)
        for a in range(wp.static(dimension)):
            v[1 + a] = m64 * xc[a]
            for b in range(a, wp.static(dimension)):
                v[k] = m64 * xc[a] * xc[b]
                k += 1
        particle_moments[s] = v

    @wp.kernel(module="unique", enable_backward=False)
    def build_nodes(
        count: int, keys: wp.array(dtype=wp.uint64), sorted_position: wp.array(dtype=vec),
        sorted_mass: wp.array(dtype=scalar), scanned_moments: wp.array(dtype=moments),
        bounds: wp.array(dtype=wp.float64), opening_angle: wp.float64, reach: wp.float64,
        node_range: wp.array(dtype=wp.vec2i), node_left: wp.array(dtype=wp.int32), rope: wp.array(dtype=wp.int32),
        node_com: wp.array(dtype=vec), node_mass: wp.array(dtype=scalar), node_open2: wp.array(dtype=scalar),
        node_quad: wp.array(dtype=mat),
    ):
        i = wp.tid()
        # --- Karras (2012), algorithm 4: the range [first, last] of internal node i and its split.
        direction = int(1)
        if common_prefix(keys, count, i, i + 1) < common_prefix(keys, count, i, i - 1):
            direction = -1
        delta_min = common_prefix(keys, count, i, i - direction)
        length_max = int(2)
        while common_prefix(keys, count, i, i + length_max * direction) > delta_min:
            length_max *= 2
        length = int(0)
        t = length_max // 2
        while t >= 1:
            if common_prefix(keys, count, i, i + (length + t) * direction) > delta_min:
                length += t
            t = t // 2
        j = i + length * direction
        delta_node = common_prefix(keys, count, i, j)
        split = int(0)
        divisor = int(2)
        t = (length + divisor - 1) // divisor
        while True:
            if common_prefix(keys, count, i, i + (split + t) * direction) > delta_node:
                split += t
            if t <= 1:
                break
            divisor *= 2
            t = (length + divisor - 1) // divisor
        gamma = i + split * direction + wp.min(direction, 0)
        first = wp.min(i, j)
        last = wp.max(i, j)
        # Children: internal gamma / gamma + 1, or leaves, encoded -(particle + 1).
        left = gamma
        if first == gamma:
            left = -(gamma + 1)
        right = gamma + 1
        if last == gamma + 1:
            right = -(gamma + 2)
        node_range[i] = wp.vec2i(first, last)
        node_left[i] = left
        rope[gamma] = right

        # --- Mass, centre of mass, quadrupole and box.
        mass64 = zero64
        com = vec64()
        quad = mat64()
        lower = vec64()
        upper = vec64()
        if last - first + 1 <= direct_count:
            for axis in range(wp.static(dimension)):
                lower[axis] = big
                upper[axis] = -big
            weighted = vec64()
            for k in range(first, last + 1):
                x = sorted_position[k]
                m = wp.float64(sorted_mass[k])
                mass64 += m
                for axis in range(wp.static(dimension)):
                    xa = wp.float64(x[axis])
                    weighted[axis] = weighted[axis] + m * xa
                    lower[axis] = wp.min(lower[axis], xa)
                    upper[axis] = wp.max(upper[axis], xa)
            if mass64 > zero64:
                com = weighted / mass64
            else:
                com = half64 * (lower + upper)
            for k in range(first, last + 1):
                x = sorted_position[k]
                m = wp.float64(sorted_mass[k])
                s = vec64()
                for axis in range(wp.static(dimension)):
                    s[axis] = wp.float64(x[axis]) - com[axis]
                quad += m * wp.outer(s, s)
        else:
            total = scanned_moments[last]
            if first > 0:
                total = total - scanned_moments[first - 1]
            mass64 = total[0]
            centre = vec64()
            for axis in range(wp.static(dimension)):
                centre[axis] = half64 * (bounds[axis] + bounds[dimension + axis])
            offset = vec64()
            if mass64 > zero64:
                for axis in range(wp.static(dimension)):
                    offset[axis] = total[1 + axis] / mass64
            k = int(1 + dimension)
            for a in range(wp.static(dimension)):
                for b in range(a, wp.static(dimension)):
                    value = total[k] - mass64 * offset[a] * offset[b]
                    quad[a, b] = value
                    quad[b, a] = value
                    k += 1
            # The Morton cell of the common key prefix, clipped to the bounding box.
            prefix = wp.min(common_prefix(keys, count, first, last) - (64 - key_bits), key_bits)
            scale = cube_scale(bounds)
            cell = zero64
            if scale > zero64:
                cell = one64 / scale
            x0 = sorted_position[first]
            for axis in range(wp.static(dimension)):
                fixed = (prefix + axis) // dimension  # key bits of this axis inside the prefix
                free = wp.uint64(bits - fixed)
                q = quantize(wp.float64(x0[axis]), bounds[axis], scale)
                q_cell = (q >> free) << free
                lower[axis] = wp.max(bounds[axis] + wp.float64(q_cell) * cell, bounds[axis])
                upper[axis] = wp.min(lower[axis] + wp.float64(wp.uint64(1) << free) * cell,
                                     bounds[dimension + axis])
                lower[axis] = wp.min(lower[axis], upper[axis])
            com = centre + offset
            if mass64 <= zero64:
                com = half64 * (lower + upper)
        # Distance from the centre of mass to the farthest corner of the box.
        bmax2 = zero64
        for axis in range(wp.static(dimension)):
            extent = wp.max(com[axis] - lower[axis], upper[axis] - com[axis])
            bmax2 += extent * extent
        bmax = wp.sqrt(bmax2)
        open_radius = wp.max(bmax / opening_angle, bmax + reach)
        node_mass[i] = scalar(mass64)
        node_open2[i] = scalar(open_radius * open_radius)
        c = vec()
        q_out = mat()
        for a in range(wp.static(dimension)):
            c[a] = scalar(com[a])
            for b in range(wp.static(dimension)):
                q_out[a, b] = scalar(quad[a, b])
        node_com[i] = c
        node_quad[i] = q_out

    return reset_bounds, reduce_bounds, compute_keys, gather_sorted, build_nodes


@functools.cache
def tree_traversal_kernel(dimension: int, precision: str, softening_kind: str, external: str, quadrupole: bool = True,
                          block: bool = False):
    """One thread per particle (in key order): walk the tree, add the self-gravity and the external field.

    block: thread k computes particle offset + k of the tree's particles (found through `slot`, the
    inverse of the key order) and writes output k: on several processes the tree holds every
    process's particles and each process computes its own block."""
    scalar = scalar_type(precision)
    vec = vector_type(dimension, precision)
    mat = wp.types.matrix(shape=(dimension, dimension), dtype=scalar)
    params_type = gravity_parameters_type(dimension, precision)
    pair = softened_pair_function(dimension, precision, softening_kind)
    field = external_field_function(dimension, precision, external)
    has_external = external != "none"
    plummer = softening_kind == "plummer"
    zero, half, one = scalar(0.0), scalar(0.5), scalar(1.0)
    c3_2, c3, c15_2 = scalar(1.5), scalar(3.0), scalar(7.5)
    end = _END

    @wp.kernel(module="unique", enable_backward=False)
    def traverse_tree(
        params: params_type, count: int, order: wp.array(dtype=wp.int32), sorted_position: wp.array(dtype=vec),
        sorted_mass: wp.array(dtype=scalar), node_range: wp.array(dtype=wp.vec2i),
        node_left: wp.array(dtype=wp.int32), rope: wp.array(dtype=wp.int32), node_com: wp.array(dtype=vec),
        node_mass: wp.array(dtype=scalar), node_open2: wp.array(dtype=scalar), node_quad: wp.array(dtype=mat),
        acceleration: wp.array(dtype=vec), potential: wp.array(dtype=scalar), energy: wp.array(dtype=scalar),
        slot: wp.array(dtype=wp.int32), offset: int,
    ):
        s = wp.tid()
        i = order[s]
        if wp.static(block):
            i = s
            s = slot[offset + i]
        x = sorted_position[s]
        G = params.G
        eps = params.softening
        inv_eps = one / eps
        e2 = zero
        if wp.static(plummer):
            e2 = eps * eps
        a = vec()
        phi = zero
        node = int(0)
        if count == 1:
            node = -1
        while node != end:
            if node < 0:
                j = -node - 1
                if j != s:
                    phi_j, a_j = pair(x - sorted_position[j], G * sorted_mass[j], eps, inv_eps)
                    phi += phi_j
                    a += a_j
                node = rope[j]
            else:
                span = node_range[node]
                accepted = False
                if s < span[0] or s > span[1]:
                    r = x - node_com[node]
                    r2 = wp.dot(r, r)
                    if r2 > node_open2[node]:
                        accepted = True
                        w2 = one / (r2 + e2)
                        w = wp.sqrt(w2)
                        w3 = w * w2
                        gm = G * node_mass[node]
                        if wp.static(quadrupole):
                            quad = node_quad[node]
                            qr = quad * r
                            rqr = wp.dot(r, qr)
                            trace = wp.trace(quad)
                            w5 = w3 * w2
                            w7 = w5 * w2
                            phi += -gm * w + G * (half * trace * w3 - c3_2 * rqr * w5)
                            a += qr * (c3 * G * w5) - r * (gm * w3 + G * (c15_2 * rqr * w7 - c3_2 * trace * w5))
                        else:
                            phi -= gm * w
                            a -= r * (gm * w3)
                if accepted:
                    node = rope[span[1]]
                else:
                    node = node_left[node]
        phi_ext = zero
        if wp.static(has_external):
            a_ext, phi_e = field(params, x)
            a += a_ext
            phi_ext = phi_e
        acceleration[i] = acceleration[i] + a
        potential[i] = phi + phi_ext
        energy[i] = half * phi + phi_ext

    return traverse_tree


@functools.cache
def _slot_kernel():
    @wp.kernel(module="unique", enable_backward=False)
    def slot_of(order: wp.array(dtype=wp.int32), slot: wp.array(dtype=wp.int32)):
        s = wp.tid()
        slot[order[s]] = s

    return slot_of


class TreeGravity:
    """The Barnes-Hut tree's arrays (capacity = particle count, allocated once) and its launches."""

    def __init__(self, dimension: int, precision: str, particle_count: int, device, softening_kind: str,
                 external: str, opening_angle: float, softening: float, quadrupole: bool = True):
        if dimension not in BITS_PER_AXIS:
            raise ValueError(f"tree gravity: dimension {dimension} not supported (2 or 3)")
        self.dimension = dimension
        self.particle_count = n = int(particle_count)
        self.device = device
        self.opening_angle = float(opening_angle)
        # Kernel softening: nodes are accepted only beyond 2 eps of all their mass (Newtonian there).
        self.reach = 2.0 * float(softening) if softening_kind == "kernel" else 0.0
        scalar = scalar_type(precision)
        vec = vector_type(dimension, precision)
        mat = wp.types.matrix(shape=(dimension, dimension), dtype=scalar)
        moments = wp.types.vector(length=moment_count(dimension), dtype=wp.float64)
        nodes = max(n - 1, 1)
        with wp.ScopedDevice(device):
            self.bounds = wp.zeros(2 * dimension, dtype=wp.float64)
            self.keys = wp.zeros(2 * n, dtype=wp.uint64)  # radix_sort_pairs needs 2N of each
            self.order = wp.zeros(2 * n, dtype=wp.int32)
            self.sorted_position = wp.zeros(n, dtype=vec)
            self.sorted_mass = wp.zeros(n, dtype=scalar)
            self.particle_moments = wp.zeros(n, dtype=moments)
            self.scanned_moments = wp.zeros(n, dtype=moments)
            size = wp.utils.array_scan_temp_storage_size(n, moments, device)
            self.scan_storage = wp.empty(max(size, 1), dtype=wp.uint8) if size > 0 else None
            self.node_range = wp.zeros(nodes, dtype=wp.vec2i)
            self.node_left = wp.zeros(nodes, dtype=wp.int32)
            # rope[k]: where the walk continues after a subtree whose last particle is k; the last
            # particle's rope ends the walk and is never overwritten (splits are 0 .. N - 2).
            self.rope = wp.full(max(n, 1), _END, dtype=wp.int32)
            self.node_com = wp.zeros(nodes, dtype=vec)
            self.node_mass = wp.zeros(nodes, dtype=scalar)
            self.node_open2 = wp.zeros(nodes, dtype=scalar)
            self.node_quad = wp.zeros(nodes, dtype=mat)
        (self._reset_bounds, self._reduce_bounds, self._compute_keys, self._gather,
         self._build_nodes) = tree_build_kernels(dimension, precision)
        self._traverse = tree_traversal_kernel(dimension, precision, softening_kind, external, bool(quadrupole))
        self._block_arguments = (dimension, precision, softening_kind, external, bool(quadrupole))
        self._bounds_threads = max(1, min(n, _BOUNDS_THREADS))
        self.slot = None

    def build(self, position, mass) -> None:
        """Rebuild the tree from the current positions and masses (device work only)."""
        n, dev = self.particle_count, self.device
        if n == 0:
            return
        wp.launch(self._reset_bounds, dim=1, inputs=[self.bounds], device=dev)
        wp.launch(self._reduce_bounds, dim=self._bounds_threads, inputs=[n, position, self.bounds], device=dev)
        wp.launch(self._compute_keys, dim=n, inputs=[position, self.bounds, self.keys, self.order], device=dev)
        wp.utils.radix_sort_pairs(self.keys, self.order, n, 0, BITS_PER_AXIS[self.dimension] * self.dimension)
        wp.launch(self._gather, dim=n, inputs=[position, mass, self.order, self.bounds],
                  outputs=[self.sorted_position, self.sorted_mass, self.particle_moments], device=dev)
        wp.utils.array_scan(self.particle_moments, self.scanned_moments, inclusive=True,
                            temp_storage=self.scan_storage)
        if n > 1:
            wp.launch(self._build_nodes, dim=n - 1,
                      inputs=[n, self.keys, self.sorted_position, self.sorted_mass, self.scanned_moments,
                              self.bounds, float(self.opening_angle), float(self.reach)],
                      outputs=[self.node_range, self.node_left, self.rope, self.node_com, self.node_mass,
                               self.node_open2, self.node_quad], device=dev)

    def apply(self, params, state) -> None:
        """Build the tree and add its self-gravity (and the external field) to the state's arrays."""
        n = self.particle_count
        if n == 0:
            return
        self.build(state.position, state.mass)
        wp.launch(self._traverse, dim=n,
                  inputs=[params, n, self.order, self.sorted_position, self.sorted_mass, self.node_range,
                          self.node_left, self.rope, self.node_com, self.node_mass, self.node_open2, self.node_quad],
                  outputs=[state.acceleration, state.gravity_potential, state.gravity_energy, None, 0],
                  device=self.device)

    def apply_block(self, params, position, mass, offset: int, count: int, acceleration, potential, energy) -> None:
        """Build the tree over all of `position`, `mass` (its particle_count sources) and add the
        self-gravity of sources offset ... offset + count - 1 to acceleration[0 ... count - 1]."""
        n = self.particle_count
        if n == 0 or count == 0:
            return
        self.build(position, mass)
        if self.slot is None:
            self.slot = wp.zeros(n, dtype=wp.int32, device=self.device)
        wp.launch(_slot_kernel(), dim=n, inputs=[self.order], outputs=[self.slot], device=self.device)
        wp.launch(tree_traversal_kernel(*self._block_arguments, block=True), dim=int(count),
                  inputs=[params, n, self.order, self.sorted_position, self.sorted_mass, self.node_range,
                          self.node_left, self.rope, self.node_com, self.node_mass, self.node_open2, self.node_quad],
                  outputs=[acceleration, potential, energy, self.slot, int(offset)], device=self.device)

    def memory_bytes(self) -> int:
        arrays = [getattr(self, name) for name in vars(self)]
        return sum(a.capacity for a in arrays if isinstance(a, wp.array))
