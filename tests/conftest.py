"""Shared test setup: JAX on the CPU, and a persistent compilation cache of this test run only
(commands that enable the cache must neither read nor fill the user's own cache)."""

import os
import tempfile

os.environ.setdefault("JAX_PLATFORMS", "cpu")
os.environ.setdefault("POOLBOT_JAX_CACHE", tempfile.mkdtemp(prefix="poolbot-test-jax-"))
