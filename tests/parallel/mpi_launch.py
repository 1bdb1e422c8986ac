"""How the MPI tests start `mpiexec`: the one beside this Python (the mpich wheel of the test extra
installs it into the venv), else the first on PATH; an environment for oversubscribed ranks."""

import os
import shutil
import sys
from pathlib import Path


def mpiexec() -> str | None:
    beside = Path(sys.executable).parent / "mpiexec"
    return str(beside) if beside.is_file() else shutil.which("mpiexec")


def launch_environment(ranks: int) -> dict:
    env = dict(os.environ)
    if ranks > (os.cpu_count() or 1):
        # Oversubscribed (4 ranks on CI's 2 cores): with MPICH's busy polling every collective waits
        # for the scheduler (measured 2 ms per allreduce against 0.35 ms with these settings).
        env.setdefault("MPIR_CVAR_ENABLE_HEAVY_YIELD", "1")
        env.setdefault("MPIR_CVAR_POLLS_BEFORE_YIELD", "10")
    return env
