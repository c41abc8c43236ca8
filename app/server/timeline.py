"""The timeline of one shot request: its stages, their times and attempts, as the dashboard shows.

Stages, in order (seed §2.4): ``request`` (55 received, 200 answered), ``photo`` (capture request
→ photo), ``vision`` (photo → table state), ``plan`` (table state → shot), ``sent`` (shot frame
written), ``receipt`` (the µC's 200). Times are seconds since the request arrived. A run from a
photo uploaded by hand starts at ``photo`` and ends at ``plan``.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field

STAGES = ("request", "photo", "vision", "plan", "sent", "receipt")


@dataclass
class Stage:
    name: str
    state: str = "pending"  # pending, running, done, error, skipped
    start: float | None = None  # s since the request
    end: float | None = None
    attempts: int = 0
    detail: str = ""

    @property
    def duration(self) -> float | None:
        return None if self.start is None or self.end is None else self.end - self.start


@dataclass
class Timeline:
    run: str  # the storage item, e.g. "0003-mcu"
    source: str  # "mcu", "frame" or "api"
    t0: float = field(default_factory=time.perf_counter)
    stages: dict[str, Stage] = field(default_factory=lambda: {n: Stage(n) for n in STAGES})
    outcome: str = "running"  # running, sent, no_shot, error, planned, not_confirmed

    def now(self) -> float:
        return time.perf_counter() - self.t0

    def begin(self, name: str) -> None:
        s = self.stages[name]
        s.state, s.start, s.end = "running", self.now(), None
        s.attempts = max(s.attempts, 1)

    def finish(self, name: str, state: str = "done", attempts: int | None = None,
               detail: str = "") -> None:
        s = self.stages[name]
        if s.start is None:
            s.start = self.now()
        s.state, s.end, s.detail = state, self.now(), detail
        if attempts is not None:
            s.attempts = attempts

    def skip(self, *names: str) -> None:
        for n in names:
            if self.stages[n].state == "pending":
                self.stages[n].state = "skipped"

    def durations(self) -> dict[str, float]:
        return {n: s.duration for n, s in self.stages.items() if s.duration is not None}

    def to_json(self) -> dict:
        stages = []
        for s in self.stages.values():
            d = asdict(s)
            d["duration"] = s.duration
            stages.append(d)
        return {"run": self.run, "source": self.source, "outcome": self.outcome,
                "elapsed": self.now(), "stages": stages}
