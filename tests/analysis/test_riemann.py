"""Tests for the exact ideal-gas Riemann solver (Toro 2009, ch. 4), gamma = 1.4, x0 = 0.5 on [0, 1]."""

import math
import warnings

import numpy as np
import pytest

from warp_sph.analysis.riemann import ExactRiemannSolution, RiemannState, internal_energy

GAMMA = 1.4
X0 = 0.5

# Toro (2009) Table 4.2 (initial data, output time) and Table 4.3 (star states), given as
# strings so the tolerance can respect the number of published digits.
TORO_TESTS = {
    1: ((1.0, 0.0, 1.0), (0.125, 0.0, 0.1), 0.25, ("0.30313", "0.92745", "0.42632", "0.26557"), ("rarefaction", "shock")),
    2: ((1.0, -2.0, 0.4), (1.0, 2.0, 0.4), 0.15, ("0.00189", "0.00000", "0.02185", "0.02185"), ("rarefaction", "rarefaction")),
    3: ((1.0, 0.0, 1000.0), (1.0, 0.0, 0.01), 0.012, ("460.894", "19.5975", "0.57506", "5.99924"), ("rarefaction", "shock")),
    4: ((1.0, 0.0, 0.01), (1.0, 0.0, 100.0), 0.035, ("46.0950", "-6.19633", "5.99242", "0.57511"), ("shock", "rarefaction")),
    5: ((5.99924, 19.5975, 460.894), (5.99242, -6.19633, 46.0950), 0.035, ("1691.64", "8.68975", "14.2823", "31.0426"), ("shock", "shock")),
}

VACUUM_CASES = {
    "right_vacuum": ((1.0, 0.0, 1.0), (0.0, 0.0, 0.0), 0.05),
    "left_vacuum": ((0.0, 0.0, 0.0), (1.0, 0.0, 1.0), 0.05),
    "generated_vacuum": ((1.0, -4.0, 0.4), (1.0, 4.0, 0.4), 0.1),
}


def solve(left, right, gamma=GAMMA):
    return ExactRiemannSolution(RiemannState(*left), RiemannState(*right), gamma, x0=X0)


def assert_matches_published(value, published, rtol=1e-4):
    """|value - published| within rtol, or within half a unit of the last published digit."""
    decimals = len(published.split(".")[1]) if "." in published else 0
    tol = max(rtol * abs(float(published)), 0.5 * 10.0**-decimals)
    assert abs(value - float(published)) <= tol, f"{value!r} vs published {published}"


def sound_speed(rho, p):
    return np.sqrt(GAMMA * p / rho)


def total_energy(rho, u, p):
    return 0.5 * rho * u**2 + p / (GAMMA - 1.0)


@pytest.mark.parametrize("test_id", sorted(TORO_TESTS))
def test_star_state_matches_toro_table(test_id):
    left, right, _, published, _ = TORO_TESTS[test_id]
    sol = solve(left, right)
    p_star, u_star, rho_l, rho_r = published
    assert_matches_published(sol.star_pressure, p_star)
    assert_matches_published(sol.star_velocity, u_star)
    assert_matches_published(sol.star_density_left, rho_l)
    assert_matches_published(sol.star_density_right, rho_r)
    assert not sol.generates_vacuum


@pytest.mark.parametrize("test_id", sorted(TORO_TESTS))
def test_wave_types(test_id):
    left, right, _, _, (left_wave, right_wave) = TORO_TESTS[test_id]
    sol = solve(left, right)
    assert (sol.left_wave, sol.right_wave) == (left_wave, right_wave)
    speeds = list(sol.wave_speeds().values())
    assert speeds == sorted(speeds), sol.wave_speeds()


