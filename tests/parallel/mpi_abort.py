"""An uncaught error on the last rank while the others wait in a collective: with
install_abort_on_exception every rank stops (MPI_Abort) instead of waiting for ever.
Run by tests/parallel/test_parallel_mpi.py as `mpiexec -n P python tests/parallel/mpi_abort.py`."""


from warp_sph.parallel import install_abort_on_exception, world  # noqa: E402

comm = world()
install_abort_on_exception(comm)
if comm.rank == comm.size - 1:
    raise RuntimeError(f"rank {comm.rank} fails on purpose")
comm.barrier()  # never completes: the failing rank does not arrive
print("the barrier completed", flush=True)
