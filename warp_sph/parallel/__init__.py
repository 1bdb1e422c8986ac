"""Distributed runs over MPI: communicators, domain decomposition, halos, migration, parallel output.

Depends only on numpy/Warp arrays of particle fields and a domain with lower, upper and periodic
(warp_sph.space.Domain); see docs/parallel.md for the design and how the Simulation uses it.
"""

from .comm import MPIComm, SerialComm, install_abort_on_exception, select_device, world
from .decomposition import CellGrid, Decomposition, build_decomposition, imbalance, needs_rebalance
from .halo import HaloExchanger, HaloPlan, build_halo_plan, exchange_host, halo_destinations
from .migration import migrate
from .records import DeviceRecords, RecordLayout

__all__ = [
    "CellGrid", "Decomposition", "DeviceRecords", "HaloExchanger", "HaloPlan", "MPIComm", "RecordLayout",
    "SerialComm", "build_decomposition", "build_halo_plan", "exchange_host", "halo_destinations", "imbalance",
    "install_abort_on_exception", "migrate", "needs_rebalance", "select_device", "world",
]
