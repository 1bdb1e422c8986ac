"""Exact solution of the Riemann problem for the 1D Euler equations of an ideal gas.

Equations solved::

    rho_t + (rho u)_x             = 0
    (rho u)_t + (rho u^2 + p)_x   = 0
    E_t + (u (E + p))_x           = 0,      E = rho u^2 / 2 + p / (gamma - 1)

with the piecewise-constant initial data W(x, 0) = W_L for x < x0 and W_R for x >= x0,
W = (rho, u, p).  The solution is self-similar in s = (x - x0) / t.

Method (Toro, E. F., *Riemann Solvers and Numerical Methods for Fluid Dynamics*,
3rd ed., Springer 2009, chapter 4):

* the star pressure p* is the root of f(p) = f_L(p) + f_R(p) + (u_R - u_L), where f_K is the
  shock (Rankine-Hugoniot) branch for p > p_K and the isentropic rarefaction branch for
  p <= p_K (section 4.2-4.3);
* the root is found by Newton-Raphson started from Toro's adaptive PVRS / two-rarefaction /
  two-shock guess (section 4.3.2 and 9.5.1), safeguarded by a bracket;
* the full wave pattern (shocks, rarefaction fans including transonic ones, contact) is
  sampled at arbitrary speeds (section 4.5);
* vacuum: vacuum right state, vacuum left state, and vacuum generated when
  2 (c_L + c_R) / (gamma - 1) <= u_R - u_L (section 4.6).

Conventions in vacuum regions: density and pressure are 0.  Velocity is physically undefined
there; for a vacuum *initial* state the region reports that state's velocity (so t = 0 and the
far field reproduce the input), and inside a *generated* vacuum it reports u = s, which joins
the tails of the two fans continuously.

numpy only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["RiemannState", "ExactRiemannSolution", "internal_energy"]

SHOCK = "shock"
RAREFACTION = "rarefaction"
VACUUM = "vacuum"

_NEWTON_RTOL = 1e-13
_NEWTON_MAX_ITER = 200


@dataclass(frozen=True)
class RiemannState:
    """Primitive state (rho, u, p) on one side of the initial discontinuity."""

    density: float
    velocity: float
    pressure: float


def _validate_gamma(gamma) -> float:
    try:
        g = float(gamma)
    except (TypeError, ValueError):
        raise ValueError(f"gamma must be a real number, got {gamma!r}") from None
    if not math.isfinite(g) or g <= 1.0:
        raise ValueError(f"gamma must be finite and > 1, got {g!r}")
    return g


def _validate_state(state, side: str) -> RiemannState:
    if not isinstance(state, RiemannState):
        try:
            state = RiemannState(*state)
        except TypeError:
            raise TypeError(
                f"{side} state must be a RiemannState or a (density, velocity, pressure) "
                f"sequence, got {state!r}"
            ) from None
    values = {}
    for name in ("density", "velocity", "pressure"):
        raw = getattr(state, name)
        try:
            v = float(raw)
        except (TypeError, ValueError):
            raise ValueError(f"{side} {name} must be a real number, got {raw!r}") from None
        if not math.isfinite(v):
            raise ValueError(f"{side} {name} must be finite, got {v!r}")
        if name != "velocity" and v < 0.0:
            raise ValueError(f"{side} {name} must be >= 0, got {v!r}")
        values[name] = v
    if values["density"] == 0.0 and values["pressure"] != 0.0:
        # A massless gas with pressure has infinite sound speed: not a valid vacuum.
        raise ValueError(
            f"{side} pressure must be 0 for a vacuum state (density 0), got {values['pressure']!r}"
        )
    return RiemannState(values["density"], values["velocity"], values["pressure"])


def internal_energy(density, pressure, gamma):
    """Specific internal energy e = p / ((gamma - 1) rho) of an ideal gas; 0 where rho == 0."""
    g = _validate_gamma(gamma)
    rho = np.asarray(density, dtype=float)
    p = np.asarray(pressure, dtype=float)
    rho_b, p_b = np.broadcast_arrays(rho, p)
    out = np.zeros(rho_b.shape, dtype=float)
    mask = rho_b != 0.0
    out[mask] = p_b[mask] / ((g - 1.0) * rho_b[mask])
    return out[()] if out.ndim == 0 else out


@dataclass(frozen=True)
class _Side:
    """One side of the wave pattern, expressed in the frame where that side is on the LEFT.

    The right side is stored mirrored (u -> -u, speeds -> -speeds) so a single sampling
    routine serves both sides; the mirror maps a right-facing wave exactly onto a left one.
    """

    rho: float
    u: float
    p: float
    c: float
    wave: str
    p_star: float
    u_star: float
    rho_star: float
    c_star: float
    shock_speed: float  # only meaningful for wave == SHOCK


class ExactRiemannSolution:
    """Exact solution of the ideal-gas Riemann problem (Toro 2009, ch. 4, incl. vacuum §4.6).

    Attributes after construction: ``star_pressure``, ``star_velocity``,
    ``star_density_left``, ``star_density_right``, ``left_wave``, ``right_wave``
    (``"shock" | "rarefaction" | "vacuum"``), ``generates_vacuum`` (True only when the
    pressure positivity condition fails and vacuum forms between two non-vacuum states),
    plus ``left``, ``right``, ``gamma``, ``x0``.

    In vacuum cases ``star_pressure`` and both star densities are 0; ``star_velocity`` is the
    vacuum front speed for a vacuum initial state and the midpoint of the vacuum region for
    generated vacuum.
    """

    def __init__(self, left: RiemannState, right: RiemannState, gamma: float, x0: float = 0.5):
        self.gamma = _validate_gamma(gamma)
        self.left = _validate_state(left, "left")
        self.right = _validate_state(right, "right")
        try:
            self.x0 = float(x0)
        except (TypeError, ValueError):
            raise ValueError(f"x0 must be a real number, got {x0!r}") from None
        if not math.isfinite(self.x0):
            raise ValueError(f"x0 must be finite, got {self.x0!r}")
        if self.left.density == 0.0 and self.right.density == 0.0:
            raise ValueError("left density and right density are both 0: nothing to solve")

        g = self.gamma
        self._cL = self._sound_speed(self.left)
        self._cR = self._sound_speed(self.right)
        self.generates_vacuum = False

        if self.right.density == 0.0:
            self._setup_right_vacuum()
        elif self.left.density == 0.0:
            self._setup_left_vacuum()
        elif 2.0 / (g - 1.0) * (self._cL + self._cR) <= self.right.velocity - self.left.velocity:
            self._setup_generated_vacuum()
        else:
            self._setup_star_region()

    # ------------------------------------------------------------------ construction helpers
    def _sound_speed(self, state: RiemannState) -> float:
        if state.density == 0.0:
            return 0.0
        return math.sqrt(self.gamma * state.pressure / state.density)

    def _pressure_function(self, p: float, rho: float, pk: float, ck: float) -> tuple[float, float]:
        """f_K(p) and f_K'(p) (Toro eqs. 4.6-4.7, 4.37); requires p > 0."""
        g = self.gamma
        if p >= pk:
            a = 2.0 / ((g + 1.0) * rho)
            b = (g - 1.0) / (g + 1.0) * pk
            q = math.sqrt(a / (p + b))
            return (p - pk) * q, q * (1.0 - 0.5 * (p - pk) / (p + b))
        # p < pk implies pk > 0, hence ck > 0: the rarefaction branch is well defined.
        ratio = p / pk
        f = 2.0 * ck / (g - 1.0) * (ratio ** ((g - 1.0) / (2.0 * g)) - 1.0)
        df = ratio ** (-(g + 1.0) / (2.0 * g)) / (rho * ck)
        return f, df

    def _initial_guess(self) -> float:
        """Toro's adaptive guess: PVRS when the pressures are close, else TR or TS (§9.5.1)."""
        g = self.gamma
        L, R = self.left, self.right
        cL, cR = self._cL, self._cR
        du = R.velocity - L.velocity
        p_min, p_max = min(L.pressure, R.pressure), max(L.pressure, R.pressure)
        p_pv = max(0.0, 0.5 * (L.pressure + R.pressure) - 0.125 * du * (L.density + R.density) * (cL + cR))
        guess = math.nan
        if p_min > 0.0 and p_max / p_min <= 2.0 and p_min <= p_pv <= p_max:
            guess = p_pv
        elif p_min > 0.0 and p_pv < p_min:
            z = (g - 1.0) / (2.0 * g)
            num = cL + cR - 0.5 * (g - 1.0) * du
            den = cL / L.pressure**z + cR / R.pressure**z
            guess = (num / den) ** (1.0 / z)
        else:
            p0 = max(p_pv, 1e-300)
            gL = math.sqrt(2.0 / ((g + 1.0) * L.density) / (p0 + (g - 1.0) / (g + 1.0) * L.pressure))
            gR = math.sqrt(2.0 / ((g + 1.0) * R.density) / (p0 + (g - 1.0) / (g + 1.0) * R.pressure))
            guess = (gL * L.pressure + gR * R.pressure - du) / (gL + gR)
        if not (math.isfinite(guess) and guess > 0.0):
            # Cold (p = 0) states defeat the closed-form guesses; Newton recovers from any p > 0.
            guess = max(0.5 * (L.pressure + R.pressure), 0.125 * (L.density + R.density) * du * du, 1e-300)
        return guess

    def _solve_star_pressure(self) -> float:
        L, R = self.left, self.right
        du = R.velocity - L.velocity
        p = self._initial_guess()
        # f is increasing and concave with f(0) < 0 here, so [lo, hi] always brackets p*;
        # Newton iterates that leave the bracket (only possible from above) are bisected.
        lo, hi = 0.0, math.inf
        for _ in range(_NEWTON_MAX_ITER):
            fL, dfL = self._pressure_function(p, L.density, L.pressure, self._cL)
            fR, dfR = self._pressure_function(p, R.density, R.pressure, self._cR)
            f = fL + fR + du
            if f == 0.0:
                return p
            if f < 0.0:
                lo = max(lo, p)
            else:
                hi = min(hi, p)
            p_new = p - f / (dfL + dfR)
            if not (lo < p_new < hi):
                p_new = 0.5 * (lo + hi) if math.isfinite(hi) else 2.0 * p
            if abs(p_new - p) <= _NEWTON_RTOL * 0.5 * (p_new + p):
                return p_new
            p = p_new
        raise RuntimeError(
            f"Newton iteration for p* did not converge in {_NEWTON_MAX_ITER} iterations "
            f"(left={L}, right={R}, gamma={self.gamma})"
        )

    def _star_side(self, state: RiemannState, c: float, p_star: float, u_star: float, sign: float) -> _Side:
        """Wave and star state on one side; sign = +1 for the left side, -1 for the right."""
        g = self.gamma
        rho, p = state.density, state.pressure
        if p_star > p:
            wave = SHOCK
            gm = (g - 1.0) / (g + 1.0)
            # Written as a ratio of sums so that p_K = 0 (cold gas) gives the strong-shock limit.
            rho_star = rho * (p_star + gm * p) / (gm * p_star + p)
            # Mass flux form of the shock speed stays finite for p_K = 0, unlike c_K * sqrt(...).
            q = math.sqrt(rho * (0.5 * (g + 1.0) * p_star + 0.5 * (g - 1.0) * p))
            shock_speed = sign * state.velocity - q / rho
        else:
            wave = RAREFACTION
            rho_star = rho * (p_star / p) ** (1.0 / g) if p > 0.0 else rho
            shock_speed = math.nan
        c_star = math.sqrt(g * p_star / rho_star) if rho_star > 0.0 else 0.0
        return _Side(rho, sign * state.velocity, p, c, wave, p_star, sign * u_star, rho_star, c_star, shock_speed)

    def _setup_star_region(self) -> None:
        L, R = self.left, self.right
        p_star = self._solve_star_pressure()
        fL, _ = self._pressure_function(p_star, L.density, L.pressure, self._cL)
        fR, _ = self._pressure_function(p_star, R.density, R.pressure, self._cR)
        u_star = 0.5 * (L.velocity + R.velocity) + 0.5 * (fR - fL)
        self._left_side = self._star_side(L, self._cL, p_star, u_star, +1.0)
        self._right_side = self._star_side(R, self._cR, p_star, u_star, -1.0)
        self._left_edge = self._right_edge = u_star
        self.star_pressure = p_star
        self.star_velocity = u_star
        self.star_density_left = self._left_side.rho_star
        self.star_density_right = self._right_side.rho_star
        self.left_wave = self._left_side.wave
        self.right_wave = self._right_side.wave

    def _vacuum_fan_side(self, state: RiemannState, c: float, sign: float) -> tuple[_Side, float]:
        """Rarefaction that expands into vacuum; returns the side and its front speed (lab frame)."""
        u = sign * state.velocity
        front = u + 2.0 * c / (self.gamma - 1.0)  # in the mirrored frame for sign = -1
        side = _Side(state.density, u, state.pressure, c, RAREFACTION, 0.0, front, 0.0, 0.0, math.nan)
        return side, sign * front

    def _setup_right_vacuum(self) -> None:
        self._left_side, front = self._vacuum_fan_side(self.left, self._cL, +1.0)
        self._right_side = None
        self._left_edge = self._right_edge = front
        self._set_vacuum_star(front, RAREFACTION, VACUUM)

    def _setup_left_vacuum(self) -> None:
        self._right_side, front = self._vacuum_fan_side(self.right, self._cR, -1.0)
        self._left_side = None
        self._left_edge = self._right_edge = front
        self._set_vacuum_star(front, VACUUM, RAREFACTION)

    def _setup_generated_vacuum(self) -> None:
        self.generates_vacuum = True
        self._left_side, self._left_edge = self._vacuum_fan_side(self.left, self._cL, +1.0)
        self._right_side, self._right_edge = self._vacuum_fan_side(self.right, self._cR, -1.0)
        self._set_vacuum_star(0.5 * (self._left_edge + self._right_edge), RAREFACTION, RAREFACTION)

    def _set_vacuum_star(self, u_star: float, left_wave: str, right_wave: str) -> None:
        self.star_pressure = 0.0
        self.star_velocity = u_star
        self.star_density_left = 0.0
        self.star_density_right = 0.0
        self.left_wave = left_wave
        self.right_wave = right_wave

    # ------------------------------------------------------------------ sampling
    def _sample_side(self, side: _Side, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Sample a left-facing wave at speeds s, all assumed left of the contact/vacuum edge."""
        g = self.gamma
        rho = np.full(s.shape, side.rho)
        u = np.full(s.shape, side.u)
        p = np.full(s.shape, side.p)
        if side.wave == SHOCK:
            star = s >= side.shock_speed
        else:
            head = side.u - side.c
            tail = side.u_star - side.c_star
            star = s > tail
            fan = (s > head) & ~star
            if np.any(fan):
                sf = s[fan]
                base = 2.0 / (g + 1.0) + (g - 1.0) / ((g + 1.0) * side.c) * (side.u - sf)
                # Round-off can push the base below 0 at a vacuum front; the exact value is 0 there.
                base = np.maximum(base, 0.0)
                rho[fan] = side.rho * base ** (2.0 / (g - 1.0))
                u[fan] = 2.0 / (g + 1.0) * (side.c + 0.5 * (g - 1.0) * side.u + sf)
                p[fan] = side.p * base ** (2.0 * g / (g - 1.0))
        rho[star] = side.rho_star
        u[star] = side.u_star
        p[star] = side.p_star
        return rho, u, p

    def sample_speed(self, s) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(density, velocity, pressure) of the self-similar solution at speeds s = (x - x0)/t.

        Points exactly on the contact go to the left star state, on a shock to the post-shock state.
        NaN speeds give NaN.
        """
        s_arr = np.asarray(s, dtype=float)
        flat = s_arr.ravel()
        rho = np.empty_like(flat)
        u = np.empty_like(flat)
        p = np.empty_like(flat)

        left_mask = flat <= self._left_edge
        right_mask = (flat >= self._right_edge) & ~left_mask
        mid_mask = ~(left_mask | right_mask)  # vacuum region (empty unless vacuum is generated)

        if self._left_side is None:  # vacuum initial state on the left
            rho[left_mask], u[left_mask], p[left_mask] = 0.0, self.left.velocity, 0.0
        else:
            rho[left_mask], u[left_mask], p[left_mask] = self._sample_side(self._left_side, flat[left_mask])
        if self._right_side is None:  # vacuum initial state on the right
            rho[right_mask], u[right_mask], p[right_mask] = 0.0, self.right.velocity, 0.0
        else:
            r_rho, r_u, r_p = self._sample_side(self._right_side, -flat[right_mask])
            rho[right_mask], u[right_mask], p[right_mask] = r_rho, -r_u, r_p
        rho[mid_mask], u[mid_mask], p[mid_mask] = 0.0, flat[mid_mask], 0.0

        nan = np.isnan(flat)
        if np.any(nan):
            rho[nan] = u[nan] = p[nan] = np.nan
        return rho.reshape(s_arr.shape), u.reshape(s_arr.shape), p.reshape(s_arr.shape)

    def sample(self, x, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(density, velocity, pressure) at positions x (any shape) and time t >= 0.

        At t == 0 the initial step is returned (left state for x < x0, right state otherwise).
        """
        t = float(t)
        if not math.isfinite(t) or t < 0.0:
            raise ValueError(f"time t must be finite and >= 0, got {t!r}")
        x_arr = np.asarray(x, dtype=float)
        if t == 0.0:
            is_left = x_arr < self.x0
            rho = np.where(is_left, self.left.density, self.right.density)
            u = np.where(is_left, self.left.velocity, self.right.velocity)
            p = np.where(is_left, self.left.pressure, self.right.pressure)
            nan = np.isnan(x_arr)
            if np.any(nan):
                rho[nan] = u[nan] = p[nan] = np.nan
            return rho, u, p
        return self.sample_speed((x_arr - self.x0) / t)

    def wave_speeds(self) -> dict[str, float]:
        """Characteristic speeds of the wave pattern, ordered left to right.

        Keys: ``left_shock`` or ``left_head``/``left_tail``; ``contact`` (non-vacuum only);
        ``right_shock`` or ``right_tail``/``right_head``.  With a vacuum initial state the
        ``*_tail`` of the fan is the vacuum front, also given as ``vacuum_front``; with generated
        vacuum ``left_tail``/``right_tail`` bound the vacuum region.
        """
        out: dict[str, float] = {}
        ls, rs = self._left_side, self._right_side
        if ls is not None:
            if ls.wave == SHOCK:
                out["left_shock"] = ls.shock_speed
            else:
                out["left_head"] = ls.u - ls.c
                out["left_tail"] = ls.u_star - ls.c_star
        if ls is None or rs is None:
            out["vacuum_front"] = self._left_edge
        elif not self.generates_vacuum:
            out["contact"] = self.star_velocity
        if rs is not None:
            if rs.wave == SHOCK:
                out["right_shock"] = -rs.shock_speed
            else:
                out["right_tail"] = -(rs.u_star - rs.c_star)
                out["right_head"] = -(rs.u - rs.c)
        return out

    def __repr__(self) -> str:
        return (
            f"ExactRiemannSolution(left={self.left}, right={self.right}, gamma={self.gamma}, "
            f"x0={self.x0}, p*={self.star_pressure:.6g}, u*={self.star_velocity:.6g}, "
            f"waves=({self.left_wave}, {self.right_wave}), generates_vacuum={self.generates_vacuum})"
        )
