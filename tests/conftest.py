"""Shared test setup: JAX on the CPU."""

import os

os.environ.setdefault("JAX_PLATFORMS", "cpu")
