"""Reference driver: the shots of a physics-benchmark request simulated by pooltool.

Run by pooltool's own interpreter (it imports nothing from poolbot: standard library, numpy and
pooltool only)::

    PYTHON physics/pooltool_ref.py < request.json > result.json

Request: ``{"balls": [[x, y] | null] * 16, "angles": [...], "speeds": [...], "table": {...},
"ball": {...}, "physics": {...}, "geometry": {"pockets": [[x, y]] * 6}}`` in poolbot's table
frame (``geometry``: poolbot's derived table, ``physics.geometry``, which this script cannot
import) (origin at the corner of the cushion
noses of rails x=0 and y=0, x along the length L, y along the width W, ball 0 the cue ball).
Every shot starts from the same layout: the cue ball leaves centre-struck (velocity at
``angle``, counter-clockwise from +x, no spin, so it slides first). Result: ``first_contact``
(the first ball the cue ball touches, -1 none, -2 pooltool raised), ``pocketed`` (``[ball,
pocket]`` in the order they drop), ``seconds`` and ``per_shot_seconds`` (wall time of building
each shot's system, simulating it and reading its events; the table, engine and one warm-up shot
that compiles pooltool's numba code are outside it), ``cpu_seconds`` (the same span in process
CPU time: a fairer figure on a loaded machine), ``errors`` (shots pooltool raised on) with the
first ``error_messages``, ``version``, ``models``.

Frame: pooltool's cushion noses run over ``0..w`` in x and ``0..l`` in y (the length along y).
poolbot's frame is turned +90° onto it: ``X = W - y``, ``Y = x``, directions ``φ_pt = φ + π/2``.
Pooltool's pockets are numbered by where their centres fall in poolbot's frame (the nearest of
the request's pocket centres, numbered as poolbot numbers them).

Physics (pooltool's resolver, built here, not its default):
- ball–ball ``FrictionalInelastic`` with a ball–ball friction of exactly 0 (an Alciatore fit with
  a = b = 0): the normal components exchange with restitution ``e_b``, tangential velocity and
  all spin unchanged — poolbot's frictionless collision. (``FrictionlessElastic`` has no
  restitution, so it is not used.)
- cushions and jaws: ``UnrealisticLinear`` / ``UnrealisticCircular`` with ``restitution=True``:
  the normal velocity is reversed and scaled by ``e_c``, the parallel one and the spin kept.
- ball parameters R, m, u_s, u_r, e_b, e_c, g and the spinning friction u_sp from the request
  (irrelevant here: no shot makes spin about the vertical); u_b is unused.
- trajectories (sliding, rolling) are pooltool's fixed ones; a shot ends when every ball rests.

Table (a ``PocketTableSpecs``): playing surface l = L, w = W between the cushion noses.
poolbot's pocket model is a straight 45° cut at a corner (mouth ``w_c`` across it, ``w_c/√2`` of
each rail removed) and a gap ``w_s`` in a long rail, point jaws at the mouth ends, and a ball is
gone once its centre crosses the mouth's drop line (the cut line; the rail line of a side
pocket). The specs chosen to come closest:
- ``corner_pocket_width = w_c``, ``side_pocket_width = w_s``, both pocket angles 0 (pooltool then
  cuts the same ``w_c/√2`` of rail and its jaw walls run straight back from the mouth ends);
- jaw radii 0.1 mm (point jaws; pooltool rounds the mouth ends with circles of this radius);
- pooltool sinks a ball when its centre enters the pocket's circle. The circle has the mouth's
  half-width r (so it fills the channel between the jaw walls) and sits behind the drop line so
  that its error against the line is ± the same: the centre is ``d = (r + sqrt(r² - h²)) / 2``
  behind the line, with ``h = r - R`` the half-width of the mouth a ball centre can pass. It
  reaches ``r - d`` in front of the line at the middle and lies ``r - d`` behind it at the jaws
  (2.4 mm for the corners, 3.8 mm for the sides of the default table).
poolbot's rattle-out of balls faster than ``sink_speed`` has no pooltool counterpart.
"""

from __future__ import annotations

import json
import math
import sys
import time
from typing import Any

import numpy as np

N_BALLS = 16
JAW_RADIUS = 1e-4  # m: pooltool's rounded mouth ends, as close to poolbot's point jaws as is safe
CUSHION_WIDTH = 0.05  # m: how far pooltool's jaw walls reach back (beyond the drop line: unused)
MAX_EVENTS = 20_000  # a shot with more events is stopped (pooltool then sets the balls at rest)
ERROR_CONTACT = -2  # first_contact of a shot pooltool raised on
BALL_IDS = ["cue"] + [str(i) for i in range(1, N_BALLS)]


def fail(message: str) -> None:
    """Bad request: a message on stderr and exit status 2 (the caller shows it)."""
    print(f"pooltool_ref: {message}", file=sys.stderr)
    raise SystemExit(2)


