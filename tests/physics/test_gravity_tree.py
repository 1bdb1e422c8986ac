"""Barnes-Hut tree self-gravity (warp_sph/physics/gravity/tree.py) against direct summation.

Bounds are about twice the measured values (noted at each assert) for the seeds used here.
"""

import math
from types import SimpleNamespace

import numpy as np
import pytest
import warp as wp

from warp_sph.physics import gravity as gravity_module
from warp_sph.physics.gravity import solver as gravity_solver
from warp_sph.physics.gravity import tree as gravity_tree
from warp_sph.physics.gravity import GravityConfig, GravitySolver
from warp_sph.precision import numpy_dtype, scalar_type, vector_type
from warp_sph.simulation import Simulation


def _plummer(count, seed):
    rng = np.random.default_rng(seed)
    r = 1.0 / np.sqrt(rng.uniform(0.0, 1.0, count) ** (-2.0 / 3.0) - 1.0)
    direction = rng.normal(size=(count, 3))
    return direction / np.linalg.norm(direction, axis=1)[:, None] * r[:, None]


def _uniform_sphere(count, seed):
    rng = np.random.default_rng(seed)
    direction = rng.normal(size=(count, 3))
    direction /= np.linalg.norm(direction, axis=1)[:, None]
    return direction * rng.uniform(0.0, 1.0, count)[:, None] ** (1.0 / 3.0)


def _state(positions, masses, precision):
    n, d = positions.shape
    dtype = numpy_dtype(precision)
    vec, scalar = vector_type(d, precision), scalar_type(precision)
    return SimpleNamespace(
        particle_count=n, position=wp.array(positions.astype(dtype), dtype=vec, device="cpu"),
        mass=wp.array(np.asarray(masses, dtype=dtype), dtype=scalar, device="cpu"),
        acceleration=wp.zeros(n, dtype=vec, device="cpu"), gravity_potential=wp.zeros(n, dtype=scalar, device="cpu"),
        gravity_energy=wp.zeros(n, dtype=scalar, device="cpu"),
    )


def _gravity(positions, masses, method, theta=0.5, softening=0.01, softening_kind="plummer", precision="float64",
             quadrupole=True):
    """(acceleration, potential, energy per unit mass) of one gravity evaluation, as float64 numpy arrays."""
    d = positions.shape[1]
    table = GravityConfig(self_gravity=True, method=method, opening_angle=theta, softening=softening,
                          softening_kind=softening_kind)
    solver = GravitySolver.from_table(table, d, precision, "cpu", len(positions))
    if not quadrupole:
        solver.tree._traverse = gravity_tree.tree_traversal_kernel(d, precision, softening_kind, "none", False)
    state = _state(positions, masses, precision)
    solver.apply(state)
    return tuple(a.numpy().astype(np.float64) for a in (state.acceleration, state.gravity_potential,
                                                         state.gravity_energy))


def _relative_errors(a, reference):
    return np.linalg.norm(a - reference, axis=1) / np.linalg.norm(reference, axis=1)


def _rms(x):
    return float(np.sqrt(np.mean(np.square(x))))


COUNT = 3000
EQUAL = np.full(COUNT, 1.0 / COUNT)


@pytest.fixture(scope="module")
def spheres():
    """Plummer and uniform spheres (3000 particles, eps = 0.01) with their direct-summation forces."""
    out = {}
    for name, positions in (("plummer", _plummer(COUNT, 11)), ("uniform", _uniform_sphere(COUNT, 2))):
        out[name] = (positions, _gravity(positions, EQUAL, "direct"))
    return out


