"""Communicators: MPI through mpi4py for several processes, a serial stand-in with the same interface.

`world()` returns `SerialComm` for a single process and `MPIComm` when the process was started by an
MPI launcher with more than one rank (or when `force_mpi` asks). mpi4py is imported only then:
`mpiexec -n 1` and plain `python` never load it. A launcher is recognised by the environment
variables MPICH/Hydra, Open MPI, Intel MPI, Slurm and PMIx set for every rank; a world size from
them is trusted only if mpi4py then reports the same size.

Messages of particles are structured numpy arrays (records, see `warp_sph.parallel.records`): all
fields a message carries travel in one buffer per destination, as one MPI datatype of `itemsize`
bytes (a contiguous MPI_BYTE type), so a message is one send whatever the number of fields, and
counts are in records (no 2 GiB limit on bytes).

GPU buffers: mpi4py accepts any object with `__cuda_array_interface__` (a CUDA `wp.array` has it) as
a message buffer. With a CUDA-aware MPI library the transfer then goes device to device (NVLink,
GPUDirect RDMA); without one the buffer must be staged through host memory, best page-locked
(`wp.empty(..., device="cpu", pinned=True)`), because MPI would read a device pointer as a host one.
`MPIComm.cuda_aware` reports what the library says (WARP_SPH_CUDA_AWARE_MPI=0/1 overrides it);
callers pick the staging path from it (see `records.DeviceRecords`).

Device selection: each rank takes `cuda:<node-local rank mod GPUs>` when CUDA devices are visible,
the CPU otherwise. The node-local rank comes from splitting the world by shared memory
(MPI_COMM_TYPE_SHARED), so it is right on any launcher and any rank placement.
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Sequence

import numpy as np

__all__ = ["MPIComm", "SerialComm", "launcher_rank", "launcher_world_size", "select_device", "world"]

# Environment variables in which launchers publish the world size to every rank.
_SIZE_VARIABLES = ("PMI_SIZE", "OMPI_COMM_WORLD_SIZE", "MPI_LOCALNRANKS_WORLD", "PMIX_SIZE", "SLURM_NTASKS",
                   "MV2_COMM_WORLD_SIZE")
_OPS = ("sum", "min", "max")


def launcher_world_size() -> int:
    """The world size the MPI launcher announced (1 without a launcher)."""
    for name in _SIZE_VARIABLES[:4]:
        value = os.environ.get(name)
        if value and value.isdigit():
            return int(value)
    # Slurm's task count alone (srun without MPI) is only a hint: it counts as a launcher only with a
    # PMI rank variable beside it.
    if os.environ.get("SLURM_NTASKS", "").isdigit() and ("PMI_RANK" in os.environ or "SLURM_PROCID" in os.environ):
        return int(os.environ["SLURM_NTASKS"])
    return 1


def launcher_rank() -> int:
    """This process's rank as the MPI launcher announced it (0 without a launcher), without MPI."""
    for name in ("PMI_RANK", "OMPI_COMM_WORLD_RANK", "PMIX_RANK", "MV2_COMM_WORLD_RANK"):
        value = os.environ.get(name)
        if value and value.isdigit():
            return int(value)
    return 0


def world(force_mpi: bool = False):
    """The communicator of all processes of this run: MPIComm if the launcher started several ranks
    (or force_mpi), else SerialComm."""
    if not force_mpi and launcher_world_size() <= 1:
        return SerialComm()
    try:
        from mpi4py import MPI
    except ImportError as exc:
        raise RuntimeError(
            f"this process is one of {launcher_world_size()} MPI ranks but mpi4py is not installed: "
            "pip install -e \".[mpi]\" (or mpi4py built against the cluster's MPI)") from exc
    comm = MPIComm(MPI.COMM_WORLD)
    if not force_mpi and comm.size == 1:
        return SerialComm()
    return comm


class SerialComm:
    """One process: every collective returns its input; the only peer is oneself."""

    rank = 0
    size = 1
    local_rank = 0
    local_size = 1
    cuda_aware = True
    """Nothing leaves the process, so device buffers need no staging."""
    is_mpi = False

    def allreduce(self, value, op: str = "sum"):
        _check_op(op)
        return _copy(value)

    def allgather(self, value) -> list:
        return [value]

    def allgatherv(self, array: np.ndarray) -> np.ndarray:
        return np.array(array, copy=True)

    def bcast(self, value, root: int = 0):
        return value

    def barrier(self):
        pass

    def alltoall_counts(self, send_counts: np.ndarray) -> np.ndarray:
        counts = np.asarray(send_counts, dtype=np.int64)
        _check_counts(counts, self.size)
        return counts.copy()

    def alltoallv(self, send: np.ndarray, send_counts: np.ndarray, recv: np.ndarray | None = None,
                  recv_counts: np.ndarray | None = None) -> np.ndarray:
        counts = np.asarray(send_counts, dtype=np.int64)
        _check_counts(counts, self.size)
        if recv is None:
            return np.array(send[: int(counts[0])], copy=True)
        recv[: int(counts[0])] = send[: int(counts[0])]
        return recv

    def exchange(self, peers: Sequence[int], send, send_counts, recv, recv_counts, itemsize: int):
        if len(peers):
            raise ValueError(f"a single process has no peers to exchange with: got {list(peers)}")

    def abort(self, code: int = 1):
        raise SystemExit(code)


