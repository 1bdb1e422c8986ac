"""Count what warp_sph asks of Warp: kernel launches, host reads and writes, synchronisations.

    with LaunchCounter() as counter, counter.phase_of(sim.integrator, "step"):
        sim.step(16)
    counter.per_call("step")          # {"launch": 23.0, "d2h": 0.0, ...} per integrator step
    counter.events("step", "d2h")     # each read with the warp_sph line that made it

A development tool (tests/run/test_step_launches.py, benchmarks/profile_step.py), not used by a run.
While active it replaces functions of the `warp` module and methods of `warp.array` with counting
wrappers; warp_sph calls them through the module (`wp.launch`, `array.numpy()`), so every call is
seen. Only the outermost Warp call counts (`numpy()` copying through `wp.copy` is one host read).

Kinds of event (`KINDS`):
  launch      wp.launch / wp.launch_tiled (name: the kernel's key)
  native      device work launched without wp.launch: HashGrid.build, radix_sort_pairs, array_scan
  memset      array.fill_ / zero_ (device work, capturable)
  copy        wp.copy between two arrays of one device (device work, capturable)
  d2h         a device-to-host read: array.numpy(), .list(), .to("cpu"), np.asarray(array), str(array),
              wp.copy into a host array from a device array. Counted on the CPU device too, where
              nothing moves, because on a GPU each of these is a synchronous copy.
  h2d         a host-to-device write: array.assign(host data), wp.array(host data), wp.copy from a
              host array into a device array (on a GPU a copy that a captured graph cannot replay)
  sync        wp.synchronize, synchronize_device, synchronize_stream, synchronize_event
  alloc       a new device array (wp.empty, zeros, full, clone, ...)
  capture     the start of a graph capture (wp.capture_begin)
  graph       a graph replay (wp.capture_launch)
On the CPU device a wp.copy is "copy" whatever its arrays (both live in host memory): the copies
warp_sph makes inside a step are between state arrays of the run's device.
"""

from __future__ import annotations

import collections
import contextlib
import functools
import os
import sys
import time
from dataclasses import dataclass, field

import warp as wp

KINDS = ("launch", "native", "memset", "copy", "d2h", "h2d", "sync", "alloc", "capture", "graph")
HOST_READS = ("d2h", "sync")
"""Kinds that make the host wait for the device."""

_PACKAGE = os.path.dirname(os.path.abspath(__file__))
_WARP = os.path.dirname(os.path.abspath(wp.__file__))
_SELF = os.path.abspath(__file__)


@dataclass
class Event:
    kind: str
    name: str
    phase: str | None
    where: str
    """file:line of the innermost warp_sph frame that made the call (or of the caller, outside warp_sph)."""
    stack: list[str] = field(default_factory=list)
    """warp_sph frames, outermost first (only for host reads and writes, syncs and allocations)."""
    seconds: float = 0.0
    """Host time of the call (with host_timing: on the CPU device, a kernel's run time)."""


def _is_cpu(device) -> bool:
    try:
        return wp.get_device(device).is_cpu
    except Exception:
        return False


def _location(with_stack: bool) -> tuple[str, list[str]]:
    """(where, stack): the innermost warp_sph frame outside Warp and this module (or the first
    frame outside them when no warp_sph frame called), and with_stack the warp_sph frames."""
    first_outside, where, stack = "", "", []
    frame = sys._getframe(1)
    root = os.path.dirname(_PACKAGE)
    while frame is not None:
        path = os.path.abspath(frame.f_code.co_filename)
        if path != _SELF and not path.startswith(_WARP + os.sep):
            if not first_outside:
                first_outside = f"{os.path.relpath(path)}:{frame.f_lineno}"
            if path.startswith(_PACKAGE + os.sep):
                text = f"{os.path.relpath(path, root)}:{frame.f_lineno}"
                where = where or text
                if not with_stack:
                    break
                stack.append(f"{text} in {frame.f_code.co_name}")
        frame = frame.f_back
    return where or first_outside, stack[::-1]