@pytest.mark.parametrize("name", ["plummer", "uniform"])
def test_tree_force_error_against_direct_summation(spheres, name):
    positions, (a_direct, phi_direct, e_direct) = spheres[name]
    errors = {}
    for theta in (0.8, 0.5, 0.3):
        a, phi, e = _gravity(positions, EQUAL, "tree", theta)
        errors[theta] = _relative_errors(a, a_direct)
        if theta == 0.5:
            # The default opening angle: measured RMS 0.85 % (plummer) / 1.2 % (uniform), 99th pct 3.2 / 3.5 %.
            assert theta == gravity_module.DEFAULT_OPENING_ANGLE
            assert _rms(errors[theta]) < 0.02
            assert np.percentile(errors[theta], 99) < 0.06
            # E_pot = sum m_i e_i: measured relative differences 1.1e-5 / 5.3e-6.
            e_pot, e_pot_direct = np.sum(EQUAL * e), np.sum(EQUAL * e_direct)
            assert abs(e_pot / e_pot_direct - 1.0) < 5e-5
            np.testing.assert_allclose(e, 0.5 * phi)  # no external field: e = phi_self / 2
            # Barnes-Hut forces are not antisymmetric: net force / sum |m a|, measured 1.4e-4 / 1.5e-4
            # (direct summation: 1e-16).
            net = np.linalg.norm(np.sum(EQUAL[:, None] * a, axis=0)) / np.sum(EQUAL * np.linalg.norm(a, axis=1))
            net_direct = (np.linalg.norm(np.sum(EQUAL[:, None] * a_direct, axis=0))
                          / np.sum(EQUAL * np.linalg.norm(a_direct, axis=1)))
            assert net < 5e-4 and net_direct < 1e-12
            assert net > 100 * net_direct  # the tree really approximates (not the direct sum in disguise)
    # Error falls with theta (measured RMS 4.5-6 %, 0.9-1.2 %, 0.12-0.14 % at 0.8, 0.5, 0.3).
    rms = [_rms(errors[t]) for t in (0.8, 0.5, 0.3)]
    p99 = [np.percentile(errors[t], 99) for t in (0.8, 0.5, 0.3)]
    assert rms[0] > 2 * rms[1] > 4 * rms[2]
    assert p99[0] > p99[1] > p99[2]
    # theta -> 0 opens (nearly) every node: the direct sum again (measured max 9e-8 for the Plummer sphere).
    a, phi, _ = _gravity(positions, EQUAL, "tree", 0.02)
    assert np.max(_relative_errors(a, a_direct)) < 1e-6
    assert np.max(np.abs(phi / phi_direct - 1.0)) < 1e-7


def test_quadrupole_term_reduces_the_error(spheres):
    positions, (a_direct, _, _) = spheres["plummer"]
    with_quadrupole = _rms(_relative_errors(_gravity(positions, EQUAL, "tree", 0.5)[0], a_direct))
    monopole = _rms(_relative_errors(_gravity(positions, EQUAL, "tree", 0.5, quadrupole=False)[0], a_direct))
    assert with_quadrupole < 0.4 * monopole  # measured 0.0085 against 0.036


def test_kernel_softening_with_large_softening():
    # eps = 0.1: many nodes lie within 2 eps of a particle and must be opened (kernel softening is
    # Newtonian only beyond 2 eps, and the multipoles are Newtonian).
    positions = _plummer(COUNT, 11)
    a_direct, phi_direct, _ = _gravity(positions, EQUAL, "direct", softening=0.1, softening_kind="kernel")
    a, phi, _ = _gravity(positions, EQUAL, "tree", 0.5, softening=0.1, softening_kind="kernel")
    errors = _relative_errors(a, a_direct)
    assert _rms(errors) < 0.008 and np.percentile(errors, 99) < 0.02  # measured 0.0033, 0.0096
    a, phi, _ = _gravity(positions, EQUAL, "tree", 0.02, softening=0.1, softening_kind="kernel")
    assert np.max(_relative_errors(a, a_direct)) < 1e-6


def test_float32_tree_and_unequal_masses():
    positions = _plummer(2000, 5)
    masses = np.random.default_rng(2).uniform(0.5, 1.5, 2000) / 2000
    a64, _, _ = _gravity(positions, masses, "direct")
    a32_direct, _, _ = _gravity(positions, masses, "direct", precision="float32")
    a32, _, _ = _gravity(positions, masses, "tree", 0.5, precision="float32")
    error32 = _rms(_relative_errors(a32, a64))
    error64 = _rms(_relative_errors(_gravity(positions, masses, "tree", 0.5)[0], a64))
    assert error32 == pytest.approx(error64, rel=0.05)  # the tree's error dominates float32 round-off
    tiny = _relative_errors(_gravity(positions, masses, "tree", 0.02, precision="float32")[0], a64)
    assert _rms(tiny) < 1e-5  # measured 8e-7: float32 round-off, as the direct sum's (7e-7)
    assert _rms(tiny) < 10 * _rms(_relative_errors(a32_direct, a64))


