"""Starting Warp for a run: the device it asked for, and what the user sees meanwhile.

    configure_warp()          Warp's global options for a run: no adjoint code (no gradients are taken;
                              skipping it halves compile time) and quiet compile logs. Called when a run
                              starts Warp (Engine, the CLI, init_warp), never on import
    init_warp(device)         wp.init(); for device = "cpu" without the CUDA-driver warning Warp's
                              native code prints on a machine without a GPU (Warp 1.20 has no switch
                              for it: the line is filtered from what the initialisation writes to stderr)
    resolve_device(device)    the Warp device of a run.device value ("auto": CUDA if present), or ValueError
    resolve(config)           the Warp device of run.device, or a ConfigError naming run.device that says
                              what the machine has
    CompileNotice(stream)     prints "compiling kernels (first run only) ..." once, when this process
                              starts compiling: Warp builds each module in a folder of its kernel cache
                              named <module>_p<pid>_t<thread> and renames it when done, so a new such
                              folder means a cache miss
"""

from __future__ import annotations

import os
import re
import sys
import tempfile
import threading

import warp as wp

from .parallel.comm import select_device
from .schema import ConfigError

CUDA_DRIVER_WARNING = "Could not find or load the NVIDIA CUDA driver"


def configure_warp() -> None:
    """Warp's global options for a run (idempotent): backward code off, compile logs quiet."""
    wp.config.enable_backward = False
    wp.config.quiet = True
    if hasattr(wp, "LOG_WARNING"):
        wp.config.log_level = wp.LOG_WARNING


def resolve_device(device: str | None, comm=None):
    """"auto"/None -> the first CUDA device if there is one, else the CPU. With a communicator of
    several processes "auto" and "cuda" take cuda:<node-local rank mod GPUs> (parallel.select_device)."""
    if not (device is None or isinstance(device, str)):
        return device  # already a Warp device
    if comm is not None and comm.size > 1 and device in (None, "auto", "cuda"):
        if device == "cuda" and not wp.is_cuda_available():
            raise ValueError("device = 'cuda' is not available: no CUDA device is visible to this process")
        device = select_device(comm)
    if device in (None, "auto"):
        return wp.get_device("cuda:0") if wp.is_cuda_available() else wp.get_device("cpu")
    try:
        return wp.get_device(device)
    except Exception as exc:  # Warp raises different types across versions
        available = ", ".join(str(d) for d in wp.get_devices())
        raise ValueError(f"device = {device!r} is not available: choose one of auto, {available}") from exc


def init_warp(device: str | None = None) -> None:
    """wp.init() (a no-op once done); quiet about a missing CUDA driver when the CPU was asked for."""
    configure_warp()
    if device != "cpu":
        wp.init()
        return
    sys.stderr.flush()
    try:
        saved = os.dup(2)
    except OSError:
        wp.init()
        return
    with tempfile.TemporaryFile() as capture:
        os.dup2(capture.fileno(), 2)
        try:
            wp.init()
        finally:
            sys.stderr.flush()
            os.dup2(saved, 2)
            os.close(saved)
        capture.seek(0)
        text = capture.read().decode("utf-8", errors="replace")
    kept = [line for line in text.splitlines() if CUDA_DRIVER_WARNING not in line]
    if kept:
        sys.stderr.write("\n".join(kept) + "\n")


def resolve(config):
    """The Warp device of run.device (ConfigError naming run.device if this machine has none such)."""
    name = config.run.device
    init_warp(name)
    if name.startswith("cuda") and not wp.is_cuda_available():
        found = ", ".join(str(d) for d in wp.get_devices())
        raise ConfigError("run.device", name, "", message=(
            f"config key 'run.device' = {name!r}: not available: this machine has no CUDA device (Warp found only "
            f"{found}: no NVIDIA GPU or driver); use --device cpu, or auto to take a GPU when there is one"))
    try:
        return resolve_device(name)
    except ValueError as err:
        raise ConfigError("run.device", name, "", message=f"config key 'run.device' = {name!r}: {err}") from None


class CompileNotice:
    """A thread that prints `message` once on `stream` when this process compiles a Warp module."""

    MESSAGE = "compiling kernels (first run only: Warp caches them in {cache}) ..."

    def __init__(self, stream, interval: float = 0.2):
        self.stream = stream
        self.interval = interval
        self.printed = False
        self._stop = threading.Event()
        self._thread = None
        self._pattern = re.compile(rf"_p{os.getpid()}_t\d+$")
        self._cache = None

    def __enter__(self) -> CompileNotice:
        if self.stream is None:
            return self
        configure_warp()
        wp.init()
        self._cache = wp.config.kernel_cache_dir
        if not self._cache or not os.path.isdir(self._cache):
            return self
        self._thread = threading.Thread(target=self._watch, name="warp-sph-compile-notice", daemon=True)
        self._thread.start()
        return self

    def _compiling(self) -> bool:
        try:
            return any(self._pattern.search(name) for name in os.listdir(self._cache))
        except OSError:
            return False

    def _watch(self) -> None:
        while not self._stop.wait(self.interval):
            if self._compiling():
                if not self.printed:
                    self.printed = True
                    try:
                        print(self.MESSAGE.format(cache=self._cache), file=self.stream, flush=True)
                    except (ValueError, OSError):
                        return
                return

    def __exit__(self, *exc) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)