def pocket_offset(half_mouth: float, radius: float) -> float:
    """Distance of a pocket circle's centre behind its drop line (see the module docstring)."""
    h = max(half_mouth - radius, 0.0)
    return 0.5 * (half_mouth + math.sqrt(half_mouth**2 - h**2))


def build_table(req: dict[str, Any]) -> Any:
    import pooltool as pt
    from pooltool.objects.table.specs import PocketTableSpecs

    t, R = req["table"], float(req["ball"]["radius"])
    L, W = float(t["length"]), float(t["width"])
    wc, ws = float(t["corner_mouth"]), float(t["side_mouth"])
    rc, rs = wc / 2, ws / 2
    # Corner: the drop line lies w_c/2 in front of the rails' corner point, pooltool's depth is
    # measured from that point along the diagonal.
    specs = PocketTableSpecs(
        l=L, w=W, cushion_width=CUSHION_WIDTH,
        corner_pocket_width=wc, corner_pocket_angle=0.0,
        corner_pocket_depth=pocket_offset(rc, R) - wc / 2,
        corner_pocket_radius=rc, corner_jaw_radius=JAW_RADIUS,
        side_pocket_width=ws, side_pocket_angle=0.0,
        side_pocket_depth=pocket_offset(rs, R), side_pocket_radius=rs,
        side_jaw_radius=JAW_RADIUS,
    )
    return pt.Table.from_table_specs(specs)


def build_engine() -> Any:
    from pooltool.physics.engine import PhysicsEngine
    from pooltool.physics.resolve.ball_ball.friction import AlciatoreBallBallFriction
    from pooltool.physics.resolve.ball_ball.frictional_inelastic import FrictionalInelastic
    from pooltool.physics.resolve.ball_cushion.unrealistic import (
        UnrealisticCircular,
        UnrealisticLinear,
    )
    from pooltool.physics.resolve.ball_pocket import CanonicalBallPocket
    from pooltool.physics.resolve.resolver import Resolver
    from pooltool.physics.resolve.stick_ball.instantaneous_point import InstantaneousPoint
    from pooltool.physics.resolve.transition import CanonicalTransition

    resolver = Resolver(
        ball_ball=FrictionalInelastic(friction=AlciatoreBallBallFriction(a=0.0, b=0.0, c=0.0)),
        ball_linear_cushion=UnrealisticLinear(restitution=True),
        ball_circular_cushion=UnrealisticCircular(restitution=True),
        ball_pocket=CanonicalBallPocket(),
        stick_ball=InstantaneousPoint(),
        transition=CanonicalTransition(),
    )
    return PhysicsEngine(resolver=resolver)


def pocket_numbers(table: Any, ours: np.ndarray, W: float) -> dict[str, int]:
    """pooltool pocket id → poolbot pocket number, by the nearest of poolbot's pocket centres
    ``ours`` (6, 2)."""
    numbers = {}
    for pid, pocket in table.pockets.items():
        X, Y = pocket.center[0], pocket.center[1]
        xy = np.array([Y, W - X])  # back into poolbot's frame
        numbers[pid] = int(np.argmin(np.linalg.norm(ours - xy, axis=1)))
    return numbers


def make_system(req: dict[str, Any], table: Any, angle: float, speed: float) -> Any:
    import pooltool as pt
    import pooltool.constants as const

    b, p = req["ball"], req["physics"]
    W = float(req["table"]["width"])
    params = dict(
        R=float(b["radius"]), m=float(b["mass"]), u_s=float(p["sliding_friction"]),
        u_r=float(p["rolling_friction"]), e_b=float(p["restitution_ball"]),
        e_c=float(p["restitution_cushion"]), g=float(p["gravity"]),
    )
    if "spinning_friction" in p:  # pooltool's u_sp = u_sp_proportionality * R
        params["u_sp_proportionality"] = float(p["spinning_friction"]) / params["R"]
    balls = {}
    for i, xy in enumerate(req["balls"]):
        if xy is None:
            continue
        x, y = float(xy[0]), float(xy[1])
        balls[BALL_IDS[i]] = pt.Ball.create(BALL_IDS[i], xy=(W - y, x), **params)
    cue_ball = balls["cue"]
    phi = angle + math.pi / 2
    cue_ball.state.rvw[1] = [speed * math.cos(phi), speed * math.sin(phi), 0.0]
    cue_ball.state.s = const.sliding
    return pt.System(cue=pt.Cue(cue_ball_id="cue"), table=table, balls=balls)


def outcome(system: Any, pockets: dict[str, int]) -> tuple[int, list[list[int]]]:
    """First ball the cue ball touched (-1: none) and the ``[ball, pocket]`` drops in order."""
    from pooltool.events import EventType

    number = {bid: i for i, bid in enumerate(BALL_IDS)}
    first, dropped = -1, []
    for event in system.events:
        if event.event_type == EventType.BALL_BALL and first < 0 and "cue" in event.ids:
            other = event.ids[1] if event.ids[0] == "cue" else event.ids[0]
            first = number[other]
        elif event.event_type == EventType.BALL_POCKET:
            dropped.append([number[event.ids[0]], pockets[event.ids[1]]])
    return first, dropped


