"""Shared fixtures: every kernel test runs on every Warp device present."""

import zlib

import numpy as np
import pytest
import warp as wp

wp.config.log_level = wp.LOG_WARNING  # no banner, no module-load lines
wp.init()

from perlin_warp import _pool, prepare_cache  # noqa: E402
from perlin_warp.cli import kept_input  # noqa: E402

# Reused CPU buffers come back filled with 0xFF bytes (NaN, -1) in every test: a kernel that
# reads memory it has not written gets garbage, not a previous call's plausible numbers.
_pool.POISON = 0xFF

DEVICES = ["cpu"] + (["cuda:0"] if wp.is_cuda_available() else [])


@pytest.fixture(autouse=True)
def no_kept_preparation():
    """Every test starts with no preparation and no file kept from another test (prepare_cache, cli.kept_input)."""
    prepare_cache.clear()
    kept_input.clear()
    yield


@pytest.fixture(params=DEVICES)
def device(request):
    """Each available Warp device in turn: ``cpu``, and ``cuda:0`` when present."""
    return request.param


@pytest.fixture
def rng(request):
    """A generator seeded from the test's name: reproducible, distinct per test."""
    return np.random.default_rng(zlib.crc32(request.node.nodeid.encode()))