def test_two_dimensional_tree():
    # 2D runs use 2D Morton keys (a quadtree refined per bit) with the 1/r potential in the plane.
    rng = np.random.default_rng(4)
    count = 2000
    positions = rng.normal(size=(count, 2)) * np.array([1.0, 0.5])
    masses = np.full(count, 1.0 / count)
    a_direct, phi_direct, _ = _gravity(positions, masses, "direct")
    errors = [_relative_errors(_gravity(positions, masses, "tree", t)[0], a_direct) for t in (0.8, 0.5, 0.3)]
    rms = [_rms(e) for e in errors]
    assert rms[0] > 2 * rms[1] > 4 * rms[2]
    # In a plane the force is dominated by nearby mass and partly cancels, so the relative error has
    # a long tail (measured at 0.5: median 1.3 %, RMS 11 %; at 0.3: 0.18 %, 0.53 %).
    assert np.median(errors[1]) < 0.03 and rms[1] < 0.2
    assert np.median(errors[2]) < 0.004 and rms[2] < 0.012
    a, phi, _ = _gravity(positions, masses, "tree", 0.02)
    tiny = _relative_errors(a, a_direct)
    assert _rms(tiny) < 1e-6 and np.max(tiny) < 2e-5  # measured 1.2e-7 and 4.3e-6 (where |a| nearly cancels)
    assert np.max(np.abs(phi / phi_direct - 1.0)) < 1e-7
    # The same particles in 3D at z = 0: the 3D tree degenerates to the same tree (z bits all zero).
    a3, phi3, _ = _gravity(np.hstack([positions, np.zeros((count, 1))]), masses, "tree", 0.5)
    a2, phi2, _ = _gravity(positions, masses, "tree", 0.5)
    np.testing.assert_allclose(a3[:, :2], a2, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(phi3, phi2, rtol=1e-12)
    assert np.all(a3[:, 2] == 0.0)


@pytest.mark.parametrize("positions", [
    np.zeros((1, 3)),
    np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]),
    np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [1.0, 0.5, 0.0]]),  # coincident particles: equal keys
    np.repeat(np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0], [0.5, -1.0, 2.0]]), 40, axis=0),
], ids=["one", "two", "coincident", "three_clumps"])
def test_degenerate_particle_sets_match_direct(positions):
    masses = np.linspace(1.0, 2.0, len(positions))
    a_direct, phi_direct, _ = _gravity(positions, masses, "direct", softening=0.1)
    a, phi, _ = _gravity(positions, masses, "tree", 0.5, softening=0.1)
    np.testing.assert_allclose(a, a_direct, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(phi, phi_direct, rtol=1e-10, atol=1e-12)


def test_tree_structure_ropes_and_node_moments():
    rng = np.random.default_rng(9)
    positions = np.vstack([_plummer(290, 3), np.repeat(np.array([[0.1, 0.2, 0.3]]), 10, axis=0)])
    count = len(positions)
    masses = rng.uniform(0.5, 2.0, count)
    theta = 0.6
    tree = gravity_tree.TreeGravity(3, "float64", count, "cpu", "plummer", "none", theta, 0.01)
    state = _state(positions, masses, "float64")
    tree.build(state.position, state.mass)
    keys, order = tree.keys.numpy()[:count], tree.order.numpy()[:count]
    assert np.all(np.diff(keys.astype(np.float64)) >= 0) and sorted(order) == list(range(count))
    x, m = positions[order], masses[order]
    np.testing.assert_array_equal(tree.sorted_position.numpy(), x)
    first, last = tree.node_range.numpy().T
    left, rope = tree.node_left.numpy(), tree.rope.numpy()
    assert first[0] == 0 and last[0] == count - 1  # the root holds everything
    # Walk the whole tree, opening every node: each leaf once, in key order; each node once.
    leaves, visited, node = [], [], 0
    while node != 2147483647:
        if node < 0:
            leaves.append(-node - 1)
            node = rope[-node - 1]
        else:
            visited.append(node)
            node = left[node]
    assert leaves == list(range(count))
    assert sorted(visited) == list(range(count - 1))
    # Ropes skip exactly a subtree: the walk resumes at the particle after its last one.
    for k in range(count - 1):
        nxt = rope[last[k]]
        if last[k] == count - 1:
            assert nxt == 2147483647  # nothing after the last particle: the walk ends
        else:
            assert (first[nxt] if nxt >= 0 else -nxt - 1) == last[k] + 1
    # Mass, centre of mass, quadrupole and opening radius of every node (prefix-sum and direct ones).
    sizes = last - first + 1
    assert np.any(sizes > gravity_tree.DIRECT_MOMENT_COUNT) and np.any(sizes <= gravity_tree.DIRECT_MOMENT_COUNT)
    com, mass = tree.node_com.numpy(), tree.node_mass.numpy()
    quad, open2 = tree.node_quad.numpy(), tree.node_open2.numpy()
    for k in range(count - 1):
        members = slice(first[k], last[k] + 1)
        mk = m[members].sum()
        ck = (m[members, None] * x[members]).sum(0) / mk
        s = x[members] - ck
        qk = np.einsum("i,ia,ib->ab", m[members], s, s)
        assert mass[k] == pytest.approx(mk, rel=1e-12)
        np.testing.assert_allclose(com[k], ck, rtol=0, atol=1e-10 * (1.0 + np.abs(ck).max()))
        np.testing.assert_allclose(quad[k], qk, rtol=0, atol=1e-9 * (1.0 + np.abs(qk).max()))
        # every member lies within b_max of the centre of mass: b_max <= theta * opening radius
        assert np.max(np.linalg.norm(s, axis=1)) <= theta * math.sqrt(open2[k]) * (1.0 + 1e-12)


def _cold_sphere(count, seed=3):
    positions = _uniform_sphere(count, seed)
    return positions, np.zeros_like(positions), np.full(count, 1.0 / count)


def _collapse(method, positions, velocities, masses):
    gravity = GravityConfig(self_gravity=True, method=method, softening=0.05)
    return Simulation.from_arrays(positions, velocities, masses, 0.0, 0.15, box_lower=[-2.0] * 3,
                                  box_upper=[2.0] * 3, periodic=[False] * 3, precision="float64", device="cpu",
                                  gravity=gravity)


def test_cold_collapse_through_simulation_conserves_energy_and_follows_direct():
    # A pressureless uniform sphere (R = 1, M = 1) falls in t_ff = pi / 2 sqrt(R^3 / 2 G M) = 1.11;
    # run to 0.6 t_ff (mean radius down by 25 %).
    positions, velocities, masses = _cold_sphere(600)
    tree = _collapse("tree", positions, velocities, masses)
    direct = _collapse("direct", positions, velocities, masses)
    assert tree.solver.gravity.tree is not None and direct.solver.gravity.tree is None
    addresses = {name: getattr(tree.solver.gravity.tree, name).ptr for name in vars(tree.solver.gravity.tree)
                 if isinstance(getattr(tree.solver.gravity.tree, name), wp.array)}
    e0 = tree.totals()["total_energy"]
    t_end = 0.6 * math.pi / 2.0 * math.sqrt(0.5)
    tree.advance_to(t_end)
    direct.advance_to(t_end)
    x_tree, x_direct = tree.get("position"), direct.get("position")
    assert np.all(np.isfinite(x_tree)) and np.all(np.isfinite(tree.get("velocity")))
    e_tree, e_direct = tree.totals(), direct.totals()
    assert e_tree["kinetic_energy"] > 0.1 * abs(e0)  # it really fell
    assert np.linalg.norm(x_tree, axis=1).mean() < 0.9 * np.linalg.norm(positions, axis=1).mean()
    # Energy: measured drift 1.2e-4 (tree) / 2.0e-4 (direct) of |E| over 25 steps.
    assert abs(e_tree["total_energy"] / e0 - 1.0) < 1e-3
    assert abs(e_direct["total_energy"] / e0 - 1.0) < 1e-3
    # Same trajectories to the tree's force error (~1 %): measured RMS offset 1.3e-3 R after falling 0.25 R.
    assert _rms(np.linalg.norm(x_tree - x_direct, axis=1)) < 3e-3
    # The tree's arrays were allocated once: same addresses after every step.
    for name, ptr in addresses.items():
        assert getattr(tree.solver.gravity.tree, name).ptr == ptr, name


def test_tree_kernels_are_built_only_when_chosen(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("a kernel of the other self-gravity method was generated")

    positions, velocities, masses = _cold_sphere(50)
    monkeypatch.setattr(gravity_tree, "tree_build_kernels", refuse)
    monkeypatch.setattr(gravity_tree, "tree_traversal_kernel", refuse)
    monkeypatch.setattr(gravity_tree.TreeGravity, "__init__", refuse)
    direct = _collapse("direct", positions, velocities, masses)
    direct.step(2)
    assert direct.solver.gravity.tree is None and direct.spec.gravity.method == "direct"
    monkeypatch.undo()
    monkeypatch.setattr(gravity_solver, "gravity_kernel", refuse)
    tree = _collapse("tree", positions, velocities, masses)
    tree.step(2)
    assert tree.solver.gravity._kernel is None and tree.spec.gravity.method == "tree"
    terms = tree.spec.compiled_terms
    assert "self_gravity_tree:plummer" in terms and not any("direct" in t for t in terms)


def test_config_method_and_opening_angle():
    from warp_sph.config import load_config
    from warp_sph.schema import ConfigError

    def config(**gravity):
        return {"scene": {"type": "sedov", "dimension": 2, "resolution": 8}, "time": {"t_end": 0.01},
                "physics": {"gravity": {"self_gravity": True, **gravity}}, "run": {"device": "cpu"}}

    gravity = load_config(config(method="tree", opening_angle=0.3)).physics.gravity
    assert gravity.method == "tree" and gravity.opening_angle == 0.3
    assert load_config(config()).physics.gravity.method == "direct"
    with pytest.raises(ConfigError, match=r"'physics\.gravity\.method' = 'barnes_hut': must be one of .*'tree'"):
        load_config(config(method="barnes_hut"))
    for bad in (0.0, 1.5, -0.5):
        with pytest.raises(ConfigError, match=r"'physics\.gravity\.opening_angle' = .*: must be in \(0\.0, 1\.0\]"):
            load_config(config(method="tree", opening_angle=bad))
    with pytest.raises(ConfigError, match=r"physics\.gravity\.opening_angle"):
        load_config(config(method="tree", opening_angle="wide"))


def test_tree_options_validation_names_the_key():
    positions = np.array([[0.0, 0.0], [1.0, 0.0]])
    kwargs = dict(box_lower=[-2, -2], box_upper=[2, 2], periodic=[False, False], device="cpu")
    with pytest.raises(ValueError, match=r"'physics\.gravity\.method' = 'tree': 'tree' chooses the self-gravity solver"):
        Simulation.from_arrays(positions, np.zeros_like(positions), [1.0, 1.0], 0.0, 0.1,
                               gravity=dict(external="uniform", g=(0.0, -1.0), method="tree"), **kwargs)
    with pytest.raises(ValueError, match=r"'physics\.gravity\.opening_angle' = 2\.0: must be in \(0\.0, 1\.0\]"):
        Simulation.from_arrays(positions, np.zeros_like(positions), [1.0, 1.0], 0.0, 0.1,
                               gravity=dict(self_gravity=True, method="tree", opening_angle=2.0), **kwargs)
    with pytest.raises(ValueError, match=r"'physics\.gravity\.method' = 'octree': must be one of 'direct', 'tree'"):
        Simulation.from_arrays(positions, np.zeros_like(positions), [1.0, 1.0], 0.0, 0.1,
                               gravity=dict(self_gravity=True, method="octree"), **kwargs)
    with pytest.raises(ValueError, match=r"'physics\.gravity\.method' = 'tree': needs dimension 2 or 3"):
        Simulation.from_arrays(np.array([[0.0], [1.0]]), np.zeros((2, 1)), [1.0, 1.0], 0.0, 0.1, box_lower=[-2],
                               box_upper=[2], periodic=[False], device="cpu",
                               gravity=GravityConfig(self_gravity=True, method="tree"))
