"""InitialConditions / Simulation.from_arrays: impossible particle data is refused with the field and the
index; tiny and degenerate (coincident) particle sets still step without NaN."""

from __future__ import annotations

import re

import numpy as np
import pytest

from warp_sph.simulation import InitialConditions, Simulation
from warp_sph.initial_conditions import Domain

N = 4
L = 1.0
H = 0.1  # support 2h = 0.2: the 1D periodic box is 5 supports long


def arrays(**changes):
    x = (np.arange(N) + 0.5) * L / N
    data = dict(
        positions=x.reshape(-1, 1),
        velocities=np.zeros((N, 1)),
        masses=np.full(N, L / N),
        entropies=np.ones(N),
        smoothing_length=np.full(N, H),
    )
    data.update(changes)
    return data


def build(integrator="leapfrog", viscosity=None, **changes):
    d = arrays(**changes)
    return Simulation.from_arrays(
        d["positions"], d["velocities"], d["masses"], d["entropies"], d["smoothing_length"],
        box_lower=[0.0], box_upper=[L], periodic=[True], integrator=integrator, viscosity=viscosity, device="cpu",
    )


def with_value(name, index, value):
    a = arrays()[name].astype(float)
    a[index] = value
    return {name: a}


BAD = {
    "zero_mass": (with_value("masses", 2, 0.0), r"masses\[2\] = 0\.0: must be > 0"),
    "negative_mass": (with_value("masses", 1, -1.0), r"masses\[1\] = -1\.0: must be > 0"),
    "nan_mass": (with_value("masses", 3, np.nan), r"masses\[3\] = nan: must be finite"),
    "negative_entropy": (with_value("entropies", 3, -0.5), r"entropies\[3\] = -0\.5: must be >= 0"),
    "inf_entropy": (with_value("entropies", 0, np.inf), r"entropies\[0\] = inf: must be finite"),
    "zero_h": (with_value("smoothing_length", 1, 0.0), r"smoothing_lengths\[1\] = 0\.0: must be > 0"),
    "negative_scalar_h": ({"smoothing_length": -0.1}, r"smoothing_lengths\[0\] = -0\.1: must be > 0 \(4 particles"),
    "nan_h": (with_value("smoothing_length", 2, np.nan), r"smoothing_lengths\[2\] = nan: must be finite"),
    "nan_position": (with_value("positions", 1, np.nan), r"positions\[1\] = \[nan\]: must be finite"),
    "inf_velocity": (with_value("velocities", 2, np.inf), r"velocities\[2\] = \[inf\]: must be finite"),
    "positions_wrong_dimension": ({"positions": np.zeros((N, 2))}, r"positions: expected shape \(N, 1\), got \(4, 2\)"),
    "velocities_too_few_rows": ({"velocities": np.zeros((N - 1, 1))}, r"velocities: expected 4 rows"),
    "masses_wrong_length": ({"masses": np.ones(N + 1)}, r"masses: expected shape \(4,\), got \(5,\)"),
    "entropies_2d": ({"entropies": np.ones((N, 2))}, r"entropies: expected shape \(4,\), got \(4, 2\)"),
    "h_wrong_length": ({"smoothing_length": np.full(2, H)}, r"smoothing_lengths: expected shape \(4,\), got \(2,\)"),
    "zero_particles": (
        {"positions": np.zeros((0, 1)), "velocities": np.zeros((0, 1)), "masses": np.zeros(0),
         "entropies": np.zeros(0), "smoothing_length": np.zeros(0)},
        r"no particles",
    ),
}


@pytest.mark.parametrize("changes, message", list(BAD.values()), ids=list(BAD))
def test_from_arrays_rejects(changes, message):
    with pytest.raises(ValueError, match=message):
        build(**changes)


@pytest.mark.parametrize("changes, message", [BAD["negative_entropy"], BAD["nan_position"], BAD["zero_particles"]],
                         ids=["negative_entropy", "nan_position", "zero_particles"])
def test_initial_conditions_rejects(changes, message):
    d = arrays(**changes)
    with pytest.raises(ValueError, match=message):
        InitialConditions(d["positions"], d["velocities"], d["masses"], d["entropies"], d["smoothing_length"],
                          Domain((0.0,), (L,), (True,)))


