"""Records: the named per-particle fields one message carries, packed into one buffer.

A `RecordLayout` is a numpy structured dtype built from field names and the arrays that hold them
(numpy or `wp.array`; vectors keep their component count). Fields are laid out by decreasing
alignment, so every field of every record is naturally aligned and a buffer of records can be
viewed field by field without copies.

Host side (`pack` / `unpack`): numpy fancy indexing into a structured array.

Device side (`DeviceRecords`): one `wp.uint8` buffer of `capacity * itemsize` bytes on the state's
device, and for each field a strided `wp.array` view into it (stride = itemsize). Packing is one
gather kernel per field (`view[k] = field[index[k]]`), unpacking one `wp.copy` per field from the
view into the state array at an offset. The buffer itself is what MPI sends: directly when the MPI
library is CUDA-aware (or the device is the CPU), otherwise through a host staging buffer
(page-locked for CUDA devices) of the same bytes.
"""


import functools
from collections.abc import Mapping, Sequence

import numpy as np
import warp as wp

__all__ = ["DeviceRecords", "RecordLayout", "pack", "unpack"]


class RecordLayout:
    """Field name -> (numpy base dtype, shape of one particle's value: () or (components,)), as one
    aligned structured dtype."""

    def __init__(self, fields: Sequence[tuple[str, np.dtype, tuple[int, ...]]]):
        names = [f[0] for f in fields]
        if len(set(names)) != len(names):
            raise ValueError(f"record fields must be distinct, got {names}")
        if not fields:
            raise ValueError("a record needs at least one field")
        self.fields = tuple((name, np.dtype(base), tuple(int(s) for s in shape)) for name, base, shape in fields)
        # Largest alignment first: no padding inside a record, only at its end.
        ordered = sorted(self.fields, key=lambda f: -f[1].itemsize)
        offsets, offset = {}, 0
        for name, base, shape in ordered:
            offsets[name] = offset
            offset += base.itemsize * int(np.prod(shape, dtype=np.int64))
        alignment = max(f[1].itemsize for f in self.fields)
        itemsize = -(-offset // alignment) * alignment
        self.dtype = np.dtype({
            "names": [f[0] for f in self.fields],
            "formats": [base if shape == () else (base, shape) for _, base, shape in self.fields],
            "offsets": [offsets[f[0]] for f in self.fields],
            "itemsize": itemsize,
        })
        self.offsets = offsets
        self.itemsize = itemsize

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(f[0] for f in self.fields)

    @classmethod
    def from_arrays(cls, arrays: Mapping[str, object], names: Sequence[str]) -> "RecordLayout":
        """The layout of `names`, typed like `arrays[name]` (numpy arrays or wp.arrays)."""
        fields = []
        for name in names:
            if name not in arrays or arrays[name] is None:
                raise KeyError(f"record field {name!r} is not among the arrays ({', '.join(sorted(arrays))})")
            fields.append((name, *_base_and_components(arrays[name])))
        return cls(fields)

    def __eq__(self, other):
        return isinstance(other, RecordLayout) and self.dtype == other.dtype

    def __hash__(self):
        return hash(self.fields)

    def __repr__(self):
        return f"RecordLayout({', '.join(f'{n}:{b}{list(s)}' for n, b, s in self.fields)}; {self.itemsize} bytes)"


def _base_and_components(array) -> tuple[np.dtype, tuple[int, ...]]:
    if isinstance(array, wp.array):
        dtype = array.dtype
        if wp.types.type_is_vector(dtype):
            return np.dtype(wp.dtype_to_numpy(dtype._wp_scalar_type_)), (int(dtype._length_),)
        return np.dtype(wp.dtype_to_numpy(dtype)), ()
    a = np.asarray(array)
    if a.ndim in (1, 2):
        return a.dtype, a.shape[1:]
    raise ValueError(f"per-particle arrays are (N,) or (N, d); got shape {a.shape}")


def pack(layout: RecordLayout, arrays: Mapping[str, np.ndarray], index: np.ndarray) -> np.ndarray:
    """Records of particles `index` (host numpy arrays)."""
    index = np.asarray(index, dtype=np.int64)
    records = np.empty(len(index), dtype=layout.dtype)
    for name in layout.names:
        records[name] = np.asarray(arrays[name])[index]
    return records


def unpack(layout: RecordLayout, records: np.ndarray) -> dict[str, np.ndarray]:
    """Contiguous per-field copies of a record array."""
    return {name: np.ascontiguousarray(records[name]) for name in layout.names}


class DeviceRecords:
    """A buffer of `capacity` records on a Warp device, with a strided field view per field.

    `host()` is what MPI reads and writes: the buffer itself as numpy on the CPU device, the device
    buffer on CUDA with a CUDA-aware MPI, else a (pinned) host staging copy that `to_host` /
    `to_device` keep in step.
    """

    def __init__(self, layout: RecordLayout, capacity: int, device, warp_types: Mapping[str, object],
                 cuda_aware: bool = False, staged: bool = False):
        """staged: copy through a host buffer even where MPI could read the buffer itself (the path a
        CUDA device without CUDA-aware MPI takes, so that the CPU tests run its copies too)."""
        self.layout = layout
        self.device = wp.get_device(device)
        self.capacity = max(int(capacity), 1)
        self.warp_types = dict(warp_types)
        self.buffer = wp.zeros(self.capacity * layout.itemsize, dtype=wp.uint8, device=self.device)
        self.views = {
            name: wp.array(ptr=self.buffer.ptr + layout.offsets[name], dtype=self.warp_types[name],
                           shape=(self.capacity,), strides=(layout.itemsize,), device=self.device)
            for name in layout.names
        }
        self.direct = (not self.device.is_cuda or cuda_aware) and not staged
        self.staging = None
        if not self.direct:
            # Page-locked for a CUDA device: the copies then run at full PCIe speed.
            self.staging = wp.empty(self.capacity * layout.itemsize, dtype=wp.uint8, device="cpu",
                                    pinned=self.device.is_cuda)

    def message_buffer(self):
        """The object MPI transfers: numpy bytes on the host, a device array when CUDA-aware."""
        if not self.direct:
            return self.staging.numpy()
        return self.buffer.numpy() if self.device.is_cpu else self.buffer

    def to_host(self, count: int):
        if self.staging is not None and count:
            wp.copy(self.staging, self.buffer, count=int(count) * self.layout.itemsize)

    def to_device(self, count: int):
        if self.staging is not None and count:
            wp.copy(self.buffer, self.staging, count=int(count) * self.layout.itemsize)

    def gather(self, arrays: Mapping[str, wp.array], index: wp.array, count: int):
        """Records k < count take field values of particle index[k]."""
        if count > self.capacity:
            raise ValueError(f"{count} records do not fit a buffer of {self.capacity}")
        if count == 0:
            return
        for name in self.layout.names:
            wp.launch(_gather_kernel(self.warp_types[name]), dim=int(count),
                      inputs=[arrays[name], index], outputs=[self.views[name]], device=self.device)

    def scatter(self, arrays: Mapping[str, wp.array], start: int, count: int):
        """Field arrays[name][start : start + count] take records 0 ... count - 1."""
        if count == 0:
            return
        for name in self.layout.names:
            wp.copy(arrays[name], self.views[name], dest_offset=int(start), src_offset=0, count=int(count))

    def records(self, count: int) -> np.ndarray:
        """The first `count` records as a numpy structured array (a copy when the buffer is on a GPU)."""
        return self.buffer.numpy()[: int(count) * self.layout.itemsize].view(self.layout.dtype)


@functools.cache
def _gather_kernel(dtype):
    @wp.kernel(module="unique", enable_backward=False)
    def gather_records(source: wp.array(dtype=dtype), index: wp.array(dtype=wp.int32), target: wp.array(dtype=dtype)):
        k = wp.tid()
        target[k] = source[index[k]]

    return gather_records