def simulate_shot(req, table, engine, pockets, angle, speed) -> tuple[int, list[list[int]]]:
    import pooltool as pt

    system = make_system(req, table, angle, speed)
    pt.simulate(system, engine=engine, inplace=True, max_events=MAX_EVENTS)
    return outcome(system, pockets)


def check_request(req: Any) -> None:
    if not isinstance(req, dict):
        fail("the request must be a JSON object")
    for key in ("balls", "angles", "speeds", "table", "ball", "physics", "geometry"):
        if key not in req:
            fail(f"the request lacks {key!r}")
    balls = req["balls"]
    if not isinstance(balls, list) or len(balls) != N_BALLS:
        fail(f"'balls' must list {N_BALLS} entries ([x, y] or null)")
    for i, xy in enumerate(balls):
        if xy is not None and not (
            isinstance(xy, list) and len(xy) == 2
            and all(isinstance(c, int | float) and math.isfinite(c) for c in xy)
        ):
            fail(f"ball {i} must be [x, y] (finite numbers) or null, got {xy!r}")
    if balls[0] is None:
        fail("the cue ball (ball 0) is missing")
    for key in ("angles", "speeds"):
        values = req[key]
        if not isinstance(values, list) or not all(
            isinstance(v, int | float) and math.isfinite(v) for v in values
        ):
            fail(f"{key!r} must be a list of finite numbers")
    if len(req["angles"]) != len(req["speeds"]):
        fail("'angles' and 'speeds' must be equally long")
    if any(v <= 0 for v in req["speeds"]):
        fail("every speed must be positive (m/s)")
    for key in ("table", "ball", "physics", "geometry"):
        if not isinstance(req[key], dict):
            fail(f"{key!r} must be a JSON object")
    pockets = req["geometry"].get("pockets")
    if not (isinstance(pockets, list) and len(pockets) == 6 and all(
        isinstance(p, list) and len(p) == 2 and all(isinstance(c, int | float) for c in p)
        for p in pockets
    )):
        fail("'geometry' needs 'pockets': six [x, y] pocket centres")


def main() -> None:
    try:
        req = json.load(sys.stdin)
    except json.JSONDecodeError as exc:
        fail(f"the request is not JSON: {exc}")
    check_request(req)
    try:
        import pooltool as pt

        table = build_table(req)
        engine = build_engine()
    except (KeyError, TypeError, ValueError) as exc:
        fail(f"pooltool refused the table or parameters: {exc!r}")
    W = float(req["table"]["width"])
    pockets = pocket_numbers(table, np.array(req["geometry"]["pockets"], float), W)

    angles = [float(a) for a in req["angles"]]
    speeds = [float(v) for v in req["speeds"]]
    if angles:  # warm-up (numba compilation), not timed, not reported
        try:
            simulate_shot(req, table, engine, pockets, angles[0], speeds[0])
        except Exception:  # noqa: BLE001 - the timed run reports it per shot
            pass

    first_contact, pocketed, per_shot, cpu, errors = [], [], [], [], []
    for k, (angle, speed) in enumerate(zip(angles, speeds, strict=True)):
        start, cpu_start = time.perf_counter(), time.process_time()
        try:
            first, dropped = simulate_shot(req, table, engine, pockets, angle, speed)
        except Exception as exc:  # noqa: BLE001 - a shot pooltool fails on is recorded
            first, dropped = ERROR_CONTACT, []
            errors.append(f"shot {k}: {exc!r}"[:300])
        per_shot.append(time.perf_counter() - start)
        cpu.append(time.process_time() - cpu_start)
        first_contact.append(first)
        pocketed.append(dropped)

    json.dump({
        "first_contact": first_contact,
        "pocketed": pocketed,
        "seconds": sum(per_shot),
        "per_shot_seconds": per_shot,
        "cpu_seconds": sum(cpu),
        "errors": len(errors),
        "error_messages": errors[:20],
        "version": pt.__version__,
        "models": {
            "ball_ball": "FrictionalInelastic, ball-ball friction 0 (Alciatore a=b=c=0), e_b",
            "ball_linear_cushion": "UnrealisticLinear(restitution=True): v_n *= -e_c",
            "ball_circular_cushion": "UnrealisticCircular(restitution=True): v_n *= -e_c",
            "ball_pocket": "CanonicalBallPocket (centre enters the pocket circle)",
            "transition": "CanonicalTransition",
            "table": "PocketTableSpecs: l=L, w=W, pocket widths = mouths, angles 0, "
                     f"jaw radius {JAW_RADIUS} m, pocket circle r = mouth/2 behind drop line",
            "frame": "X = W - y, Y = x, phi_pt = phi + pi/2",
            "max_events": MAX_EVENTS,
        },
    }, sys.stdout)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
