"""Run storage: one folder per server run under the data folder, bounded, and never a fault that
stops the robot.

Layout (decided here; DESIGN.md only says "kept on disk"):

    DATA/runs/20261211-235959-1a2b/      one server run (UTC start time + random suffix)
        events.jsonl                     every live event, one JSON object a line
        events.1.jsonl                   the previous part of it, once the log was rotated
        0001-mcu-photo.jpg               photo of shot request 1 (as received: JPEG or PNG)
        0001-mcu-detections.jpg          the same with the detections drawn on it
        0001-mcu-detection.json          vision output: balls, confidence, warnings
        0001-mcu-state.txt               the table-state file (seed §9.2), the VR → controller hop
        0001-mcu-plan.json               the plan object sent (or not) to the µC, to replay it
        0002-api-photo.png               a photo POSTed to /api/plan or /api/detect ...

Every item gets the next number of the run; the tag says where it came from (``mcu`` a shot
request, ``api`` an HTTP upload, ``frame`` an unsolicited camera frame). Files are written whole
to a temporary name and renamed, so a crash never leaves half a file, and a failed write removes
its temporary file.

Faults: no write ever raises to its caller. A failed write (disk full, folder read-only) turns
:attr:`RunStore.health` to a state the dashboard shows ("data disk full: photos are not being
kept"), the write returns None and the robot keeps playing. Events that could not be logged wait
in a bounded queue; :meth:`RunStore.retry` (called every second by the server's watchdog) writes
them, or a probe file, and turns the health back to ``ok`` as soon as the disk takes writes again.
All file operations go through a :class:`Disk`, the injection point of the fault tests and of
``poolbot bench load`` (:class:`FaultyDisk`).

Retention (:class:`Retention`): the data folder is kept under a size cap (default 2 GB) and runs
older than an age (default 30 days) are deleted, oldest first, never the run being written unless
it alone is over the cap (then its oldest items go); the event log is rotated past a size (default
50 MB, two parts kept). Plan files keep what is needed to replay a plan (the table state, the
group, the shot, its scores), not the ball paths the dashboard draws (they are recomputed from the
shot): the paths were nine tenths of a plan file.
"""

from __future__ import annotations

import errno
import itertools
import json
import logging
import os
import secrets
import shutil
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from app.server.jsonable import plain
from physics import table_state

log = logging.getLogger("poolbot.storage")

IMAGE_SUFFIX = {b"\xff\xd8": ".jpg", b"\x89P": ".png"}
NAME_LIMIT = 200  # characters of a file name a client may ask for
PENDING_EVENTS = 2000  # event lines kept in memory while the disk refuses them
PLAN_HEAVY_KEYS = ("paths", "sweep")  # dropped from stored plans: recomputed from the shot
FULL = (errno.ENOSPC, getattr(errno, "EDQUOT", errno.ENOSPC))
READ_ONLY = (errno.EROFS, errno.EACCES, errno.EPERM)


@dataclass(frozen=True)
class Retention:
    """How much of the data folder is kept (README: "Storage and retention")."""

    max_bytes: int = 2_000_000_000  # all runs together
    max_age_days: float = 30.0  # runs older than this are deleted
    max_log_bytes: int = 50_000_000  # the event log is rotated past this (two parts kept)


class Disk:
    """The file operations of a run store; tests and the load benchmark substitute faults."""

    def write(self, path: Path, data: bytes) -> None:
        with open(path, "wb") as f:
            f.write(data)

    def replace(self, src: Path, dst: Path) -> None:
        os.replace(src, dst)

    def append(self, path: Path, text: str) -> None:
        with open(path, "a", encoding="utf-8") as f:
            f.write(text)

    def remove(self, path: Path) -> None:
        path.unlink(missing_ok=True)


class FaultyDisk(Disk):
    """A disk that fails every write with ``error`` (an errno) while ``error`` is set."""

    def __init__(self, error: int | None = None):
        self.error = error

    def _check(self) -> None:
        if self.error is not None:
            raise OSError(self.error, os.strerror(self.error))

    def write(self, path: Path, data: bytes) -> None:
        with open(path, "wb") as f:  # the file is created, then the disk fills up
            self._check()
            f.write(data)

    def replace(self, src: Path, dst: Path) -> None:
        self._check()
        super().replace(src, dst)

    def append(self, path: Path, text: str) -> None:
        self._check()
        super().append(path, text)


@dataclass
class StorageHealth:
    """What the dashboard shows of the data disk."""

    state: str = "ok"  # ok, full, read_only, failed
    detail: str = ""
    since: float | None = None
    failed_writes: int = 0
    dropped_events: int = 0
    recovered: int = 0  # times the disk came back

    def to_json(self) -> dict:
        return {"state": self.state, "detail": self.detail, "since": self.since,
                "failed_writes": self.failed_writes, "dropped_events": self.dropped_events,
                "recovered": self.recovered}


