"""Sedov-Taylor point-explosion similarity solution (planar, cylindrical, spherical).

Problem: an energy E is released at t = 0 at the origin of a cold (p = 0), uniform gas of
density rho0 and adiabatic index gamma > 1.  With j = 1, 2, 3 the geometry index
(planar, cylindrical, spherical) the flow is self-similar::

    R(t)    = xi0 (E t^2 / rho0)^(1 / (j + 2)),      Rdot = delta R / t,   delta = 2 / (j + 2)
    lambda  = r / R(t)
    rho     = rho0 G(lambda),   u = Rdot lambda V(lambda),   p = rho0 Rdot^2 h(lambda),
    h       = G Z lambda^2 / gamma            (Z = c^2 / (delta r / t)^2, c the sound speed).

The Euler equations reduce to ODEs in x = ln(lambda) (continuity, momentum, entropy)::

    (V - 1) dlnG/dx + dV/dx + j V                                   = 0
    (V - 1)(V + dV/dx) + (Z / gamma)(dlnG/dx + dlnZ/dx + 2) - j V / 2 = 0
    (V - 1)(dlnZ/dx + 2 + (1 - gamma) dlnG/dx) - j                  = 0

with strong-shock (Rankine-Hugoniot) data at lambda = 1:
V2 = 2 / (gamma + 1), G2 = (gamma + 1) / (gamma - 1), h2 = 2 / (gamma + 1).

Method (Sedov 1959, *Similarity and Dimensional Methods in Mechanics*, ch. IV; Landau &
Lifshitz, *Fluid Mechanics* §106; Kamm, J. R. & Timmes, F. X., "On efficient generation of
numerically robust Sedov solutions", LA-UR-07-2849, 2007), written with V as the parameter:

* the energy contained in a sphere lambda = const does not change, which gives the algebraic
  first integral  Z = gamma (gamma - 1) V^2 (1 - V) / (2 (gamma V - 1));
* then dx/dV = Q(V) / (V (gamma V - 1) N(V)) with Q = gamma (gamma + 1) V^2 - 2 (gamma + 1) V + 2
  and N = (j + 2) - nu V, nu = 2 + j (gamma - 1).  Its partial fractions give lambda(V) in closed
  form (products of powers of V, gamma V - 1 and N: Kamm & Timmes' lambda(V));
* dlnG/dV = -1/(V - 1) - j Q / ((V - 1)(gamma V - 1) N).  The pole at the inner end of the V range
  is integrated analytically and the smooth remainder by 48-point Gauss-Legendre quadrature.
  This is exact to rounding for every gamma, including gamma = 2 where the Kamm-Timmes closed
  form for G changes to a special exponential form (their omega = omega_3 case);
* the energy integral  I = int_0^1 lambda^(j-1) (G V^2 lambda^2 / 2 + h / (gamma - 1)) dlambda
  is evaluated by tanh-sinh quadrature in V (accurate to ~1e-13), and

      E = alpha rho0 R^(j+2) / t^2,   alpha = sigma_j delta^2 I,   xi0 = alpha^(-1 / (j + 2)),

  with sigma_j = 2, 2 pi, 4 pi.  So E is the total energy for j = 3, the energy per unit length
  for j = 2 and, for j = 1, the energy per unit area of the *whole* slab (both sides of the plane
  x = 0).  Kamm & Timmes (and LANL ExactPack) integrate the planar case with dV = dx over
  0 <= x <= R only, so their planar alpha is half of this one (0.5387 vs 1.0775 for gamma = 1.4);
  for j = 2, 3 the conventions agree (alpha = 0.98407, 0.85107 for gamma = 1.4).

Regimes (omega = 0, i.e. uniform ambient density, the only case implemented):

* standard: V runs from V2 (shock) to V0 = 1/gamma (centre, lambda -> 0).  The density vanishes
  at the centre as lambda^(j / (gamma - 1)); the pressure tends to a finite value.
* vacuum (j = 3, gamma > 7): V runs from V2 to 1 and the gas occupies lambda_v < lambda <= 1,
  with a vacuum (rho = p = 0) inside ``vacuum_radius``; there ``sample`` reports the velocity
  delta r / t of the self-similar vacuum boundary, continuous with the gas edge.
* singular (j = 3, gamma = 7): V = V2 everywhere, G = G2 lambda, h = h2 lambda^3.  Close to
  gamma = 7 the standard/vacuum profiles concentrate next to the shock and lose some accuracy.

numpy only.
"""

