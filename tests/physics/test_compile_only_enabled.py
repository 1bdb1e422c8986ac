"""A scene pays only for the physics it enables: the inviscid force sweep's generated C++ holds no
viscosity code, and optional state arrays exist only when a term or the integrator needs them.

The generated source is read from Warp's kernel cache after loading the kernel's module (each
package kernel is its own module, module="unique"): <cache>/<module id>/<module id>.cpp.
"""

import re
from pathlib import Path

import numpy as np
import pytest
import warp as wp

from warp_sph.physics.forces import force_kernel
from warp_sph.physics.spec import declared_fields
from warp_sph.simulation import Simulation
from warp_sph.state import CORE_FIELDS

VISCOSITY = {"model": "monaghan_gingold", "alpha": 1.0, "beta": 2.0}
# entropy_rate, frozen, start_*, the terms' fields ...
OPTIONAL = tuple(sorted(declared_fields() - {f.name for f in CORE_FIELDS}))


def _generated_source(kernel, device):
    """The C++ Warp generated for `kernel` on the CPU, with // comments (echoed Python) removed.

    Reads the module variant that launches used (CPU launches may use another block_dim than the
    module default, and each variant has its own hash), so no extra compile happens.
    """
    module = kernel.module
    loaded = [e for e in module.execs.values() if e is not None and getattr(e.device, "is_cpu", False)]
    if loaded:
        block_dim = loaded[0].block_dim
    else:
        block_dim = 1
        module.load(wp.get_device(device), block_dim)
    ident = module.get_module_identifier(block_dim)
    module_dir = Path(wp.config.kernel_cache_dir) / ident
    path = module_dir / f"{ident}.cpp"
    if not path.exists():  # tolerate a different file naming in the cache
        candidates = sorted(module_dir.glob("*.cpp"))
        assert candidates, f"no generated source in {module_dir}"
        path = candidates[0]
    source = path.read_text()
    assert kernel.func.__name__ in source
    return re.sub(r"//[^\n]*", "", source)


def _kernel_body(source):
    """The CPU forward entry of the kernel: after all struct and wp.func definitions."""
    start = source.find("_cpu_kernel_forward(")
    assert start >= 0, "kernel forward function not found in the generated source"
    return source[start:]


def _small_2d(device, viscous, integrator="auto", frozen=None):
    rng = np.random.default_rng(0)
    n_side = 8
    g = (np.arange(n_side) + 0.5) / n_side
    x = np.stack(np.meshgrid(g, g, indexing="ij"), axis=-1).reshape(-1, 2)
    n = len(x)
    return Simulation.from_arrays(
        x, rng.normal(0.0, 0.1, (n, 2)), np.full(n, 1.0 / n), np.ones(n), 1.2 / n_side,
        box_lower=(0.0, 0.0), box_upper=(1.0, 1.0), periodic=(True, True),
        viscosity=VISCOSITY if viscous else None, integrator=integrator, frozen=frozen,
        precision="float64", device=device,
    )


@pytest.fixture(scope="module")
def sims(device):
    return {"inviscid": _small_2d(device, False), "viscous": _small_2d(device, True)}


def test_inviscid_force_kernel_has_no_viscosity_code(sims, device):
    inviscid, viscous = sims["inviscid"], sims["viscous"]
    assert inviscid.spec.viscosity is None and viscous.spec.viscosity.model == "monaghan_gingold"
    assert inviscid.spec != viscous.spec
    k_inviscid, k_viscous = force_kernel(inviscid.spec), force_kernel(viscous.spec)
    # the simulations really run these kernels
    assert inviscid.solver._forces is k_inviscid and viscous.solver._forces is k_viscous
    src_inviscid = _generated_source(k_inviscid, device)
    src_viscous = _generated_source(k_viscous, device)
    body_inviscid, body_viscous = _kernel_body(src_inviscid), _kernel_body(src_viscous)
    # The viscosity wp.funcs are neither defined nor called; the viscosity parameters are never read
    # and no entropy rate is stored (the parameter struct still declares them: shared layout).
    assert "pi_ij" not in src_inviscid and "viscosity_functions" not in src_inviscid
    assert ".viscosity" not in body_inviscid
    assert ".viscosity" in body_viscous
    assert "pi_ij" in src_viscous and "viscosity_functions__locals__pair" in body_viscous
    assert "entropy_rate" not in _stores(body_inviscid)
    assert "entropy_rate" in _stores(body_viscous)
    assert {"acceleration", "signal_velocity"} <= _stores(body_inviscid)
    # and the inviscid kernel is the smaller one
    assert len(body_inviscid) < len(body_viscous)


def _stores(body):
    """Names of the arrays the kernel writes: a kernel argument's, or a struct member's (the sweeps'
    `fields.<group>.<field>`: `var_k = &((var_s).name); var_m = wp::load(var_k); array_store(var_m ...`)."""
    members = dict(re.findall(r"var_(\w+) = &\(\(var_\w+\)\.(\w+)\);", body))
    loaded = {m: members[k] for m, k in re.findall(r"var_(\w+) = wp::load\(var_(\w+)\);", body) if k in members}
    return {loaded.get(name, name) for name in re.findall(r"array_store\(\s*var_(\w+)", body)}


def _reads(body, name):
    """The kernel takes array `name`: as a kernel argument, or as a member of the sweeps' `fields` struct."""
    return (re.search(r"\(\s*var_" + name + r"\s*,", body) is not None
            or re.search(r"&\(\(var_\w+\)\." + name + r"\)", body) is not None)


def _members_read(source):
    """Struct members the generated code takes (the integrated fields' arrays: value, rate, start ...)."""
    return set(re.findall(r"&\(\(var_\w+\)\.(\w+)\)", source))


