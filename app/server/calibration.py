"""The server's calibration: a shot record for every executed shot, the fit in the background,
and a fitted parameters file applied without a restart.

- :meth:`Calibration.seen` (the pipeline, at every photo's table state) and
  :meth:`Calibration.sent` (when a shot was receipted): the table state a shot was planned from
  and the shot are held until the next photo; that photo's table state is the record's after
  state. The record is screened (``physics.records.outcome_problem``: a ball that reappeared, a
  fresh rack, a cue ball that did not move, a ball no shot near this one touches) on this
  module's own thread, so the pipeline never waits for it, then appended to the run's
  ``shots.jsonl`` — or left out, with the reason kept (``left_out``) and published.
- :meth:`Calibration.calibrate_now`: ``physics.calibrate.fit`` on every record of this data
  folder's runs, on a background thread (the robot keeps playing); the result is written to the
  run's ``fitted.toml`` and applied.
- :meth:`Calibration.reload`: a fitted file (the last fit's, or one in a run folder of the data
  folder) applied to the planner's parameters now: the physics, power and noise keys it holds
  replace the current ones; the virtual robot's own table is never changed.

Every change is published as a ``calibration`` event (the dashboard's panel).
"""

from __future__ import annotations

import json
import queue
import threading
import time
import tomllib
from collections import deque
from pathlib import Path

import numpy as np

from physics.errors import BadInput
from physics.params import Params
from physics.records import ShotRecord, outcome_problem, read_records, record_json

RECORDS_FILE = "shots.jsonl"
FITTED_FILE = "fitted.toml"
LEFT_OUT_KEPT = 20  # recent left-out reasons shown
CLOSE_WAIT = 120.0  # s close() waits for the batch a stopped fit is in
FITTED_SECTIONS = ("physics", "powers", "noise")  # what a fitted file may change


