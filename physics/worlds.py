"""Worlds a shot is really played in: poolbot's own simulator, or pooltool's default physics.

Self-play plans every shot with poolbot's model and then plays it in a *world*; in the world
``poolbot`` the model is exact, in the world ``pooltool`` the shot runs through an independent
engine (pooltool 0.6.0 with its default models: ball–ball friction, Stronge's compliant cushion;
poolbot's table, balls and pocket mouths). A world has one method::

    play(balls, angles, speeds, params) -> physics.SimResult   # (16, 2) layout, (N,) shots

:class:`PooltoolWorld` keeps one pooltool process for its lifetime (``physics/pooltool_ref.py
--serve`` in pooltool's interpreter, JSON lines), so a self-play run starts pooltool once, not
per shot. Its resting balls are brought into a state poolbot accepts: a ball pooltool left at
rest just past poolbot's drop line of a pocket (pooltool's pocket is a circle, poolbot's a line;
they differ by up to a few mm near the jaws) is set back onto the table side of that line.

:func:`playing` makes a world the current one for a block; :func:`play` plays in the current
world (poolbot's when none is set).
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import subprocess
from pathlib import Path
from typing import Protocol

import numpy as np

from physics.errors import BadInput
from physics.params import Params

WORLDS = ("poolbot", "pooltool")
SERVE_DRIVER = Path(__file__).with_name("pooltool_ref.py")
DROP_MARGIN = 1e-4  # m: a ball set back from a drop line rests this far in front of it
N_BALLS = 16


class World(Protocol):
    name: str

    def play(self, balls, angles, speeds, params: Params): ...


class PoolbotWorld:
    """poolbot's own simulator: the planner's model is the truth."""

    name = "poolbot"

    def play(self, balls, angles, speeds, params: Params):
        from physics import simulate

        return simulate(balls, np.atleast_1d(angles), np.atleast_1d(speeds), params)

    def close(self) -> None:
        pass


class PooltoolWorld:
    """Shots played by pooltool in its own interpreter ``python`` (one process, kept)."""

    name = "pooltool"

    def __init__(self, python: str, params: Params, models: str = "default",
                 pockets: str = "poolbot") -> None:  # fmt: skip
        self.python, self.models, self.pockets = python, models, pockets
        self.config = _config(params, models, pockets)
        self.shots = 0
        self.errors: list[str] = []
        try:
            self.proc = subprocess.Popen(
                [python, str(SERVE_DRIVER), "--serve"], stdin=subprocess.PIPE,
                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, bufsize=1,
            )  # fmt: skip
        except OSError as exc:
            raise BadInput(
                f"could not start pooltool with {python}: {exc}",
                hint="make one with shared/tools/install-pooltool DIR and pass DIR/bin/python",
            ) from exc
        self._send(self.config)

    def _send(self, obj) -> None:
        try:
            self.proc.stdin.write(json.dumps(obj) + "\n")
            self.proc.stdin.flush()
        except (BrokenPipeError, OSError) as exc:
            raise self._died() from exc

    def _died(self) -> BadInput:
        err = self.proc.stderr.read()[-500:] if self.proc.poll() is not None else ""
        return BadInput(
            f"the pooltool process ({self.python}) stopped: {err.strip() or 'no message'}",
            hint="check that this interpreter imports pooltool (install-pooltool makes one)",
        )

    def play_one(self, balls: np.ndarray, angle: float, speed: float, params: Params) -> dict:
        rows = [None if np.isnan(x) else [float(x), float(y)] for x, y in balls]
        self._send({"balls": rows, "angle": float(angle), "speed": float(speed)})
        line = self.proc.stdout.readline()
        if not line:
            raise self._died()
        self.shots += 1
        return json.loads(line)

    def play(self, balls, angles, speeds, params: Params):
        from physics.simulator import SimResult

        balls = np.asarray(balls, float)
        angles, speeds = np.atleast_1d(angles), np.atleast_1d(speeds)
        n = len(angles)
        final = np.full((n, N_BALLS, 2), np.nan)
        pocket = np.full((n, N_BALLS), -1)
        first = np.full(n, -1)
        cushion = np.zeros(n, bool)
        events = np.zeros(n, int)
        truncated = np.zeros(n, bool)
        for i in range(n):
            out = self.play_one(balls, angles[i], max(float(speeds[i]), 1e-6), params)
            if "error" in out:
                # pooltool failed on this shot: the balls stay where they were (a dead shot).
                self.errors.append(out["error"])
                final[i] = balls
                truncated[i] = True
                continue
            first[i] = out["first_contact"]
            cushion[i] = out["cushion_after"]
            events[i] = out["events"]
            for b, p in out["pocketed"]:
                pocket[i, b] = p
            for b, xy in enumerate(out["final"]):
                if xy is not None and pocket[i, b] < 0:
                    final[i, b] = on_table_side(np.asarray(xy, float), params)
        return SimResult(final=final, pocket=pocket, first_contact=first,
                         cushion_after_contact=cushion, rest_time=np.zeros(n), events=events,
                         truncated=truncated)  # fmt: skip

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.stdin.close()
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


def _config(params: Params, models: str, pockets: str) -> dict:
    from physics.geometry import table_geometry

    t, b, ph = params.table, params.ball, params.physics
    keys = ("sliding_friction", "rolling_friction", "restitution_ball", "restitution_cushion",
            "gravity", "nose_friction", "spinning_friction")  # fmt: skip
    return {
        "models": models, "pockets": pockets, "nose_height": ph.nose_height,
        "default_models": {"a": ph.ball_friction_a, "b": ph.ball_friction_b,
                           "c": ph.ball_friction_c, "omega_ratio": ph.cushion_omega_ratio},
        "table": dataclasses.asdict(t),  # the pockets' facings, noses and depths too
        "ball": {"radius": b.radius, "mass": b.mass},
        "physics": {f: getattr(ph, f) for f in keys},
        "geometry": {"pockets": table_geometry(params).pockets.tolist()},
    }  # fmt: skip


def on_table_side(xy: np.ndarray, params: Params) -> np.ndarray:
    """A resting centre behind poolbot's drop line of a pocket (pooltool kept it on its slate),
    set back along the pocket's axis to just in front of that line. A ball resting in the jaws,
    in front of the line, is a valid table state and stays where pooltool left it (moving it
    could put it on a ball beside it)."""
    from physics.geometry import table_geometry

    g = table_geometry(params)
    r = np.array([float(xy[0]), float(xy[1])])
    p = g.in_pocket(r[0], r[1])
    if p < 0:
        return r
    depth, _ = g._frame(r[0], r[1])
    return r - (depth[p] - g.depths[p] + DROP_MARGIN) * g.aim_normals[p]


_current: list = []


@contextlib.contextmanager
def playing(world):
    """Make ``world`` the one :func:`play` plays in, for the block; it is closed after it."""
    _current.append(world)
    try:
        yield world
    finally:
        _current.pop()
        world.close()


def play(balls, angles, speeds, params: Params):
    """Play shots in the current world (poolbot's simulator when none is set)."""
    world = _current[-1] if _current else PoolbotWorld()
    return world.play(balls, angles, speeds, params)


def make(name: str, params: Params, python: str | None = None):
    """A world by name: ``poolbot`` or ``pooltool`` (which needs pooltool's ``python``)."""
    if name == "poolbot":
        return PoolbotWorld()
    if name == "pooltool":
        if not python:
            raise BadInput(
                "--world pooltool needs pooltool's interpreter",
                hint="pass --pooltool PYTHON (shared/tools/install-pooltool DIR makes one)",
            )
        return PooltoolWorld(python, params)
    raise BadInput(f"unknown world {name!r}", hint=f"use one of {', '.join(WORLDS)}")