def test_update_kernels_touch_entropy_only_with_viscosity(sims, device, configs_dir):
    inviscid, viscous = sims["inviscid"], sims["viscous"]
    inviscid.step()
    viscous.step()
    # the update kernels these runs launch (leapfrog: kick-drift, kick; rk2: predict, correct)
    kick_drift, kick = inviscid.integrator._kick_drift, inviscid.integrator._kick
    predict, correct = viscous.integrator._predict, viscous.integrator._correct
    source = {k: _generated_source(k, device) for k in (kick_drift, kick, predict, correct)}
    body = {k: _kernel_body(s) for k, s in source.items()}
    # The integrated fields come from the Field declarations: the entropy, once its rate exists.
    assert inviscid.integrator.evolution.integrated == ()
    assert [f.name for f, _ in viscous.integrator.evolution.integrated] == ["entropy"]
    assert _stores(body[kick_drift]) == {"position", "velocity"}
    assert _stores(body[kick]) == {"velocity"}
    assert not _members_read(source[kick]) and not _members_read(source[kick_drift])
    assert _stores(body[predict]) >= {"position", "velocity"}
    assert _stores(body[correct]) == {"position", "velocity"}
    assert {"start", "rate", "value"} <= _members_read(source[correct])
    assert "raised_to" not in _members_read(source[correct]) and "lower" not in _members_read(source[correct])
    # frozen buffers are a compile-time option too: only a scene with buffers reads the flags
    assert not _reads(body[kick], "frozen") and not _reads(body[correct], "frozen")
    sod = Simulation.from_config(configs_dir / "sod.toml", overrides=["run.device=cpu", "scene.resolution=200"])
    sod.step()
    sod_correct = sod.integrator._correct
    assert sod.spec.frozen_particles
    assert _reads(_kernel_body(_generated_source(sod_correct, device)), "frozen")


def test_optional_state_is_allocated_only_when_needed(sims, device, configs_dir):
    inviscid, viscous = sims["inviscid"], sims["viscous"]
    assert inviscid.integrator.scheme == "leapfrog"
    assert {"entropy_rate", "start_position", "start_velocity", "start_entropy", "frozen"} <= set(OPTIONAL)
    for name in OPTIONAL:
        assert getattr(inviscid.state, name) is None, name
        with pytest.raises(KeyError):
            inviscid.get(name)
    assert viscous.integrator.scheme == "rk2"
    for name in ("entropy_rate", "start_position", "start_velocity", "start_entropy"):
        array = getattr(viscous.state, name)
        assert array is not None and array.shape[0] == viscous.state.particle_count, name
    assert viscous.state.frozen is None
    # rk2 without viscosity: the rk2 scratch arrays, but no entropy rate
    rk2_inviscid = _small_2d(device, False, integrator="rk2")
    assert rk2_inviscid.state.entropy_rate is None and rk2_inviscid.state.start_entropy is not None
    # a frozen mask with no frozen particle is not a buffer: nothing allocated
    n = inviscid.state.particle_count
    assert _small_2d(device, False, frozen=np.zeros(n, dtype=bool)).state.frozen is None
    # a scene with buffers gets the frozen flags (and Sod is viscous: rk2 arrays too)
    sod = Simulation.from_config(configs_dir / "sod.toml", overrides=["run.device=cpu", "scene.resolution=200"])
    assert sod.state.frozen is not None and sod.get("frozen").sum() > 0
    assert sod.state.entropy_rate is not None and sod.state.start_position is not None
    assert inviscid.state.memory_bytes() < viscous.state.memory_bytes()


def test_integral_gradient_code_only_when_chosen(sims, device):
    # The density sweep writes the IA matrix and the force sweep reads it only with smoothing.gradient = "integral".
    kernel_run = sims["viscous"]
    x, v = kernel_run.get("position"), kernel_run.get("velocity")
    integral_run = Simulation.from_arrays(
        x, v, kernel_run.get("mass"), kernel_run.get("entropy"), kernel_run.get("smoothing_length"),
        box_lower=(0.0, 0.0), box_upper=(1.0, 1.0), periodic=(True, True), viscosity=VISCOSITY,
        gradient="integral", precision="float64", device=device)
    assert not kernel_run.spec.integral_gradient and integral_run.spec.integral_gradient
    for run, present in ((kernel_run, False), (integral_run, True)):
        density_body = _kernel_body(_generated_source(run.solver._density, device))
        force_body = _kernel_body(_generated_source(run.solver._forces, device))
        assert ("gradient_matrix" in _stores(density_body)) == present
        assert _reads(force_body, "gradient_matrix") == present
        assert ("integral_gradient_functions" in force_body) == present


def test_pressure_entropy_code_only_when_chosen(configs_dir, device):
    # The weights, their grad-h terms and Hopkins' pair factors are generated only for physics.formulation = "pressure_entropy".
    for formulation, present in (("density_entropy", False), ("pressure_entropy", True)):
        run = Simulation.from_config(configs_dir / "square_contact.toml", overrides=[
            "run.device=cpu", "scene.resolution=16", f"physics.formulation={formulation}"])
        assert run.spec.pressure_entropy == present
        density_body = _kernel_body(_generated_source(run.solver._density, device))
        force_body = _kernel_body(_generated_source(run.solver._forces, device))
        assert ({"entropy_weight", "pressure_grad_h"} <= _stores(density_body)) == present
        assert _reads(force_body, "entropy_weight") == present
        assert ("pressure_entropy_functions" in force_body) == present
        assert (getattr(run.state, "entropy_weight") is not None) == present