class Calibration:
    def __init__(self, hub, store, planner):
        self.hub, self.store, self.planner = hub, store, planner
        self._lock = threading.Lock()
        self._last: tuple[np.ndarray, str] | None = None  # (table state, item) of the last photo
        self._pending: dict | None = None  # the shot sent, waiting for the next photo
        self._jobs: queue.Queue = queue.Queue()
        self._stopping = threading.Event()
        self.records = 0  # appended in this run
        self.left_out: deque[str] = deque(maxlen=LEFT_OUT_KEPT)
        self.left_out_count = 0
        self.fit_state = "idle"  # idle, running, done, failed
        self.fit_error: str | None = None
        self.fit: dict | None = None  # the last fit's figures (FitResult.to_json)
        self.fit_seconds: float | None = None
        self.applied: str | None = None  # the fitted file now in use (relative to the data dir)
        self.version = 0  # counts changes: a client keeps the newest status it got
        self._thread = threading.Thread(target=self._work, name="calibration", daemon=True)
        self._thread.start()

    # -- records ------------------------------------------------------------------------------
    @property
    def records_path(self) -> Path:
        return self.store.root / RECORDS_FILE

    def seen(self, balls: np.ndarray, item: str) -> None:
        """A photo's table state: the after state of the shot sent before it, if any."""
        balls = np.array(balls, float)
        with self._lock:
            pending, self._pending = self._pending, None
            self._last = (balls, item)
        if pending is not None:
            self._jobs.put(("record", {**pending, "after": balls, "after_item": item}))

    def sent(self, shot: dict, item: str) -> None:
        """The shot of ``item`` was executed (receipted): it waits for the next photo."""
        with self._lock:
            if self._last is None or self._last[1] != item:
                return  # no table state of this shot's own photo
            self._pending = {"before": self._last[0], "item": item, "shot": {
                k: shot[k] for k in ("angle", "power", "x", "y") if k in shot}}  # fmt: skip

    def _record(self, job: dict) -> None:
        line = record_json(job["before"], job["shot"], job["after"], run=self.store.name,
                           before_item=job["item"], after_item=job["after_item"],
                           time=time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()))  # fmt: skip
        rec = ShotRecord(before=job["before"], angle=float(job["shot"]["angle"]),
                         power=int(job["shot"]["power"]), after=job["after"])  # fmt: skip
        why = outcome_problem(rec, self.planner.params)
        if why is not None:
            self.left_out_count += 1
            self.left_out.append(f"{job['item']}: {why}")
            self._changed(left=f"{job['item']}: {why}")
            return
        text = json.dumps(line, separators=(",", ":"), allow_nan=False) + "\n"
        try:
            self.store.disk.append(self.records_path, text)
        except OSError as exc:
            self.left_out_count += 1
            self.left_out.append(f"{job['item']}: not stored ({exc.strerror or exc})")
            return
        self.records += 1
        self._changed()

    def record_files(self) -> list[Path]:
        """Every run's ``shots.jsonl`` of this data folder (this run's included)."""
        runs = self.store.root.parent
        return sorted(p for p in runs.glob(f"*/{RECORDS_FILE}") if p.is_file())

    # -- the fit ------------------------------------------------------------------------------
    def calibrate_now(self) -> dict:
        """Start a fit in the background (one at a time); the status at once."""
        with self._lock:
            if self.fit_state == "running":
                raise BadInput("a calibration is already running",
                               hint="wait for it: the panel shows when it is done", code="busy")
            self.fit_state, self.fit_error = "running", None
        self._jobs.put(("fit", None))
        self._changed()
        return self.status()

    def _fit(self) -> None:
        from physics.calibrate import fit, screen

        t0 = time.perf_counter()
        try:
            params = self.planner.params
            records, _ = read_records(self.record_files(), params)
            records, _ = screen(records, params)
            result = fit(records, params, stop=self._stopping.is_set)
            path = self.store.root / FITTED_FILE
            self.store.disk.write(path, result.to_toml().encode())
            self.fit = result.to_json()
            self._apply(path)
            self.fit_state = "done"
        except BadInput as exc:
            self.fit_state, self.fit_error = "failed", f"{exc.detail} ({exc.hint})"
        except Exception as exc:  # the robot keeps playing; the panel says what failed
            self.fit_state, self.fit_error = "failed", f"{type(exc).__name__}: {exc}"
        self.fit_seconds = time.perf_counter() - t0
        self._changed()

    # -- applying a fitted file ---------------------------------------------------------------
    def reload(self, name: str | None = None) -> dict:
        """Apply a fitted file: ``name`` ``RUN/FILE.toml`` in the data folder's runs, or None for
        this run's ``fitted.toml``."""
        self._apply(self._resolve(name))
        self._changed()
        return self.status()

    def _resolve(self, name: str | None) -> Path:
        runs = self.store.root.parent
        if name is None:
            path = self.store.root / FITTED_FILE
        else:
            parts = Path(name).parts
            if (len(parts) != 2 or any(p in ("", ".", "..") or p.startswith(".") for p in parts)
                    or not parts[1].endswith(".toml")):  # fmt: skip
                raise BadInput(f"bad fitted file name {name!r}",
                               hint="give RUN/FILE.toml of the data folder's runs, e.g. "
                               f"{self.store.name}/{FITTED_FILE}", code="bad_name")  # fmt: skip
            path = runs / parts[0] / parts[1]
        if not path.is_file():
            raise BadInput(f"no fitted file {path.parent.name}/{path.name}",
                           hint="press calibrate now first (it writes fitted.toml), or give an "
                           "existing RUN/FILE.toml", code="not_found")  # fmt: skip
        return path

    def _apply(self, path: Path) -> None:
        try:
            data = tomllib.loads(path.read_text(encoding="utf-8"))
        except (OSError, tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
            raise BadInput(f"fitted file {path.name} cannot be read: {exc}",
                           hint="write it with poolbot calibrate -o FILE") from None  # fmt: skip
        other = sorted(set(data) - set(FITTED_SECTIONS))
        if other:
            raise BadInput(f"fitted file {path.name} has section(s) {other}",
                           hint=f"a fitted file holds only {', '.join(FITTED_SECTIONS)}")
        params: Params = self.planner.params.with_values(data)
        with self.planner.lock:  # never between two plans' halves
            self.planner.params = params
        self.applied = f"{path.parent.name}/{path.name}"

    # -- the panel ----------------------------------------------------------------------------
    def _changed(self, **extra) -> None:
        with self._lock:
            self.version += 1
        self.hub.publish("calibration", **self.status(), **extra)

    def status(self) -> dict:
        p = self.planner.params
        current = {"physics": {k: getattr(p.physics, k) for k in _fitted_keys(p)},
                   "powers": list(p.powers.speeds),
                   "noise": {"angle_deg": p.noise.angle_deg, "speed_rel": p.noise.speed_rel,
                             "model_rel": p.noise.model_rel}}  # fmt: skip
        return {
            "records": self.records, "records_file": f"{self.store.name}/{RECORDS_FILE}",
            "left_out": self.left_out_count, "left_out_recent": list(self.left_out),
            "fit_state": self.fit_state, "fit_error": self.fit_error,
            "fit_seconds": self.fit_seconds, "fit": self.fit, "applied": self.applied,
            "current": current, "version": self.version,
        }  # fmt: skip

    def _work(self) -> None:
        while True:
            kind, job = self._jobs.get()
            if kind == "stop":
                return
            try:
                if kind == "record":
                    self._record(job)
                else:
                    self._fit()
            except Exception as exc:  # a bug must not end the thread: the panel shows it
                self.left_out.append(f"internal: {type(exc).__name__}: {exc}")

    def close(self, timeout: float = CLOSE_WAIT) -> None:
        """Stop: a fit running is abandoned at its next batch (JAX must not run while the
        interpreter exits), then the thread ends."""
        self._stopping.set()
        self._jobs.put(("stop", None))
        self._thread.join(timeout)


def _fitted_keys(params: Params) -> list[str]:
    from physics.calibrate import available

    return [c.path.split(".", 1)[1] for c in available(params)]
