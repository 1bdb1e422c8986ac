"""Test setup: Warp's CPU device and a kernel cache that persists between runs of the suite."""

import os
from pathlib import Path

import pytest

os.environ.setdefault("WARP_CACHE_PATH", str(Path(__file__).resolve().parent.parent / ".warp_cache"))

import warp as wp  # noqa: E402

wp.config.kernel_cache_dir = os.environ["WARP_CACHE_PATH"]
wp.config.enable_backward = False
wp.config.quiet = True
if hasattr(wp, "LOG_WARNING"):
    wp.config.log_level = wp.LOG_WARNING
wp.init()

REPO = Path(__file__).resolve().parent.parent
CONFIGS = REPO / "configs"


@pytest.fixture(scope="session")
def device():
    return "cpu"


@pytest.fixture(scope="session")
def configs_dir():
    return CONFIGS