def fault_message(exc: OSError) -> tuple[str, str]:
    """(state, what the user reads) for a failed write; never a path."""
    if exc.errno in FULL:
        return "full", "data disk full: photos are not being kept"
    if exc.errno in READ_ONLY:
        return "read_only", "the run folder is read-only: photos and plans are not being kept"
    return "failed", f"the data disk failed ({exc.strerror or 'error'}): photos are not being kept"


def slim_plan(plan: dict) -> dict:
    """A plan object as stored: without the ball paths and the chart (recomputed on replay)."""
    if not isinstance(plan, dict):
        return plan
    out = {k: v for k, v in plan.items() if k not in PLAN_HEAVY_KEYS}
    if isinstance(out.get("alternatives"), list):
        out["alternatives"] = [slim_plan(a) for a in out["alternatives"]]
    return out


class RunStore:
    """The folder of this server run; thread-safe numbering, atomic writes that never raise."""

    def __init__(self, data_dir: str | os.PathLike, disk: Disk | None = None,
                 retention: Retention | None = None):
        self.data_dir = Path(data_dir)
        stamp = time.strftime("%Y%m%d-%H%M%S", time.gmtime())
        self.root = self.data_dir / "runs" / f"{stamp}-{secrets.token_hex(2)}"
        self.root.mkdir(parents=True, exist_ok=False)
        self.disk = disk or Disk()
        self.retention = retention or Retention()
        self.health = StorageHealth()
        self.on_health: Callable[[StorageHealth], None] | None = None  # state changes
        self._numbers = itertools.count(1)
        self._lock = threading.Lock()
        self._log_lock = threading.RLock()  # a health listener may log an event
        self._pending: deque[str] = deque()
        self._log_bytes = 0
        self._closed = False
        self._written_since_check = 0
        # One retention pass at a time: two passes over the same listing would each count only
        # their own deletions and trim the run being written far below the cap.
        self._retention_lock = threading.Lock()
        self.deleted: list[str] = []  # names of what retention deleted (tests, log)

    @property
    def name(self) -> str:
        """The run's name (what responses show; never the absolute path)."""
        return self.root.name

    @property
    def ok(self) -> bool:
        return self.health.state == "ok"

    def next_item(self, tag: str) -> str:
        """A new item prefix such as ``0003-mcu``."""
        with self._lock:
            return f"{next(self._numbers):04d}-{tag}"

    # -- writes: each returns the file's path, or None when the disk refused it ----------------
    def save_photo(self, item: str, data: bytes) -> Path | None:
        suffix = IMAGE_SUFFIX.get(bytes(data[:2]), ".img")
        return self._write(f"{item}-photo{suffix}", data)

    def save_jpeg(self, item: str, name: str, data: bytes) -> Path | None:
        return self._write(f"{item}-{name}.jpg", data)

    def save_state(self, item: str, balls: np.ndarray) -> Path | None:
        return self._write(f"{item}-state.txt", table_state.format_state(balls).encode())

    def save_json(self, item: str, name: str, obj) -> Path | None:
        if name == "plan":
            obj = slim_plan(obj)
        text = json.dumps(plain(obj), separators=(",", ":"), allow_nan=False)
        return self._write(f"{item}-{name}.json", text.encode())

    def log_event(self, event: dict) -> None:
        """Append one event to the log; kept in memory (bounded) while the disk refuses it."""
        if event.get("type") == "plan" and isinstance(event.get("plan"), dict):
            event = {**event, "plan": slim_plan(event["plan"])}
        elif event.get("type") == "sweep":
            event = {k: v for k, v in event.items() if k != "sweep"}  # kept in NNNN-sweep.json
        try:
            line = json.dumps(plain(event), separators=(",", ":"), allow_nan=False) + "\n"
        except (TypeError, ValueError, RecursionError):
            log.exception("an event could not be logged")
            return
        with self._log_lock:
            if self._closed:
                return
            if len(self._pending) >= PENDING_EVENTS:
                self._pending.popleft()
                self.health.dropped_events += 1
            self._pending.append(line)
            self._flush_log_locked()

    def retry(self) -> bool:
        """Try the disk again (the watchdog's call, every second); True when it is ``ok``."""
        if self.ok:
            return True
        with self._log_lock:
            if self._pending:
                self._flush_log_locked()
                return self.ok
        probe = self.root / ".probe"
        tmp = self.root / ".probe.tmp"
        try:
            self.disk.write(tmp, b"ok")
            self.disk.replace(tmp, probe)
        except OSError as exc:
            self._remove_quietly(tmp)
            self._failed(exc)
            return False
        self._remove_quietly(probe)
        self._succeeded()
        return True

    def path(self, name: str) -> Path | None:
        """A file of this run by bare name, or None (never a path outside the run folder)."""
        if (not name or len(name) > NAME_LIMIT or "/" in name or "\\" in name or "\0" in name
                or name.startswith(".")):
            return None
        p = self.root / name
        try:
            return p if p.is_file() else None
        except OSError:
            return None

    def close(self) -> None:
        with self._log_lock:
            self._flush_log_locked()
            self._closed = True

    # -- retention ------------------------------------------------------------------------------
    def enforce_retention(self, now: float | None = None, wait: bool = True) -> int:
        """Delete what the retention policy does not keep; returns the bytes freed.

        Passes never overlap: a call waits for a pass in progress (``wait=False``, the
        background trigger's, returns 0 at once instead: the running pass does the work)."""
        if not self._retention_lock.acquire(blocking=wait):
            return 0
        try:
            return self._enforce_retention(time.time() if now is None else now)
        finally:
            self._retention_lock.release()

    def _enforce_retention(self, now: float) -> int:
        r = self.retention
        runs_dir = self.data_dir / "runs"
        freed = 0
        try:
            runs = sorted((p for p in runs_dir.iterdir() if p.is_dir()), key=lambda p: p.name)
        except OSError:
            return 0
        sizes = {p: _tree_size(p) for p in runs}
        for run in runs:
            if run == self.root:
                continue
            try:
                age_days = (now - run.stat().st_mtime) / 86400
            except OSError:
                continue
            if age_days > r.max_age_days:
                freed += self._delete_run(run, sizes.pop(run))
        total = sum(sizes.values())
        for run in [p for p in sizes if p != self.root]:  # oldest first
            if total <= r.max_bytes:
                break
            size = sizes.pop(run)
            freed += self._delete_run(run, size)
            total -= size
        if total > r.max_bytes:  # this run alone is over the cap: its oldest items go
            items = sorted(p for p in self.root.iterdir()
                           if p.is_file() and p.name[:4].isdigit())
            for p in items:
                if total <= r.max_bytes * 0.9:
                    break
                size = _file_size(p)
                self._remove_quietly(p)
                self.deleted.append(p.name)
                total -= size
                freed += size
        self._written_since_check = 0
        return freed

    def _delete_run(self, run: Path, size: int) -> int:
        shutil.rmtree(run, ignore_errors=True)
        self.deleted.append(run.name)
        log.info("retention: deleted run %s (%d bytes)", run.name, size)
        return size

    # -- internals --------------------------------------------------------------------------------
    def _write(self, name: str, data: bytes) -> Path | None:
        target = self.root / name
        tmp = target.with_name(f".{name}.tmp")
        try:
            self.disk.write(tmp, data)
            self.disk.replace(tmp, target)
        except OSError as exc:
            self._remove_quietly(tmp)
            self._failed(exc)
            return None
        self._succeeded()
        self._count_written(len(data))
        return target

    def _flush_log_locked(self) -> None:
        if not self._pending:
            return
        text = "".join(self._pending)
        events = self.root / "events.jsonl"
        try:
            if self._log_bytes + len(text) > self.retention.max_log_bytes and self._log_bytes:
                self.disk.replace(events, self.root / "events.1.jsonl")
                self._log_bytes = 0
            self.disk.append(events, text)
        except OSError as exc:
            self._failed(exc)
            return
        self._pending.clear()
        self._log_bytes += len(text)
        self._count_written(len(text))
        self._succeeded()

    def _count_written(self, size: int) -> None:
        self._written_since_check += size
        if self._written_since_check > self.retention.max_bytes // 20:
            threading.Thread(target=self.enforce_retention, kwargs={"wait": False},
                             name="retention", daemon=True).start()
            self._written_since_check = 0

    def _failed(self, exc: OSError) -> None:
        state, detail = fault_message(exc)
        h = self.health
        h.failed_writes += 1
        changed = h.state != state
        if changed:
            h.state, h.detail, h.since = state, detail, time.time()
            log.warning("storage: %s (%s)", detail, exc.strerror)
            self._notify()

    def _succeeded(self) -> None:
        h = self.health
        if h.state != "ok":
            h.state, h.detail, h.since = "ok", "", time.time()
            h.recovered += 1
            log.info("storage: the data disk takes writes again")
            self._notify()

    def _notify(self) -> None:
        if self.on_health is not None:
            try:
                self.on_health(self.health)
            except Exception:  # reporting must never become the fault
                log.exception("storage health listener failed")

    def _remove_quietly(self, path: Path) -> None:
        try:
            self.disk.remove(path)
        except OSError:
            pass


def _file_size(p: Path) -> int:
    try:
        return p.stat().st_size
    except OSError:
        return 0


def _tree_size(root: Path) -> int:
    total = 0
    for dirpath, _, files in os.walk(root):
        for f in files:
            total += _file_size(Path(dirpath) / f)
    return total