from __future__ import annotations

import math

import numpy as np

from ._inputs import real_number as _real

__all__ = ["SedovSolution"]

_GL_X, _GL_W = np.polynomial.legendre.leggauss(48)
_CHUNK = 32768  # samples per block in the vectorised quadrature (memory ~ CHUNK * 48 doubles)


def _tanh_sinh_unit(step: float = 1.0 / 32.0, tau_max: float = 4.0):
    """Tanh-sinh rule on (0, 1) for int F du / u: nodes as -ln(u) (accurate at both ends), weights / u."""
    tau = np.arange(-tau_max, tau_max + 0.5 * step, step)
    z = math.pi * np.sinh(tau)
    one_minus_u = 1.0 / (1.0 + np.exp(z))
    neg_log_u = np.log1p(np.exp(-z))  # -ln(u), accurate at both ends
    w_over_u = step * math.pi * np.cosh(tau) * one_minus_u  # (du/dtau) / u * step
    return neg_log_u, w_over_u


_TS_NEG_LOG_U, _TS_W_OVER_U = _tanh_sinh_unit()


def _validate_dimension(dimension) -> int:
    if isinstance(dimension, bool) or not isinstance(dimension, (int, np.integer)) or int(dimension) not in (1, 2, 3):
        raise ValueError(f"dimension must be 1, 2 or 3, got {dimension!r}")
    return int(dimension)


def _deflate(c2: float, c1: float, c0: float, root: float) -> tuple[float, float]:
    """(q1, q0) with c2 V^2 + c1 V + c0 = (V - root)(q1 V + q0), for a known root."""
    return c2, c1 + c2 * root


