"""The `[smoothing]` table: which kernel W and how each particle's smoothing length h is chosen.

    h_i = eta (m_i / rho_i)^(1/d)

`uniform`: one h for all particles, from the largest initial spacing (or `smoothing.h`);
`per_particle`: h_i from the initial state, then constant; `adaptive`: h_i solved with the density at
every evaluation, with grad-h terms (warp_sph.physics.smoothing_length). Scenes call
`smoothing_lengths` for the initial h.
"""

from __future__ import annotations

import numpy as np
from pydantic import model_validator

from ..schema import Table, at_least, in_range, invalid, option, positive
from . import SMOOTHING_KERNELS

H_MODES = ("uniform", "per_particle", "adaptive")
GRADIENTS = ("kernel", "integral")
"""The options of smoothing.gradient (warp_sph.physics.gradient builds "integral")."""


class SmoothingConfig(Table):
    """[smoothing]: smoothing kernel and length."""

    kernel: str = option("cubic_spline", "smoothing kernel W", choices=tuple(SMOOTHING_KERNELS))
    eta: float = option(1.2, "h = eta * (m / rho)^(1/d): smoothing length over mean particle spacing", check=positive)
    h_mode: str = option(
        "uniform",
        "uniform: one h for all particles, from the largest initial spacing (or `smoothing.h`); "
        "per_particle: h_i = eta (m_i / rho_i)^(1/d) from the initial state, then constant; "
        "adaptive: h_i = eta (m_i / rho_i)^(1/d) solved with the density at every evaluation, with grad-h terms",
        choices=H_MODES,
    )
    h: float | None = option(None, "fixed smoothing length for h_mode = uniform", unit="length", check=positive)
    tolerance: float = option(1e-4, "adaptive: relative tolerance of rho(h) = m (eta / h)^d",
                              check=in_range(0.0, 0.1, lo_open=True))
    gradient: str = option("kernel", "pressure force gradient: kernel: grad W (with grad-h terms when adaptive); "
                           "integral: the integral approximation C (r_j - r_i) W, exact for linear fields on any "
                           "particle arrangement (Garcia-Senz et al. 2012; Rosswog 2015; warp_sph.physics.gradient)",
                           choices=GRADIENTS)
    max_iterations: int = option(30, "adaptive: Newton-bisection iterations per particle and evaluation",
                                 check=at_least(1))

    @model_validator(mode="after")
    def _h_only_when_uniform(self):
        if self.h is not None and self.h_mode != "uniform":
            raise invalid("h", self.h, "only allowed with smoothing.h_mode = 'uniform'")
        return self


def smoothing_lengths(table: SmoothingConfig, masses: np.ndarray, densities: np.ndarray, dimension: int) -> np.ndarray:
    """h per particle: eta (m / rho)^(1/d), per particle or its maximum for all (uniform)."""
    spacing = (np.asarray(masses) / np.asarray(densities)) ** (1.0 / dimension)
    if table.h_mode in ("per_particle", "adaptive"):
        # adaptive: this is only the first guess of the h solve.
        return table.eta * spacing
    h = table.h if table.h is not None else table.eta * float(spacing.max())
    return np.full(len(masses), h)