class LaunchCounter:
    """A context manager recording Event objects; see the module docstring.

    host_timing: time each call on the host (with the CPU device, whose launches are synchronous,
    each kernel's run time). trace: record where every event comes from, launches included
    (host reads, writes, syncs and allocations always record their warp_sph stack)."""

    def __init__(self, host_timing: bool = False, trace: bool = False):
        self.host_timing = host_timing
        self.trace = trace
        self.records: list[Event] = []
        self.calls = collections.Counter()
        """phase -> calls of the methods tagged with it (phase_of)."""
        self.phase: str | None = None
        self._depth = 0
        self._saved = []
        self._active = False

    # --- recording ------------------------------------------------------------------------------
    def _record(self, kind, name, seconds=0.0):
        detailed = self.trace or kind not in ("launch", "native", "memset", "copy", "graph")
        where, stack = _location(detailed) if detailed else ("", [])
        self.records.append(Event(kind, name, self.phase, where, stack, seconds))

    def _wrap(self, owner, attr, classify):
        """Replace owner.attr by a wrapper; classify(*args, **kwargs) -> (kind, name) or None (not counted)."""
        original = getattr(owner, attr)
        counter = self

        @functools.wraps(original)
        def wrapper(*args, **kwargs):
            if counter._depth or not counter._active:
                return original(*args, **kwargs)
            found = classify(*args, **kwargs)
            counter._depth += 1
            try:
                if found is None:
                    return original(*args, **kwargs)
                start = time.perf_counter() if counter.host_timing else 0.0
                result = original(*args, **kwargs)
                counter._record(*found, time.perf_counter() - start if counter.host_timing else 0.0)
                return result
            finally:
                counter._depth -= 1

        self._saved.append((owner, attr, original))
        setattr(owner, attr, wrapper)

    def __enter__(self):
        array = wp.array

        def kernel_name(kernel, *args, **kwargs):
            return ("launch", getattr(kernel, "key", str(kernel)))

        def copy_kind(dest, src, *args, **kwargs):
            d_cpu, s_cpu = dest.device.is_cpu, src.device.is_cpu
            if d_cpu and not s_cpu:
                return ("d2h", "wp.copy")
            if s_cpu and not d_cpu:
                return ("h2d", "wp.copy")
            return ("copy", "wp.copy")

        def to_kind(self_, device, *args, **kwargs):
            return ("d2h", "array.to(cpu)") if _is_cpu(device) else ("copy", "array.to")

        def assign_kind(self_, src):
            return None if isinstance(src, array) else ("h2d", "array.assign(host data)")

        def init_data_kind(self_, data, dtype, shape, device, *args, **kwargs):
            return ("h2d", "wp.array(host data)")

        def named(kind, name):
            return lambda *args, **kwargs: (kind, name)

        self._wrap(wp, "launch", kernel_name)
        if hasattr(wp, "launch_tiled"):
            self._wrap(wp, "launch_tiled", kernel_name)
        self._wrap(wp, "copy", copy_kind)
        for name in ("synchronize", "synchronize_device", "synchronize_stream", "synchronize_event"):
            self._wrap(wp, name, named("sync", f"wp.{name}"))
        self._wrap(wp, "capture_begin", named("capture", "wp.capture_begin"))
        self._wrap(wp, "capture_launch", named("graph", "wp.capture_launch"))
        self._wrap(wp.HashGrid, "build", named("native", "HashGrid.build"))
        self._wrap(wp.utils, "radix_sort_pairs", named("native", "radix_sort_pairs"))
        self._wrap(wp.utils, "array_scan", named("native", "array_scan"))
        self._wrap(array, "numpy", named("d2h", "array.numpy"))
        self._wrap(array, "list", named("d2h", "array.list"))
        self._wrap(array, "__array__", named("d2h", "np.asarray(array)"))
        self._wrap(array, "__str__", named("d2h", "str(array)"))
        self._wrap(array, "to", to_kind)
        self._wrap(array, "assign", assign_kind)
        self._wrap(array, "_init_from_data", init_data_kind)
        self._wrap(array, "_init_new", named("alloc", "new array"))
        self._wrap(array, "fill_", named("memset", "array.fill_"))
        self._wrap(array, "zero_", named("memset", "array.zero_"))
        self._active = True
        return self

    def __exit__(self, *exc):
        self._active = False
        while self._saved:
            owner, attr, original = self._saved.pop()
            setattr(owner, attr, original)
        return False

    @contextlib.contextmanager
    def phase_of(self, obj, method: str, phase: str | None = None):
        """Tag what happens inside calls of obj.method (an instance attribute replaces the bound
        method while the context lasts) with `phase` (default: the method's name), and count the calls."""
        phase = phase or method
        original = getattr(obj, method)
        counter = self

        @functools.wraps(original)
        def tagged(*args, **kwargs):
            outer = counter.phase
            counter.phase = phase
            counter.calls[phase] += 1
            try:
                return original(*args, **kwargs)
            finally:
                counter.phase = outer

        setattr(obj, method, tagged)
        try:
            yield self
        finally:
            if obj.__dict__.get(method) is tagged:
                del obj.__dict__[method]

    @contextlib.contextmanager
    def phase_named(self, phase: str | None):
        """Tag what happens inside the block with `phase` (calls are not counted)."""
        outer, self.phase = self.phase, phase
        try:
            yield self
        finally:
            self.phase = outer

    # --- reading --------------------------------------------------------------------------------
    def events(self, phase=..., kind=None) -> list[Event]:
        """The events of `phase` (any phase if omitted) and `kind` (a name or a tuple of names; any if None)."""
        kinds = (kind,) if isinstance(kind, str) else kind
        return [e for e in self.records if (phase is ... or e.phase == phase) and (kinds is None or e.kind in kinds)]

    def totals(self, phase=...) -> dict[str, int]:
        """Events of each kind in `phase`."""
        found = collections.Counter(e.kind for e in self.events(phase))
        return {k: found.get(k, 0) for k in KINDS}

    def per_call(self, phase: str) -> dict[str, float]:
        """Events of each kind per call of the methods tagged `phase`."""
        calls = self.calls[phase]
        return {k: v / calls if calls else float("nan") for k, v in self.totals(phase).items()}

    def by_name(self, phase=..., kind="launch") -> dict[str, tuple[int, float]]:
        """name -> (count, host seconds) of the events of `kind` in `phase`, most frequent first."""
        count, seconds = collections.Counter(), collections.Counter()
        for e in self.events(phase, kind):
            count[e.name] += 1
            seconds[e.name] += e.seconds
        return {name: (n, seconds[name]) for name, n in count.most_common()}

    def describe(self, events) -> str:
        """One line per distinct (kind, name, where), with its count and warp_sph call stack."""
        grouped = collections.Counter((e.kind, e.name, e.where, " <- ".join(reversed(e.stack))) for e in events)
        return "\n".join(f"  {n} x {kind} {name} at {where}" + (f"\n      stack: {stack}" if stack else "")
                         for (kind, name, where, stack), n in grouped.most_common())