def test_sod_rankine_hugoniot_across_shock():
    sol = solve(*TORO_TESTS[1][:2])
    shock = sol.wave_speeds()["right_shock"]
    t = 0.2
    eps = 1e-9
    (rho_a, rho_b), (u_a, u_b), (p_a, p_b) = sol.sample(np.array([X0 + shock * t - eps, X0 + shock * t + eps]), t)
    assert rho_a == pytest.approx(sol.star_density_right, rel=1e-12)
    assert rho_b == pytest.approx(0.125, rel=1e-12)
    # Shock-frame fluxes of mass, momentum and energy must be continuous.
    w_a, w_b = u_a - shock, u_b - shock
    assert rho_a * w_a == pytest.approx(rho_b * w_b, rel=1e-10)
    assert rho_a * w_a**2 + p_a == pytest.approx(rho_b * w_b**2 + p_b, rel=1e-10)
    h_a = 0.5 * w_a**2 + GAMMA / (GAMMA - 1.0) * p_a / rho_a
    h_b = 0.5 * w_b**2 + GAMMA / (GAMMA - 1.0) * p_b / rho_b
    assert h_a == pytest.approx(h_b, rel=1e-10)
    # The sampled profile must actually jump at the reported shock position.
    x = np.linspace(0.0, 1.0, 100001)
    rho, _, _ = sol.sample(x, t)
    right_part = x > X0 + 1.2 * t  # beyond the contact (u* ~ 0.93)
    i = np.argmax(np.abs(np.diff(rho[right_part])))
    assert abs(x[right_part][i] - (X0 + shock * t)) <= 2 * (x[1] - x[0])


