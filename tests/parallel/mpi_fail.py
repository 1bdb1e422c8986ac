"""`warp-sph run` on several ranks with a failure injected on the last rank, for
tests/parallel/test_run_mpi.py:

    mpiexec -n P python tests/parallel/mpi_fail.py MODE STEP -- run CONFIG --out DIR ...

From step STEP on, at the NaN guard of the last rank: MODE "raise" raises an exception there (a bug,
a failed device call: the other ranks are waiting in the guard's collective), MODE "nan" sets one of
its particles' velocity to NaN (the collective guard must stop every rank with exit code 3). Then
the CLI runs as `warp-sph` would.
"""

from __future__ import annotations

import sys

import numpy as np
import warp as wp

from warp_sph.cli import main
from warp_sph.simulation import Simulation

mode, step = sys.argv[1], int(sys.argv[2])
argv = sys.argv[sys.argv.index("--") + 1 :]
check_finite = Simulation.check_finite


def failing_check_finite(self, remember: bool = True):
    if self.step_count >= step and self.comm.rank == self.comm.size - 1 and self.state.owned_count:
        if mode == "raise":
            raise RuntimeError(f"rank {self.comm.rank} fails on purpose at step {self.step_count}")
        velocity = self.state.velocity.numpy()
        velocity[0] = np.nan
        self.state.velocity.assign(wp.array(velocity, dtype=self.state.velocity.dtype, device="cpu"))
    return check_finite(self, remember)


Simulation.check_finite = failing_check_finite
sys.exit(main(argv))
