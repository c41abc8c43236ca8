"""Run storage: one folder per server run under the data folder, so nothing is ever lost.

Layout (decided here; DESIGN.md only says "kept on disk"):

    DATA/runs/20261211-235959-1a2b/      one server run (UTC start time + random suffix)
        events.jsonl                     every live event, one JSON object a line
        0001-mcu-photo.jpg               photo of shot request 1 (as received: JPEG or PNG)
        0001-mcu-detections.jpg          the same with the detections drawn on it
        0001-mcu-detection.json          vision output: balls, confidence, warnings
        0001-mcu-state.txt               the table-state file (seed §9.2), the VR → controller hop
        0001-mcu-plan.json               the plan object sent (or not) to the µC
        0002-api-photo.png               a photo POSTed to /api/plan or /api/detect ...

Every item gets the next number of the run; the tag says where it came from (``mcu`` a shot
request, ``api`` an HTTP upload, ``frame`` an unsolicited camera frame). Files are written whole
to a temporary name and renamed, so a crash never leaves half a file.
"""

from __future__ import annotations

import itertools
import json
import os
import secrets
import threading
import time
from pathlib import Path

import numpy as np

from app.server.jsonable import plain
from physics import table_state

IMAGE_SUFFIX = {b"\xff\xd8": ".jpg", b"\x89P": ".png"}


class RunStore:
    """The folder of this server run; thread-safe numbering and atomic writes."""

    def __init__(self, data_dir: str | os.PathLike):
        stamp = time.strftime("%Y%m%d-%H%M%S", time.gmtime())
        self.root = Path(data_dir) / "runs" / f"{stamp}-{secrets.token_hex(2)}"
        self.root.mkdir(parents=True, exist_ok=False)
        self._numbers = itertools.count(1)
        self._lock = threading.Lock()
        self._events = (self.root / "events.jsonl").open("a", encoding="utf-8")

    def next_item(self, tag: str) -> str:
        """A new item prefix such as ``0003-mcu``."""
        with self._lock:
            return f"{next(self._numbers):04d}-{tag}"

    def save_photo(self, item: str, data: bytes) -> Path:
        suffix = IMAGE_SUFFIX.get(data[:2], ".img")
        return self._write(f"{item}-photo{suffix}", data)

    def save_jpeg(self, item: str, name: str, data: bytes) -> Path:
        return self._write(f"{item}-{name}.jpg", data)

    def save_state(self, item: str, balls: np.ndarray) -> Path:
        return self._write(f"{item}-state.txt", table_state.format_state(balls).encode())

    def save_json(self, item: str, name: str, obj) -> Path:
        text = json.dumps(plain(obj), indent=1, allow_nan=False)
        return self._write(f"{item}-{name}.json", text.encode())

    def log_event(self, event: dict) -> None:
        line = json.dumps(plain(event), separators=(",", ":"), allow_nan=False)
        with self._lock:
            if not self._events.closed:
                self._events.write(line + "\n")
                self._events.flush()

    def path(self, name: str) -> Path | None:
        """A file of this run by bare name, or None (never a path outside the run folder)."""
        if "/" in name or "\\" in name or name.startswith("."):
            return None
        p = self.root / name
        return p if p.is_file() else None

    def close(self) -> None:
        with self._lock:
            self._events.close()

    def _write(self, name: str, data: bytes) -> Path:
        target = self.root / name
        tmp = target.with_name(f".{name}.tmp")
        tmp.write_bytes(data)
        os.replace(tmp, target)
        return target

