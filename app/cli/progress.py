"""A line on stderr while JAX compiles the simulator, so that a cold first run is not a silent
10 s.

JAX logs a persistent-cache miss (``jax._src.compiler``, DEBUG) just before it compiles a
program, ``physics.compiled`` logs (DEBUG) before it traces one of the simulator's programs that
it found neither in memory nor on disk, and JAX records each compile's duration when it is done
(``jax.monitoring``). A program whose
compile is still running ``ANNOUNCE_AFTER`` seconds after its miss gets the line, once per
process: the small programs compiled on every run (a few ms each) stay silent, and a warm run —
every big program loaded from the cache — prints nothing.
"""

from __future__ import annotations

import logging
import sys
import threading

ANNOUNCE_AFTER = 2.0  # s a compile must run before the line is printed (a warm run compiles
# only tiny programs, a few tens of ms each; the simulator's first compile takes ~10 s)
MESSAGE = "compiling the simulator (first run only, ~10 s)…"
MISS = "PERSISTENT COMPILATION CACHE MISS"
STARTS = {"jax._src.compiler": MISS, "physics.compiled": "compiling program"}  # logger: line
COMPILED = "/jax/core/compile/backend_compile_duration"

_lock = threading.Lock()
_timer: threading.Timer | None = None
_announced = False
_installed = False
_stream = None  # None: sys.stderr as it is when the line is printed


def _say() -> None:
    global _announced
    with _lock:
        if _announced:
            return
        _announced = True
    try:
        print(MESSAGE, file=_stream or sys.stderr, flush=True)
    except (ValueError, OSError):  # stderr closed under the process: nothing to tell
        pass


def _on_miss() -> None:
    global _timer
    with _lock:
        if _announced or _timer is not None:
            return
        _timer = threading.Timer(ANNOUNCE_AFTER, _say)
        _timer.daemon = True
        _timer.start()


def _on_duration(event: str, duration: float, **_) -> None:
    global _timer
    if event != COMPILED:
        return
    with _lock:
        if _timer is not None:
            _timer.cancel()
            _timer = None


class _MissFilter(logging.Filter):
    """Sees the lines that start a compile; lets through only what the logger showed before."""

    def __init__(self, shown_from: int, start: str):
        super().__init__()
        self.shown_from = shown_from
        self.start = start

    def filter(self, record: logging.LogRecord) -> bool:
        if record.levelno < logging.INFO and record.getMessage().startswith(self.start):
            _on_miss()
        return record.levelno >= self.shown_from


def announce_compiles(stream=None) -> None:
    """From now on, print :data:`MESSAGE` on ``stream`` (stderr) when a long compile starts."""
    global _installed, _stream
    if stream is not None:
        _stream = stream
    if _installed:
        return
    _installed = True
    import jax.monitoring

    for name, start in STARTS.items():
        logger = logging.getLogger(name)
        shown_from = logger.getEffectiveLevel()
        logger.addFilter(_MissFilter(shown_from, start))
        logger.setLevel(logging.DEBUG)
    jax.monitoring.register_event_duration_secs_listener(_on_duration)


def announced() -> bool:
    """Whether the line was printed in this process."""
    return _announced