def test_frozen_wrong_length():
    d = arrays()
    with pytest.raises(ValueError, match=r"frozen: expected 4 entries, got 3"):
        InitialConditions(d["positions"], d["velocities"], d["masses"], d["entropies"], d["smoothing_length"],
                          Domain((0.0,), (L,), (True,)), frozen=np.zeros(3, dtype=bool))


def test_rejection_names_first_bad_index_and_count():
    masses = np.full(N, L / N)
    masses[[1, 3]] = 0.0
    with pytest.raises(ValueError) as info:
        build(masses=masses)
    assert re.search(r"masses\[1\]", str(info.value)) and "2 particles fail" in str(info.value)


def test_cold_gas_at_rest_has_no_cfl_step_and_says_so():
    """Entropy 0 is allowed (p = 0), but with no signal velocity there is no CFL time step: step()
    stops with a clear message instead of taking an infinite step, and nothing becomes NaN."""
    sim = build(entropies=np.zeros(N))
    with pytest.raises(RuntimeError, match="no time-step constraint"):
        sim.step(2)
    assert sim.time == 0.0
    np.testing.assert_allclose(sim.get("position"), arrays()["positions"])


def test_cold_gas_at_rest_advances_to_a_stop_time():
    """With a stop time, free particles step straight to it (exact for particles that do not interact)."""
    sim = build(entropies=np.zeros(N))
    sim.advance_to(0.5)
    assert sim.time == 0.5
    np.testing.assert_array_equal(sim.get("velocity"), 0.0)
    np.testing.assert_allclose(sim.get("position"), arrays()["positions"])


def assert_finite(sim):
    for name in ("position", "velocity", "entropy", "density", "pressure"):
        values = sim.get(name)
        assert np.all(np.isfinite(values)), (name, values)
    assert np.all(sim.get("density") > 0)


def one_d(positions, velocities, **kwargs):
    n = len(positions)
    return Simulation.from_arrays(
        np.reshape(positions, (n, 1)), np.reshape(velocities, (n, 1)), np.full(n, 0.1), np.ones(n), H,
        box_lower=[0.0], box_upper=[L], periodic=[True], device="cpu", **kwargs,
    )


def test_single_particle_moves_freely():
    sim = one_d([0.5], [0.3], integrator="leapfrog")
    sim.step(5)
    assert_finite(sim)
    assert sim.time > 0
    # Alone in the box, it feels no force: constant velocity, density = m W(0) = m * 2 / (3 h).
    np.testing.assert_allclose(sim.get("velocity"), [[0.3]], rtol=1e-6)
    np.testing.assert_allclose(sim.get("position"), [[0.5 + 0.3 * sim.time]], rtol=1e-5)
    np.testing.assert_allclose(sim.get("density"), [0.1 * 2.0 / (3.0 * H)], rtol=1e-5)


def test_two_particles_repel_symmetrically():
    # 0.15 apart: inside each other's support (2h = 0.2), so pressure pushes them apart.
    sim = one_d([0.425, 0.575], [0.0, 0.0], integrator="leapfrog")
    sim.step(5)
    assert_finite(sim)
    x = sim.get("position")[:, 0]
    v = sim.get("velocity")[:, 0]
    assert x[1] - x[0] > 0.15
    assert v[0] < 0 < v[1]
    assert abs(v[0] + v[1]) <= 1e-6 * abs(v[1])  # momentum stays zero
    np.testing.assert_allclose(x[0] + x[1], 1.0, rtol=1e-6)  # symmetric about the centre


@pytest.mark.parametrize(
    "velocities, options",
    [
        ([0.0, 0.0], {"integrator": "leapfrog"}),
        ([0.1, -0.1], {"integrator": "leapfrog"}),
        ([0.1, -0.1], {"viscosity": {"model": "monaghan_gingold"}}),
        ([0.1, -0.1], {"viscosity": {"model": "signal_velocity", "beta": 3.0}}),
    ],
    ids=["at-rest", "approaching", "monaghan_gingold", "signal_velocity"],
)
def test_coincident_particles_stay_finite(velocities, options):
    sim = one_d([0.5, 0.5], velocities, **options)
    sim.check_finite()
    sim.step(5)
    assert_finite(sim)
    v = sim.get("velocity")[:, 0]
    assert abs(v[0] + v[1]) <= 1e-6  # equal masses: momentum stays zero
    if velocities == [0.0, 0.0]:
        np.testing.assert_array_equal(v, 0.0)
        np.testing.assert_array_equal(sim.get("position")[:, 0], 0.5)