class SedovSolution:
    """Sedov-Taylor blast wave in a uniform, cold ambient gas (omega = 0).

    Parameters: ``dimension`` j (1 planar, 2 cylindrical, 3 spherical), ``gamma`` > 1, blast
    ``energy`` E > 0 and ambient ``density`` rho0 > 0 (see the module docstring for what E
    means in each geometry).

    Attributes: ``alpha`` (E = alpha rho0 R^(j+2) / t^2), ``xi0`` (R = xi0 (E t^2 / rho0)^(1/(j+2))),
    ``regime`` ("standard" | "vacuum" | "singular"), ``vacuum_radius_fraction`` (lambda_v, 0 unless
    ``regime == "vacuum"``), plus ``dimension``, ``gamma``, ``energy``, ``density``.
    """

    def __init__(self, dimension: int, gamma: float, energy: float = 1.0, density: float = 1.0):
        self.dimension = j = _validate_dimension(dimension)
        g = _real(gamma, "gamma")
        if g <= 1.0:
            raise ValueError(f"gamma must be > 1, got {g!r}")
        self.gamma = g
        self.energy = _real(energy, "energy")
        if self.energy <= 0.0:
            raise ValueError(f"energy must be > 0, got {self.energy!r}")
        self.density = _real(density, "density")
        if self.density <= 0.0:
            raise ValueError(f"density must be > 0, got {self.density!r}")

        self._delta = 2.0 / (j + 2)
        self._v0 = 1.0 / g
        self._v2 = 2.0 / (g + 1.0)
        self._g2 = (g + 1.0) / (g - 1.0)
        self._nu = 2.0 + j * (g - 1.0)
        self._n2 = (j + 2) - self._nu * self._v2  # N(V2); N(V) = (j + 2) - nu V
        self._z2 = 2.0 * g * (g - 1.0) / (g + 1.0) ** 2

        # dx/dV = b / (gamma V - 1) + (a V - 2) / (V N) = b / (gamma V - 1) + A / V + C / N
        self._b = g * (g - 1.0) / (2.0 * (g - 1.0) + j)
        a = 2.0 + self._b * (j + 2)
        self._a = a
        self._A = -2.0 / (j + 2)
        self._C = a - 2.0 * self._nu / (j + 2)

        if j == 3 and abs(g - 7.0) <= 1e-12 * 7.0:
            self.regime = "singular"
        elif self._n2 < 0.0:
            self.regime = "vacuum"
        else:
            self.regime = "standard"

        if self.regime == "standard":
            # y = -ln((V - V0) / (V2 - V0)); lambda ~ exp(-y / kappa) near the centre.
            self._delta_v = self._v2 - self._v0
            self._kappa = g / self._b
            self._alpha_g = j / (2.0 * (g - 1.0) + j)  # G ~ (gamma V - 1)^alpha_g
            s0 = -g / (2.0 * (g - 1.0) + j)
            t2 = g * (g + 1.0) + s0 * self._nu
            t1 = -2.0 * (g + 1.0) - s0 * (j + 2 + self._nu)
            self._q1, self._q0 = _deflate(t2, t1, 0.0, self._v0)
        elif self.regime == "vacuum":
            # y = -ln((1 - V) / (1 - V2)); G ~ (1 - V)^(2 / (gamma - 2)) at the vacuum edge.
            self._delta_v = 1.0 - self._v2
            self._kappa = 1.0
            self._alpha_g = 2.0 / (g - 2.0)
            u1 = g / (2.0 - g)
            k2 = j * g * (g + 1.0) + u1 * g * self._nu
            k1 = -2.0 * j * (g + 1.0) - u1 * (g * (j + 2) + self._nu)
            self._q1, self._q0 = _deflate(k2, k1, 0.0, 1.0)

        if self.regime == "singular":
            self._g_exp = j * self._v2 / (1.0 - self._v2)
            integral = self._g2 * (0.5 * self._v2**2 + self._z2 / (g * (g - 1.0))) / (j + 2 + self._g_exp)
            self.vacuum_radius_fraction = 0.0
        else:
            integral = self._energy_integral()
            if self.regime == "vacuum":
                self.vacuum_radius_fraction = float(np.exp(self._ln_lambda(np.array([np.inf]))[0]))
            else:
                self.vacuum_radius_fraction = 0.0

        sigma = {1: 2.0, 2: 2.0 * math.pi, 3: 4.0 * math.pi}[j]
        self.energy_integral = float(integral)
        self.alpha = float(sigma * self._delta**2 * integral)
        self.xi0 = float(self.alpha ** (-1.0 / (j + 2)))

    # ------------------------------------------------------------------ similarity functions
    def _v_of_y(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """V, V - V2 and the inner-end distance fraction t = exp(-y), all to full precision."""
        t = np.exp(-y)
        m = -np.expm1(-y)
        if self.regime == "standard":
            return self._v0 + self._delta_v * t, -self._delta_v * m, t
        return 1.0 - self._delta_v * t, self._delta_v * m, t

    def _ln_lambda_reduced(self, y: np.ndarray) -> np.ndarray:
        """ln(lambda), without the -y / kappa term in the standard regime (finite for y = inf)."""
        g = self.gamma
        _, dv2, _ = self._v_of_y(y)
        out = self._A * np.log1p(dv2 / self._v2) - (self._C / self._nu) * np.log1p(-self._nu * dv2 / self._n2)
        if self.regime == "standard":
            return out
        return out + (self._b / g) * np.log1p(g * dv2 / (g * self._v2 - 1.0))

    def _ln_lambda(self, y: np.ndarray) -> np.ndarray:
        out = self._ln_lambda_reduced(y)
        if self.regime == "standard":
            return out - y / self._kappa
        return out

    def _jacobian(self, y: np.ndarray) -> np.ndarray:
        """J = -d ln(lambda) / dy > 0."""
        g = self.gamma
        v, _, t = self._v_of_y(y)
        smooth = (self._a * v - 2.0) / (v * ((self.dimension + 2) - self._nu * v))
        if self.regime == "standard":
            return self._b / g + self._delta_v * t * smooth
        return -(self._b / (g * v - 1.0) + smooth) * self._delta_v * t

    def _remainder(self, v: np.ndarray) -> np.ndarray:
        """dlnG/dV minus its pole at the inner end of the V range (analytic there)."""
        g = self.gamma
        n = (self.dimension + 2) - self._nu * v
        lin = self._q1 * v + self._q0
        if self.regime == "standard":
            return -1.0 / (v - 1.0) - (self.dimension / g) * lin / ((v - 1.0) * n)
        return -lin / ((g * v - 1.0) * n)

    def _ln_g_smooth(self, y: np.ndarray) -> np.ndarray:
        """int_{V2}^{V(y)} remainder dV by Gauss-Legendre (the integrand is analytic on the range)."""
        _, dv2, _ = self._v_of_y(y)
        out = np.empty_like(dv2)
        for s in range(0, dv2.size, _CHUNK):
            d = dv2[s : s + _CHUNK, None]
            nodes = self._v2 + d * (0.5 * (1.0 + _GL_X))
            out[s : s + _CHUNK] = 0.5 * dv2[s : s + _CHUNK] * (self._remainder(nodes) @ _GL_W)
        return out

    def _logs(self, y: np.ndarray):
        """ln(lambda), V, ln(G), ln(h) at parameter values y in [0, inf]."""
        g = self.gamma
        y = np.asarray(y, dtype=float)
        v, _, _ = self._v_of_y(y)
        red_lam = self._ln_lambda_reduced(y)
        ln_lam = red_lam - y / self._kappa if self.regime == "standard" else red_lam
        smooth_g = self._ln_g_smooth(y)
        ln_g = math.log(self._g2) + smooth_g
        ln_zc = math.log(g * (g - 1.0) / 2.0) + 2.0 * np.log(v)
        if self.regime == "standard":
            # Z = gamma (gamma - 1) V^2 (1 - V) / (2 (gamma V2 - 1) e^-y): the y terms of
            # ln G + ln Z + 2 ln lambda cancel exactly (finite central pressure), so drop them.
            ln_h = ln_g + ln_zc + np.log(1.0 - v) - math.log(g * self._v2 - 1.0) + 2.0 * red_lam - math.log(g)
            with np.errstate(invalid="ignore"):
                ln_g = ln_g - self._alpha_g * y
        else:
            with np.errstate(invalid="ignore"):
                ln_g = ln_g - self._alpha_g * y
                ln_z = ln_zc + math.log(self._delta_v) - y - np.log(g * v - 1.0)
                ln_h = ln_g + ln_z + 2.0 * ln_lam - math.log(g)
        return ln_lam, v, ln_g, ln_h

    def _energy_integral(self) -> float:
        """I = int lambda^(j-1) (G f^2 / 2 + h / (gamma - 1)) dlambda, f = lambda V, as an integral over y."""
        g = self.gamma
        y = self._kappa * _TS_NEG_LOG_U
        ln_lam, v, ln_g, ln_h = self._logs(y)
        kin = 0.5 * v**2 * np.exp(ln_g + (self.dimension + 2) * ln_lam)
        th = np.exp(ln_h + self.dimension * ln_lam) / (g - 1.0)
        integrand = (kin + th) * self._jacobian(y)
        return float(np.sum(self._kappa * _TS_W_OVER_U * integrand))

    def _solve_y(self, target: np.ndarray) -> np.ndarray:
        """y >= 0 with ln(lambda(y)) = target (ln lambda is strictly decreasing in y)."""
        y = np.zeros_like(target)
        if target.size == 0:
            return y
        lo = np.zeros_like(target)
        hi = np.maximum(self._kappa * (-target), 0.0) + 1.0
        for _ in range(64):
            up = self._ln_lambda(hi) > target
            if not up.any():
                break
            hi = np.where(up, 2.0 * hi, hi)
        y = 0.5 * (lo + hi) if self.regime == "vacuum" else np.clip(self._kappa * (-target), lo, hi)
        active = np.ones(target.shape, dtype=bool)
        for _ in range(200):
            idx = np.nonzero(active)[0]
            if idx.size == 0:
                break
            yi = y[idx]
            resid = self._ln_lambda(yi) - target[idx]
            lo[idx] = np.where(resid > 0.0, yi, lo[idx])
            hi[idx] = np.where(resid <= 0.0, yi, hi[idx])
            with np.errstate(divide="ignore", invalid="ignore"):
                y_new = yi + resid / self._jacobian(yi)
            outside = ~((y_new > lo[idx]) & (y_new < hi[idx]))
            y_new = np.where(outside, 0.5 * (lo[idx] + hi[idx]), y_new)
            converged = (
                (np.abs(y_new - yi) <= 4e-16 * np.abs(yi) + 1e-300)
                | (resid == 0.0)
                | (hi[idx] - lo[idx] <= 4e-16 * hi[idx])
            )
            y[idx] = np.where(resid == 0.0, yi, y_new)
            active[idx[converged]] = False
        return y

    # ------------------------------------------------------------------ public API
    def shock_radius(self, t: float) -> float:
        """R(t) = xi0 (E t^2 / rho0)^(1 / (j + 2)); 0 at t = 0."""
        t = _real(t, "t")
        if t < 0.0:
            raise ValueError(f"t must be >= 0, got {t!r}")
        return self.xi0 * (self.energy * t * t / self.density) ** (1.0 / (self.dimension + 2))

    def shock_velocity(self, t: float) -> float:
        """dR/dt = 2 R / ((j + 2) t), for t > 0."""
        t = _real(t, "t")
        if t <= 0.0:
            raise ValueError(f"t must be > 0, got {t!r}")
        return self._delta * self.shock_radius(t) / t

    def vacuum_radius(self, t: float) -> float:
        """Radius of the central vacuum (only nonzero in the j = 3, gamma > 7 regime)."""
        return self.vacuum_radius_fraction * self.shock_radius(t)

    def sample(self, r, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Density, radial velocity and pressure at distances ``r`` >= 0 from the origin at time t > 0.

        For j = 1 pass |x|; the velocity is along the outward direction.  Points with r > R(t)
        get the ambient state (rho0, 0, 0); r == R(t) gets the post-shock state.
        """
        t = _real(t, "t")
        if t <= 0.0:
            raise ValueError(f"t must be > 0, got {t!r}")
        r_arr = np.asarray(r, dtype=float)
        if not np.all(np.isfinite(r_arr)):
            raise ValueError("r must be finite")
        if np.any(r_arr < 0.0):
            raise ValueError(f"r must be >= 0, got min {float(r_arr.min())!r}")
        big_r = self.shock_radius(t)
        r_dot = self._delta * big_r / t
        lam = (r_arr / big_r).ravel()

        rho = np.full(lam.shape, self.density)
        vel = np.zeros(lam.shape)
        pres = np.zeros(lam.shape)
        inside = lam <= 1.0
        if self.regime == "singular":
            li = lam[inside]
            rho[inside] = self.density * self._g2 * li**self._g_exp
            vel[inside] = r_dot * self._v2 * li
            pres[inside] = self.density * r_dot**2 * self._g2 * self._z2 / self.gamma * li ** (self._g_exp + 2.0)
        else:
            gas = inside & (lam > self.vacuum_radius_fraction) if self.regime == "vacuum" else inside
            if self.regime == "vacuum":
                vac = inside & ~gas
                rho[vac] = 0.0
                vel[vac] = r_dot * lam[vac]  # delta r / t: the vacuum-boundary velocity field
            with np.errstate(divide="ignore"):
                target = np.log(lam[gas])
            y = np.full(target.shape, np.inf)
            finite = np.isfinite(target)
            y[finite] = self._solve_y(target[finite])
            ln_lam, v, ln_g, ln_h = self._logs(y)
            rho[gas] = self.density * np.exp(ln_g)
            vel[gas] = r_dot * np.exp(ln_lam) * v
            pres[gas] = self.density * r_dot**2 * np.exp(ln_h)
        shape = r_arr.shape
        return rho.reshape(shape), vel.reshape(shape), pres.reshape(shape)