class MPIComm:
    """mpi4py's communicator behind the interface of SerialComm."""

    is_mpi = True

    def __init__(self, comm):
        from mpi4py import MPI

        self._MPI = MPI
        self.comm = comm
        self.rank = comm.Get_rank()
        self.size = comm.Get_size()
        local = comm.Split_type(MPI.COMM_TYPE_SHARED, key=self.rank)
        self.local_rank = local.Get_rank()
        self.local_size = local.Get_size()
        local.Free()
        self.cuda_aware = _query_cuda_aware(MPI)
        self._record_types = {}

    def _op(self, op: str):
        _check_op(op)
        return {"sum": self._MPI.SUM, "min": self._MPI.MIN, "max": self._MPI.MAX}[op]

    def allreduce(self, value, op: str = "sum"):
        """Element-wise reduction of a number or a numpy array over all ranks."""
        if np.ndim(value) == 0:
            # Python numbers travel as pickles; fine for the few scalars a step reduces.
            return self.comm.allreduce(value.item() if isinstance(value, np.generic) else value, op=self._op(op))
        array = np.ascontiguousarray(value)
        out = np.empty_like(array)
        self.comm.Allreduce(array, out, op=self._op(op))
        return out

    def allgather(self, value) -> list:
        return self.comm.allgather(value)

    def allgatherv(self, array: np.ndarray) -> np.ndarray:
        """Every rank's rows of `array` ((n_r, ...), the same dtype and row shape everywhere),
        concatenated in rank order. Rows travel as one MPI datatype each (no 2 GiB limit on bytes)."""
        array = np.ascontiguousarray(array)
        counts = np.array(self.comm.allgather(int(array.shape[0])), dtype=np.int64)
        out = np.empty((int(counts.sum()),) + array.shape[1:], dtype=array.dtype)
        row_bytes = array.dtype.itemsize * int(np.prod(array.shape[1:], dtype=np.int64))
        if row_bytes == 0 or len(out) == 0:
            return out
        record = self._record_type(row_bytes)
        displacements = np.concatenate(([0], np.cumsum(counts)[:-1]))
        self.comm.Allgatherv([array.view(np.uint8).reshape(-1), int(array.shape[0]), record],
                             [out.view(np.uint8).reshape(-1), (counts, displacements), record])
        return out

    def bcast(self, value, root: int = 0):
        return self.comm.bcast(value, root=root)

    def barrier(self):
        self.comm.Barrier()

    def alltoall_counts(self, send_counts: np.ndarray) -> np.ndarray:
        """Counts each rank will receive from every rank, given the counts this rank sends to each."""
        send = np.ascontiguousarray(send_counts, dtype=np.int64)
        _check_counts(send, self.size)
        recv = np.empty_like(send)
        self.comm.Alltoall(send, recv)
        return recv

    def _record_type(self, itemsize: int):
        t = self._record_types.get(itemsize)
        if t is None:
            t = self._MPI.BYTE.Create_contiguous(itemsize).Commit()
            self._record_types[itemsize] = t
        return t

    def alltoallv(self, send: np.ndarray, send_counts: np.ndarray, recv: np.ndarray | None = None,
                  recv_counts: np.ndarray | None = None) -> np.ndarray:
        """Records send[offsets[r]:offsets[r+1]] go to rank r (send sorted by destination); returns the
        records received, sorted by source rank. recv/recv_counts may be given to reuse a buffer."""
        send_counts = np.ascontiguousarray(send_counts, dtype=np.int64)
        if recv_counts is None:
            recv_counts = self.alltoall_counts(send_counts)
        total = int(recv_counts.sum())
        if recv is None:
            recv = np.empty(total, dtype=send.dtype)
        elif len(recv) < total:
            raise ValueError(f"alltoallv: receive buffer of {len(recv)} records is smaller than the {total} incoming")
        record = self._record_type(send.dtype.itemsize)
        send_displs = np.concatenate(([0], np.cumsum(send_counts)[:-1]))
        recv_displs = np.concatenate(([0], np.cumsum(recv_counts)[:-1]))
        self.comm.Alltoallv([_bytes(send), (send_counts, send_displs), record],
                            [_bytes(recv), (recv_counts, recv_displs), record])
        return recv

    def exchange(self, peers: Sequence[int], send, send_counts, recv, recv_counts, itemsize: int):
        """Point-to-point exchange with the given peers only (the halo's neighbour ranks): sends
        send_counts[k] records to peers[k] and receives recv_counts[k] from it, in peer order, into
        consecutive slices of send / recv. Buffers are numpy arrays or objects with
        __cuda_array_interface__ (CUDA-aware MPI only)."""
        record = self._record_type(itemsize)
        requests = []
        offset = 0
        for peer, count in zip(peers, recv_counts):
            requests.append(self.comm.Irecv([_slice(recv, offset, count, itemsize), count, record], source=peer,
                                            tag=17))
            offset += int(count)
        offset = 0
        for peer, count in zip(peers, send_counts):
            requests.append(self.comm.Isend([_slice(send, offset, count, itemsize), count, record], dest=peer,
                                            tag=17))
            offset += int(count)
        self._MPI.Request.Waitall(requests)

    def abort(self, code: int = 1):
        self.comm.Abort(code)


