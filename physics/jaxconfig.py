"""JAX's configuration for poolbot, applied once, when ``physics`` is imported (its
``__init__``), before JAX itself loads: nothing else in poolbot sets a JAX flag.

- float64 (``JAX_ENABLE_X64``): event times and positions are solved to float64 precision.
- one XLA CPU device per core (``XLA_FLAGS=--xla_force_host_platform_device_count``), so that
  ``physics.simulator`` can run a large batch as one work queue per core (jit alone runs a
  while loop on one core).
- a persistent compilation cache (JAX's ``jax_compilation_cache_dir``): ``POOLBOT_JAX_CACHE``,
  default ``~/.cache/poolbot/jax``; an empty value turns it off. Programs compiling faster than
  ``MIN_COMPILE_S`` are not stored. The tests point it at ``.jax-cache/`` of the checkout
  (``tests/conftest.py``).

It sets the environment variables JAX reads when it is imported (so ``import physics`` does not
load JAX); if JAX was imported first, the same values go through ``jax.config``. Flags a user set
in the environment are kept.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

CACHE_ENV = "POOLBOT_JAX_CACHE"
DEFAULT_CACHE = Path("~/.cache/poolbot/jax")
MIN_COMPILE_S = 0.5
_DEVICE_FLAG = "xla_force_host_platform_device_count"


def cache_dir() -> str | None:
    """The compilation cache folder, None when turned off."""
    value = os.environ.get(CACHE_ENV)
    if value is None:
        return str(DEFAULT_CACHE.expanduser())
    return value or None


def configure() -> None:
    """Apply poolbot's JAX configuration (idempotent)."""
    flags = os.environ.get("XLA_FLAGS", "")
    if _DEVICE_FLAG not in flags:
        os.environ["XLA_FLAGS"] = f"{flags} --{_DEVICE_FLAG}={os.cpu_count() or 1}".strip()
    os.environ["JAX_ENABLE_X64"] = "1"
    path = cache_dir()
    if path:
        os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", path)
        os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", str(MIN_COMPILE_S))
    if "jax" in sys.modules:  # imported before physics: its flags are already read
        import jax

        jax.config.update("jax_enable_x64", True)
        if path:
            enable_compilation_cache(path)


def enable_compilation_cache(path: str | os.PathLike | None = None) -> None:
    """Persist compiled programs in ``path`` (None: ``cache_dir()``, nothing when that is off)
    from now on: a later run starts warm."""
    import jax

    path = path if path is not None else cache_dir()
    if not path:
        return
    jax.config.update("jax_compilation_cache_dir", str(path))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", MIN_COMPILE_S)


def disable_compilation_cache() -> None:
    """Compile afresh in this process (for a benchmark's compile time): the persistent cache
    is neither read nor written."""
    import jax

    jax.config.update("jax_enable_compilation_cache", False)
