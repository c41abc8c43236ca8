"""The server's watchdog: one thread that, every ``PERIOD`` seconds, puts a stuck pipeline back to
idle (:meth:`app.server.pipeline.Pipeline.watchdog`), retries a data disk that refused a write
(:meth:`app.server.storage.RunStore.retry`, so a freed disk is seen within about a second, with no
restart), and every ``RETENTION_PERIOD`` seconds applies the retention policy. Nothing it meets
ends it: a failed check is logged and the next one runs.
"""

from __future__ import annotations

import logging
import threading
import time

log = logging.getLogger("poolbot.watchdog")

PERIOD = 1.0  # s between checks
RETENTION_PERIOD = 600.0  # s between retention passes (one also runs at start)


class Watchdog:
    def __init__(self, pipeline, store, period: float = PERIOD):
        self.pipeline = pipeline
        self.store = store
        self.period = period
        self.actions: list[str] = []  # what it did, newest last (tests, status)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> None:
        self._thread = threading.Thread(target=self._run, name="watchdog", daemon=True)
        self._thread.start()

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)

    def check(self) -> None:
        """One round: the pipeline, then the disk."""
        why = self.pipeline.watchdog()
        if why:
            self.actions.append(why)
        if not self.store.ok:
            self.store.retry()

    def _run(self) -> None:
        next_retention = 0.0
        while not self._stop.wait(self.period):
            try:
                self.check()
                if time.monotonic() >= next_retention:
                    next_retention = time.monotonic() + RETENTION_PERIOD
                    self.store.enforce_retention()
            except Exception:  # the watchdog must outlive what it watches
                log.exception("watchdog check failed")