def select_device(comm) -> str:
    """cuda:<node-local rank mod visible GPUs> when CUDA devices exist, else "cpu"."""
    import warp as wp

    count = wp.get_cuda_device_count() if wp.is_cuda_available() else 0
    if count == 0:
        return "cpu"
    return f"cuda:{comm.local_rank % count}"


def install_abort_on_exception(comm):
    """An uncaught exception on one rank aborts all ranks (instead of leaving them waiting in a
    collective for ever). `python -m mpi4py` does the same for whole scripts."""
    if not comm.is_mpi:
        return
    previous = sys.excepthook

    def hook(kind, value, traceback):
        # The error's one line first: MPI_Abort tears the job down while mpiexec may still be
        # forwarding the traceback's lines (seen cut mid-traceback on a loaded machine).
        sys.stderr.write(f"warp-sph: rank {comm.rank}: {kind.__name__}: {value}\n")
        sys.stderr.flush()
        previous(kind, value, traceback)
        sys.stderr.flush()
        # The launcher forwards output asynchronously and MPI_Abort kills its forwarders: give them a
        # moment (seen: the whole stderr lost on a loaded machine), on this error path only.
        time.sleep(0.5)
        comm.abort(1)

    sys.excepthook = hook


def _query_cuda_aware(MPI) -> bool:
    """Whether the MPI library takes CUDA device buffers: WARP_SPH_CUDA_AWARE_MPI=0/1 if set, else the
    library's own answer (Open MPI: MPIX_Query_cuda_support; MPICH >= 4: MPIX_GPU_query_support),
    looked up in the already loaded libmpi (mpi4py 4.1 does not wrap either), else False."""
    override = os.environ.get("WARP_SPH_CUDA_AWARE_MPI")
    if override in ("0", "1"):
        return override == "1"
    query = getattr(MPI, "Query_cuda_support", None)
    if query is not None:
        return bool(query())
    import ctypes

    no_load = getattr(os, "RTLD_NOLOAD", 4)
    for name in ("libmpi.so.12", "libmpi.so.40", "libmpi.so", "libmpi_abi.so.1"):
        try:
            lib = ctypes.CDLL(name, mode=no_load | getattr(os, "RTLD_GLOBAL", 0))
        except OSError:
            continue
        if hasattr(lib, "MPIX_Query_cuda_support"):
            return bool(lib.MPIX_Query_cuda_support())
        if hasattr(lib, "MPIX_GPU_query_support"):
            supported = ctypes.c_int(0)
            cuda = ctypes.c_int(0)  # MPIX_GPU_SUPPORT_CUDA
            return lib.MPIX_GPU_query_support(cuda, ctypes.byref(supported)) == 0 and bool(supported.value)
    return False


def _check_op(op: str):
    if op not in _OPS:
        raise ValueError(f"reduction op = {op!r}: must be one of {', '.join(_OPS)}")


def _check_counts(counts: np.ndarray, size: int):
    if counts.shape != (size,):
        raise ValueError(f"counts: expected one per rank ({size}), got shape {counts.shape}")
    if np.any(counts < 0):
        raise ValueError(f"counts must be >= 0, got {counts.tolist()}")


def _copy(value):
    return value.copy() if isinstance(value, np.ndarray) else value


def _bytes(records: np.ndarray) -> np.ndarray:
    # mpi4py sends the raw bytes of a structured array; a plain uint8 view of them is what it accepts.
    return records.view(np.uint8) if records.dtype.fields is not None else records


def _slice(buffer, offset: int, count: int, itemsize: int):
    """Records offset ... offset + count of a buffer, as bytes: a numpy structured or uint8 array, or a
    wp.array of bytes (a CUDA buffer for a CUDA-aware MPI: slicing keeps __cuda_array_interface__)."""
    if isinstance(buffer, np.ndarray):
        buffer = _bytes(buffer).reshape(-1)
    return buffer[offset * itemsize : (offset + int(count)) * itemsize]