def test_sod_rarefaction_is_isentropic_and_simple():
    sol = solve(*TORO_TESTS[1][:2])
    speeds = sol.wave_speeds()
    s = np.linspace(speeds["left_head"], speeds["left_tail"], 201)[1:-1]
    rho, u, p = sol.sample_speed(s)
    assert np.ptp(rho) > 0.4  # really inside a fan, not a constant state
    np.testing.assert_allclose(p / rho**GAMMA, 1.0 / 1.0**GAMMA, rtol=1e-12)
    c = sound_speed(rho, p)
    # Left fan: u - c is the characteristic speed s and the Riemann invariant u + 2c/(g-1) is uniform.
    np.testing.assert_allclose(u - c, s, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(u + 2.0 * c / (GAMMA - 1.0), 2.0 * math.sqrt(GAMMA) / (GAMMA - 1.0), rtol=1e-12)


def test_transonic_rarefaction_is_sonic_at_x0():
    # Toro's modified Sod problem (ch. 6 test 1): the left fan straddles s = 0.
    sol = solve((1.0, 0.75, 1.0), (0.125, 0.0, 0.1))
    speeds = sol.wave_speeds()
    assert speeds["left_head"] < 0.0 < speeds["left_tail"]
    rho, u, p = sol.sample_speed(np.array([0.0]))
    assert u[0] == pytest.approx(sound_speed(rho[0], p[0]), rel=1e-12)
    assert 0.0 < u[0] < sol.star_velocity


@pytest.mark.parametrize("test_id", sorted(TORO_TESTS))
def test_far_field_returns_initial_states(test_id):
    left, right, t, _, _ = TORO_TESTS[test_id]
    sol = solve(left, right)
    speeds = sol.wave_speeds().values()
    x = np.concatenate([np.linspace(0.0, 0.02, 5), np.linspace(0.98, 1.0, 5)])
    assert X0 + min(speeds) * t > 0.02 and X0 + max(speeds) * t < 0.98
    rho, u, p = sol.sample(x, t)
    expected = np.array([left] * 5 + [right] * 5)
    np.testing.assert_array_equal(np.stack([rho, u, p], axis=1), expected)


@pytest.mark.parametrize("case", sorted(TORO_TESTS) + sorted(VACUUM_CASES))
def test_integral_conservation(case):
    # Integrating the conservation laws over [0, 1] x [0, t] with the far-field states on the
    # boundary checks every wave (position and amplitude) at once.
    left, right, t = (TORO_TESTS[case][:3] if case in TORO_TESTS else VACUUM_CASES[case])
    sol = solve(left, right)
    x = np.linspace(0.0, 1.0, 400001)
    rho, u, p = sol.sample(x, t)
    assert rho[0] == left[0] and rho[-1] == right[0]

    def flux(r, v, q):
        return np.array([r * v, r * v**2 + q, v * (total_energy(r, v, q) + q)])

    def conserved(r, v, q):
        return np.array([r, r * v, total_energy(r, v, q)])

    dx = x[1] - x[0]
    integral = conserved(rho, u, p)
    integral = dx * (integral.sum(axis=1) - 0.5 * (integral[:, 0] + integral[:, -1]))
    initial = X0 * conserved(*left) + (1.0 - X0) * conserved(*right)
    expected = initial + t * (flux(*left) - flux(*right))
    scale = np.abs(initial) + t * (np.abs(flux(*left)) + np.abs(flux(*right))) + 1e-300
    assert np.all(np.abs(integral - expected) <= 1e-4 * scale.max()), (integral, expected)


@pytest.mark.parametrize("case", sorted(TORO_TESTS) + sorted(VACUUM_CASES))
def test_mirror_symmetry(case):
    left, right = TORO_TESTS[case][:2] if case in TORO_TESTS else VACUUM_CASES[case][:2]
    sol = solve(left, right)
    mirrored = solve((right[0], -right[1], right[2]), (left[0], -left[1], left[2]))
    assert mirrored.star_pressure == pytest.approx(sol.star_pressure, rel=1e-12)
    assert mirrored.star_velocity == pytest.approx(-sol.star_velocity, rel=1e-12, abs=1e-12)
    assert mirrored.star_density_left == pytest.approx(sol.star_density_right, rel=1e-12)
    assert (mirrored.left_wave, mirrored.right_wave) == (sol.right_wave, sol.left_wave)
    speeds = sol.wave_speeds().values()
    rng = np.random.default_rng(1234)
    s = rng.uniform(min(speeds) - 1.0, max(speeds) + 1.0, size=2000)
    rho, u, p = sol.sample_speed(s)
    rho_m, u_m, p_m = mirrored.sample_speed(-s)
    np.testing.assert_allclose(rho_m, rho, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(p_m, p, rtol=1e-12, atol=1e-14)
    vacuum = rho == 0.0  # velocity of an initial vacuum state is a convention, not physics
    np.testing.assert_allclose(u_m[~vacuum], -u[~vacuum], rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("case", sorted(VACUUM_CASES))
def test_vacuum_cases(case):
    left, right, t = VACUUM_CASES[case]
    sol = solve(left, right)
    x = np.linspace(0.0, 1.0, 20001)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no 0/0 or negative-base powers in the vacuum region
        rho, u, p = sol.sample(x, t)
    for arr in (rho, u, p):
        assert np.all(np.isfinite(arr))
    assert np.all(rho >= 0.0) and np.all(p >= 0.0)
    assert sol.star_pressure == 0.0
    assert sol.star_density_left == 0.0 and sol.star_density_right == 0.0

    speeds = sol.wave_speeds()
    c = math.sqrt(GAMMA * 1.0 / 1.0) if case != "generated_vacuum" else math.sqrt(GAMMA * 0.4)
    if case == "right_vacuum":
        assert (sol.left_wave, sol.right_wave, sol.generates_vacuum) == ("rarefaction", "vacuum", False)
        lo, hi = speeds["vacuum_front"], math.inf
        assert lo == pytest.approx(2.0 * c / (GAMMA - 1.0), rel=1e-12)
        fan_side = (x - X0) / t < lo
    elif case == "left_vacuum":
        assert (sol.left_wave, sol.right_wave, sol.generates_vacuum) == ("vacuum", "rarefaction", False)
        lo, hi = -math.inf, speeds["vacuum_front"]
        assert hi == pytest.approx(-2.0 * c / (GAMMA - 1.0), rel=1e-12)
        fan_side = (x - X0) / t > hi
    else:
        assert (sol.left_wave, sol.right_wave, sol.generates_vacuum) == ("rarefaction", "rarefaction", True)
        lo, hi = speeds["left_tail"], speeds["right_tail"]
        assert lo == pytest.approx(-4.0 + 2.0 * c / (GAMMA - 1.0), rel=1e-12)
        assert hi == pytest.approx(-lo, rel=1e-12)
        fan_side = ((x - X0) / t < lo) | ((x - X0) / t > hi)

    s = (x - X0) / t
    in_vacuum = (s > lo) & (s < hi)
    assert in_vacuum.sum() > 10
    assert np.all(rho[in_vacuum] == 0.0) and np.all(p[in_vacuum] == 0.0)
    assert np.all(rho[fan_side] > 0.0)
    # Density falls continuously to zero at the vacuum front(s).
    edges = [e for e in (lo, hi) if math.isfinite(e)]
    for e in edges:
        r_edge, _, _ = sol.sample_speed(np.array([e - 1e-6, e + 1e-6]))
        assert np.all(r_edge < 1e-4)
    # The fan next to the vacuum is isentropic with the non-vacuum state's entropy.
    gas = rho > 0.0
    entropy = p[gas] / rho[gas] ** GAMMA
    np.testing.assert_allclose(entropy, entropy[0], rtol=1e-9)


def test_123_problem_does_not_generate_vacuum_but_stronger_expansion_does():
    assert not solve((1.0, -2.0, 0.4), (1.0, 2.0, 0.4)).generates_vacuum
    assert solve((1.0, -4.0, 0.4), (1.0, 4.0, 0.4)).generates_vacuum


def test_cold_gas_collision_strong_shock_limit():
    # p = 0 on both sides: p* = (g+1)/2 rho u^2 and rho* = rho (g+1)/(g-1) exactly.
    sol = solve((1.0, 1.0, 0.0), (1.0, -1.0, 0.0))
    assert sol.star_pressure == pytest.approx(0.5 * (GAMMA + 1.0), rel=1e-10)
    assert sol.star_density_left == pytest.approx((GAMMA + 1.0) / (GAMMA - 1.0), rel=1e-10)
    assert sol.wave_speeds()["right_shock"] == pytest.approx(0.2, rel=1e-10)


def test_sample_at_time_zero_is_initial_step_and_keeps_shape():
    sol = solve(*TORO_TESTS[1][:2])
    x = np.array([[0.1, 0.49], [0.5, 0.9]])
    rho, u, p = sol.sample(x, 0.0)
    assert rho.shape == (2, 2)
    np.testing.assert_array_equal(rho, [[1.0, 1.0], [0.125, 0.125]])
    np.testing.assert_array_equal(p, [[1.0, 1.0], [0.1, 0.1]])
    np.testing.assert_array_equal(u, 0.0)
    assert sol.sample(x, 0.1)[0].shape == (2, 2)


def test_internal_energy():
    e = internal_energy(np.array([1.0, 0.0, 0.5]), np.array([0.4, 0.0, 0.2]), GAMMA)
    np.testing.assert_allclose(e, [1.0, 0.0, 1.0])


@pytest.mark.parametrize(
    "left, right, gamma, pattern",
    [
        ((1, 0, 1), (0.125, 0, 0.1), 1.0, r"gamma.*1\.0"),
        ((1, 0, 1), (0.125, 0, 0.1), 0.5, r"gamma.*0\.5"),
        ((1, 0, 1), (0.125, 0, 0.1), float("nan"), r"gamma.*nan"),
        ((-1, 0, 1), (0.125, 0, 0.1), GAMMA, r"left density.*-1\.0"),
        ((1, 0, 1), (0.125, 0, -0.1), GAMMA, r"right pressure.*-0\.1"),
        ((1, float("nan"), 1), (0.125, 0, 0.1), GAMMA, r"left velocity.*nan"),
        ((1, 0, float("inf")), (0.125, 0, 0.1), GAMMA, r"left pressure.*inf"),
        ((0, 0, 1), (0.125, 0, 0.1), GAMMA, r"left pressure.*vacuum"),
        ((0, 0, 0), (0, 0, 0), GAMMA, r"density"),
    ],
)
def test_bad_input_raises_value_error_naming_quantity(left, right, gamma, pattern):
    with pytest.raises(ValueError, match=pattern):
        solve(left, right, gamma)


def test_negative_time_raises():
    with pytest.raises(ValueError, match="time"):
        solve(*TORO_TESTS[1][:2]).sample(np.array([0.5]), -0.1)
