"""Corrections of a misread table state, and the confirm-before-shot gate (issues 13 and 16).

The dashboard draws the detected balls over the photo (``vision.pipeline.overlay``); a person
moves, renumbers or removes a ball there and sends the whole corrected table state. Then:

- a correction is checked (:func:`physics.table_state.validate`), saved with the run
  (``<run>-correction.json``: the detected and the corrected state, and when; and
  ``<run>-corrected-state.txt``), shown on every dashboard (a ``correction`` event) and planned
  again: by the pipeline's worker when that run's shot waits for confirmation, else at once (a
  photo planned for the dashboard), and that new plan is the one a shot is taken from;
- with ``confirm_before_shot`` on, a shot request's plan is not sent until the person confirms
  it (``confirm`` events: ``waiting``, ``confirmed``, ``corrected``, ``expired``, ``cancelled``).
  After ``CONFIRM_WAIT`` seconds nothing is sent; the machine's own shot timeout then ends its
  wait, as for any shot that never comes.

Default (``auto``): on with a real board (``--serial``), off with the virtual robot. A real
robot striking from a misread table wastes a turn or fouls, and the photo and the table are in
front of the person anyway; the virtual robot's own camera is read by its own renderer, and
practice runs there are unattended. The dashboard switches it for the running server.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field

import numpy as np

from physics import table_state
from physics.errors import BadInput

CONFIRM_WAIT = 60.0  # s a planned shot waits for the person's confirmation (the µC waits 90 s)
POLL = 0.1  # s between looks at a cancel while waiting


@dataclass
class Pending:
    """A planned shot waiting for confirmation: its run, table state and plan."""

    run: str
    balls: np.ndarray
    plan: dict
    since: float
    decision: threading.Event = field(default_factory=threading.Event)
    corrected: np.ndarray | None = None  # a corrected state to plan again from
    confirmed: bool = False


class Confirmation:
    def __init__(self, hub, store, params, enabled: bool, wait: float = CONFIRM_WAIT):
        self.hub = hub
        self.store = store
        self.params = params
        self.enabled = bool(enabled)
        self.wait = wait
        self._lock = threading.Lock()
        self.pending: Pending | None = None

    # -- the setting ----------------------------------------------------------------------------
    def status(self) -> dict:
        p = self.pending
        return {"confirm_before_shot": self.enabled, "wait_s": self.wait,
                "pending": None if p is None else {"run": p.run, "since": p.since,
                                                   "left_s": max(0.0, self.wait - (
                                                       time.monotonic() - p.since))}}

    def set_enabled(self, enabled: bool) -> dict:
        self.enabled = bool(enabled)
        self.hub.publish("confirm", state="setting", confirm_before_shot=self.enabled)
        return self.status()

    # -- the pipeline's side: called on its worker thread ---------------------------------------
    def before_shot(self, run: str, balls: np.ndarray, plan: dict, cancelled,
                    replan) -> dict | None:
        """The plan to shoot from, or None (not confirmed in time, cancelled, or the corrected
        table has no shot). Returns ``plan`` at once when confirmation is off. ``cancelled()``
        says the request was cancelled; ``replan(balls) -> plan`` plans a corrected state."""
        if not self.enabled:
            return plan
        while True:
            pending = Pending(run, np.array(balls, float), plan, time.monotonic())
            with self._lock:
                self.pending = pending
            self.hub.publish("confirm", state="waiting", run=run, wait_s=self.wait,
                             shot=plan.get("shot"))
            outcome = self._wait(pending, cancelled)
            with self._lock:
                if self.pending is pending:
                    self.pending = None
            if outcome == "confirmed":
                self.hub.publish("confirm", state="confirmed", run=run)
                return plan
            if outcome != "corrected":
                self.hub.publish("confirm", state=outcome, run=run,
                                 detail="the shot was not sent" + (
                                     f": not confirmed within {self.wait:.0f} s"
                                     if outcome == "expired" else ""))
                return None
            balls = pending.corrected
            self.hub.publish("confirm", state="corrected", run=run,
                             detail="planning again from the corrected table")
            plan = replan(balls)
            if plan.get("shot") is None:
                return None

    def _wait(self, pending: Pending, cancelled) -> str:
        deadline = pending.since + self.wait
        while time.monotonic() < deadline:
            if cancelled():
                return "cancelled"
            if pending.decision.wait(POLL):
                return "corrected" if pending.corrected is not None else "confirmed"
        return "expired"

    # -- the dashboard's side: called from the routes -------------------------------------------
    def confirm(self, run: str | None) -> dict:
        """Confirm the waiting shot (of ``run``, when given)."""
        with self._lock:
            p = self.pending
            if p is None or (run and run != p.run):
                raise BadInput("no shot is waiting for confirmation" + (
                    f" from run {run}" if run else ""),
                    hint="a shot waits for confirmation only after a take-shot press, with "
                    "confirm before shot on", code="nothing_to_confirm")
            p.confirmed = True
            p.decision.set()
        return {"confirmed": True, "run": p.run}

    def correct(self, run: str, balls, detected, replan) -> dict:
        """Check and save a corrected table state for ``run``; plan again from it. ``detected``
        is the state the camera gave (saved beside it); ``replan(balls) -> plan`` is used when
        no shot of that run waits (the waiting one is planned again by the pipeline's worker).
        Returns ``{"run", "balls", "planned": "now" | "by_the_shot", "plan"}``."""
        balls = _as_state(balls)
        table_state.validate(balls, self.params)
        record = {"run": run, "time": time.time(), "detected": _rows(detected),
                  "corrected": _rows(balls), "changes": changes(detected, balls)}
        saved = self.store.save_json(run, "correction", record) is not None
        saved &= self.store.save_state(f"{run}-corrected", balls) is not None
        self.hub.publish("correction", run=run, balls=_rows(balls), changes=record["changes"])
        with self._lock:
            p = self.pending
            if p is not None and p.run == run:
                p.corrected = balls
                p.decision.set()
                return {"run": run, "balls": _rows(balls), "planned": "by_the_shot",
                        "plan": None, "stored": saved}
        plan = replan(balls)
        return {"run": run, "balls": _rows(balls), "planned": "now", "plan": plan,
                "stored": saved}


def changes(before, after) -> list[str]:
    """What a correction changed, in words: ``ball 5 removed``, ``ball 9 moved 41 mm``…"""
    out = []
    before = _as_state(before) if before is not None else np.full((16, 2), np.nan)
    for n in range(16):
        a, b = before[n], after[n]
        had, has = bool(np.isfinite(a).all()), bool(np.isfinite(b).all())
        if had and not has:
            out.append(f"ball {n} removed")
        elif has and not had:
            out.append(f"ball {n} added at ({b[0]:.3f}, {b[1]:.3f}) m")
        elif had and has and np.linalg.norm(a - b) > 1e-4:
            out.append(f"ball {n} moved {np.linalg.norm(a - b) * 1000:.0f} mm")
    return out


def _as_state(balls) -> np.ndarray:
    try:
        rows = [(np.nan, np.nan) if b is None else (float(b[0]), float(b[1])) for b in balls]
        state = np.array(rows, float).reshape(-1, 2)
    except (TypeError, ValueError, IndexError):
        raise BadInput("a table state is 16 entries, each [x, y] in metres or null",
                       hint="send balls as [[x, y] or null × 16], ball ids 0-15 in order",
                       code="invalid_table_state") from None
    if state.shape != (16, 2):
        raise BadInput(f"a table state holds 16 balls, got {len(state)}",
                       hint="send balls as [[x, y] or null × 16], ball ids 0-15 in order",
                       code="invalid_table_state")
    return state


def _rows(balls) -> list:
    if balls is None:
        return [None] * 16
    return [None if not np.isfinite(b).all() else [round(float(b[0]), 5), round(float(b[1]), 5)]
            for b in _as_state(balls)]
