"""Adaptive smoothing length with grad-h terms (Springel & Hernquist 2002; Price 2012, JCP 231, 759).

h_i solves
    rho_i(h_i) = m_i (eta / h_i)^d
by Newton-Raphson inside a bisection bracket, starting from the previous h, to a relative
tolerance (density.py runs the iteration in the density sweep); then
    Omega_i = 1 + h_i / (d rho_i) sum_j m_j dW(r_ij, h_i)/dh
enters the forces as P_i / (Omega_i rho_i^2). h is capped at the neighbour grid's reach
(`params.core.h_max`); the solver enlarges the grid between batches when particles approach the cap.

Enabled by `smoothing.h_mode = "adaptive"`; the `[smoothing]` table (warp_sph.smoothing.config)
gives eta, the tolerance and the iteration count.

Large contrasts of h (a 1000:1 contact has h_sparse / h_dense = 1000 in 1D) make two things
expensive that are cheap at one h: cells sized for the largest h hold thousands of particles of the
smallest (the solver then chooses narrower cells from the h histogram, neighbours.py
`cells_for_h_range`), and the force sweep's query radius must reach every j whose kernel reaches i,
so one global radius (the largest h) scans thousands of candidates for each dense particle. The
reach sweep gives each particle its own: neighbour_h_i = max(h_i, max_j {h_j : |r_ij| < support h_j}),
scattered by every particle j over its own support (atomic max; its cost is one density sweep's
single pass; physics/reach.py). One process only: on several, the force sweep keeps the global radius.
"""

import functools

import warp as wp

from ..precision import scalar_type
from ..smoothing.config import SmoothingConfig
from ..state import Field
from .terms import Term

UNCONVERGED, AT_CAP = 0, 1
"""Indices of the smoothing-length solver's status counters (int32, read between batches)."""


TERM = Term(
    name="adaptive_h",
    table="smoothing",
    key=lambda table: table.h_mode == "adaptive",
    fields=(Field("omega", "scalar", "adaptive h: grad-h correction Omega = 1 + h / (d rho) sum_j m_j dW/dh [1]",
                  neighbours="forces"),
            Field("neighbour_h", "scalar", "adaptive h: the largest h_j whose kernel reaches particle i, its force "
                  "query radius / support [length]", saved=False)),
    table_type=SmoothingConfig,
    parameters=("eta", "tolerance", "max_iterations"),
    labels=lambda key: ["adaptive_smoothing_length", "grad_h_terms"],
)


@functools.cache
def eta_power_function(dimension: int, precision: str):
    """wp.func eta_power(eta / h) = (eta / h)^d, by repeated multiplication."""
    scalar = scalar_type(precision)

    @wp.func
    def eta_power(eta_over_h: scalar):
        p = eta_over_h
        for _ in range(wp.static(dimension - 1)):
            p = p * eta_over_h
        return p

    return eta_power

