"""Reference driver: the shots of a physics-benchmark request simulated by pooltool.

Run by pooltool's own interpreter (it imports nothing from poolbot: standard library, numpy and
pooltool only)::

    PYTHON physics/pooltool_ref.py < request.json > result.json
    PYTHON physics/pooltool_ref.py --serve        # JSON lines, one shot a line (see serve)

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

Options of the request: ``"models"``: ``"simple"`` (the default, below) or ``"default"``
(pooltool's default resolver: ``FrictionalInelastic`` with Alciatore's ball-ball friction,
``StrongeCompliantLinear/Circular``; their constants from ``"default_models"``: ``a, b, c,
omega_ratio``); ``"pockets"``: ``"poolbot"`` (the default, below) or ``"default"`` (pooltool's own
pocket table, "7 Ft Showood" pockets on an L x W bed); ``"nose_height"`` (m): the cushion
height; ``physics.nose_friction`` → pooltool's ``f_c``, ``physics.spinning_friction`` → its
``u_sp`` (both used by its default models only). Besides the outcome, the result has
``collisions`` (ball-ball, cushion and jaw events of each shot) and ``cue_final`` (the cue ball's
resting centre in poolbot's frame, ``null`` when pocketed).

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

Table (a ``PocketTableSpecs``): playing surface l = L, w = W between the cushion noses, and
poolbot's pockets (``physics.geometry``), which are pooltool's own kind: a mouth ``w`` between
the jaw points (``w_c/√2`` of each rail removed at a corner), facings turned ``facing_angle``
from the pocket's axis, rail and facing joined round a nose of radius ``jaw_radius``:
- ``*_pocket_width = *_mouth``, ``*_pocket_angle = *_facing_angle``, ``*_jaw_radius`` the
  same (at least 0.1 mm: pooltool needs a circle there);
- the facings reach ``cushion_width`` back from the rail, past poolbot's drop line;
- poolbot's ball is gone once its centre crosses the drop line, ``depth`` behind the mouth line;
  pooltool's once it enters the pocket's circle. The circle has the mouth's width as radius and
  sits behind the drop line so that its error against the line over the throat is ± the same:
  its centre is ``d = (r + sqrt(r² - h²)) / 2`` behind the line, ``h`` the half-width of the
  throat a ball centre can pass there (about 1 mm either way on the default table).
Without the table's facing keys (an older request) the pockets are the seed's: angles 0,
jaw radii 0.1 mm, depth 0.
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
JAW_RADIUS = 1e-4  # m: the least nose radius given to pooltool (a point jaw: 0 in poolbot)
CUSHION_WIDTH = 0.0508  # m: how far pooltool's facings reach back (pooltool's 2 in), at least
MAX_EVENTS = 20_000  # a shot with more events is stopped (pooltool then sets the balls at rest)
ERROR_CONTACT = -2  # first_contact of a shot pooltool raised on
BALL_IDS = ["cue"] + [str(i) for i in range(1, N_BALLS)]
DEFAULT_MODELS = {
    "ball_ball": "FrictionalInelastic + AlciatoreBallBallFriction (pooltool default)",
    "ball_linear_cushion": "StrongeCompliantLinear(omega_ratio) (pooltool default)",
    "ball_circular_cushion": "StrongeCompliantCircular(omega_ratio) (pooltool default)",
    "ball_pocket": "CanonicalBallPocket",
    "transition": "CanonicalTransition",
}


def fail(message: str) -> None:
    """Bad request: a message on stderr and exit status 2 (the caller shows it)."""
    print(f"pooltool_ref: {message}", file=sys.stderr)
    raise SystemExit(2)


def pocket_offset(half_throat: float, radius: float) -> float:
    """Distance of a pocket circle's centre behind its drop line (see the module docstring)."""
    h = min(max(half_throat, 0.0), radius)
    return 0.5 * (radius + math.sqrt(radius**2 - h**2))


def throat_half_width(mouth: float, angle_deg: float, depth: float, R: float) -> float:
    """Half-width of the throat a ball centre can pass at the drop line, ``depth`` behind the
    mouth: the facings close in by ``tan(angle)`` per metre, a centre keeps ``R`` from them."""
    a = math.radians(angle_deg)
    return mouth / 2 - depth * math.tan(a) - R / math.cos(a)


def build_table(req: dict[str, Any]) -> Any:
    import pooltool as pt
    from pooltool.objects.table.specs import PocketTableSpecs

    t, R = req["table"], float(req["ball"]["radius"])
    L, W = float(t["length"]), float(t["width"])
    nose = req.get("nose_height")
    height = {} if nose is None else {"cushion_height": float(nose)}
    if req.get("pockets", "poolbot") == "default":
        # pooltool's own pocket geometry (its default "7 Ft Showood" table) on an L x W bed.
        return pt.Table.from_table_specs(PocketTableSpecs(l=L, w=W, **height))
    pocket = {}
    for kind in ("corner", "side"):
        mouth = float(t[f"{kind}_mouth"])
        angle = float(t.get(f"{kind}_facing_angle", 0.0))
        depth = float(t.get(f"{kind}_depth", 0.0))
        radius = mouth  # the circle: wide, so that its arc is near straight across the throat
        behind = depth + pocket_offset(throat_half_width(mouth, angle, depth, R), radius)
        # A corner's mouth line lies w_c/2 in front of the rails' corner point, pooltool's depth
        # is measured from that point along the diagonal; a side's is the rail line.
        pocket.update({
            f"{kind}_pocket_width": mouth, f"{kind}_pocket_angle": angle,
            f"{kind}_pocket_depth": behind - (mouth / 2 if kind == "corner" else 0.0),
            f"{kind}_pocket_radius": radius,
            f"{kind}_jaw_radius": max(float(t.get(f"{kind}_jaw_radius", 0.0)), JAW_RADIUS),
        })  # fmt: skip
    reach = max(float(t.get("corner_depth", 0.0)), float(t.get("side_depth", 0.0))) + 2 * R
    specs = PocketTableSpecs(
        l=L, w=W, cushion_width=max(CUSHION_WIDTH, reach), **pocket, **height
    )
    return pt.Table.from_table_specs(specs)


def build_engine(req: dict[str, Any]) -> Any:
    if req.get("models", "simple") == "default":
        return build_default_engine(req)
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


def build_default_engine(req: dict[str, Any]) -> Any:
    """pooltool's default resolver (``default_resolver``), its model constants from the request
    (the same values by default: Alciatore a, b, c; Stronge omega ratio)."""
    from pooltool.physics.engine import PhysicsEngine
    from pooltool.physics.resolve.ball_ball.friction import AlciatoreBallBallFriction
    from pooltool.physics.resolve.ball_ball.frictional_inelastic import FrictionalInelastic
    from pooltool.physics.resolve.ball_cushion.stronge_compliant.model import (
        StrongeCompliantCircular,
        StrongeCompliantLinear,
    )
    from pooltool.physics.resolve.ball_pocket import CanonicalBallPocket
    from pooltool.physics.resolve.resolver import Resolver
    from pooltool.physics.resolve.stick_ball.instantaneous_point import InstantaneousPoint
    from pooltool.physics.resolve.transition import CanonicalTransition

    d = req.get("default_models", {})
    ratio = float(d.get("omega_ratio", 1.8))
    resolver = Resolver(
        ball_ball=FrictionalInelastic(friction=AlciatoreBallBallFriction(
            a=float(d.get("a", 0.009951)), b=float(d.get("b", 0.108)),
            c=float(d.get("c", 1.088)))),
        ball_linear_cushion=StrongeCompliantLinear(omega_ratio=ratio),
        ball_circular_cushion=StrongeCompliantCircular(omega_ratio=ratio),
        ball_pocket=CanonicalBallPocket(),
        stick_ball=InstantaneousPoint(english_throttle=1.0, squirt_throttle=1.0),
        transition=CanonicalTransition(),
    )  # fmt: skip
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
        R=float(b["radius"]),
        m=float(b["mass"]),
        u_s=float(p["sliding_friction"]),
        u_r=float(p["rolling_friction"]),
        e_b=float(p["restitution_ball"]),
        e_c=float(p["restitution_cushion"]),
        g=float(p["gravity"]),
    )
    if "nose_friction" in p:  # the cushion friction of pooltool's default cushion model
        params["f_c"] = float(p["nose_friction"])
    if p.get("spinning_friction") is not None:  # pooltool's u_sp = u_sp_proportionality * R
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


def outcome(system: Any, pockets: dict[str, int], W: float) -> dict[str, Any]:
    """First ball the cue ball touched (-1: none), the ``[ball, pocket]`` drops in order, the
    number of collisions (ball-ball, cushion, jaw), and every ball's resting centre in poolbot's
    frame (``None``: pocketed or absent)."""
    import pooltool.constants as const
    from pooltool.events import EventType

    number = {bid: i for i, bid in enumerate(BALL_IDS)}
    first, dropped, collisions, cushion_after = -1, [], 0, False
    cushions = (EventType.BALL_LINEAR_CUSHION, EventType.BALL_CIRCULAR_CUSHION)
    for event in system.events:
        if event.event_type == EventType.BALL_BALL or event.event_type in cushions:
            collisions += 1
        if event.event_type in cushions and first >= 0:
            cushion_after = True
        if event.event_type == EventType.BALL_BALL and first < 0 and "cue" in event.ids:
            other = event.ids[1] if event.ids[0] == "cue" else event.ids[0]
            first = number[other]
        elif event.event_type == EventType.BALL_POCKET:
            dropped.append([number[event.ids[0]], pockets[event.ids[1]]])
    final: list[Any] = [None] * N_BALLS
    for bid, ball in system.balls.items():
        if ball.state.s != const.pocketed:
            X, Y = float(ball.state.rvw[0][0]), float(ball.state.rvw[0][1])
            final[number[bid]] = [Y, W - X]
    return {"first": first, "dropped": dropped, "collisions": collisions, "final": final,
            "cushion_after": cushion_after, "events": len(system.events)}  # fmt: skip


def simulate_shot(req, table, engine, pockets, angle, speed) -> dict[str, Any]:
    import pooltool as pt

    system = make_system(req, table, angle, speed)
    pt.simulate(system, engine=engine, inplace=True, max_events=MAX_EVENTS)
    return outcome(system, pockets, float(req["table"]["width"]))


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
            isinstance(xy, list)
            and len(xy) == 2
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


def serve() -> None:
    """``--serve``: one long-lived process for many shots, JSON lines both ways.

    The first line is a request without ``balls``, ``angles`` and ``speeds`` (the table, ball,
    physics and model options above); each further line ``{"balls": [...], "angle": a,
    "speed": v}`` is one shot, answered by one line ``{"first_contact", "pocketed", "final"
    (every ball's resting centre or null), "cushion_after", "collisions", "events"}`` or
    ``{"error": message}``. End of input ends the process."""
    line = sys.stdin.readline()
    try:
        config = json.loads(line)
    except json.JSONDecodeError as exc:
        fail(f"the first line is not a JSON request: {exc}")
    try:
        table = build_table(config)
        engine = build_engine(config)
    except (KeyError, TypeError, ValueError) as exc:
        fail(f"pooltool refused the table or parameters: {exc!r}")
    W = float(config["table"]["width"])
    pockets = pocket_numbers(table, np.array(config["geometry"]["pockets"], float), W)
    for line in sys.stdin:
        try:
            shot = json.loads(line)
            req = dict(config, balls=shot["balls"], angles=[shot["angle"]],
                       speeds=[shot["speed"]])  # fmt: skip
            check_request(req)
            out = simulate_shot(req, table, engine, pockets, float(shot["angle"]),
                                float(shot["speed"]))  # fmt: skip
            reply = {"first_contact": out["first"], "pocketed": out["dropped"],
                     "final": out["final"], "cushion_after": out["cushion_after"],
                     "collisions": out["collisions"], "events": out["events"]}  # fmt: skip
        except SystemExit:
            reply = {"error": "bad shot request"}
        except Exception as exc:  # noqa: BLE001 - a shot pooltool fails on is reported
            reply = {"error": repr(exc)[:300]}
        sys.stdout.write(json.dumps(reply) + "\n")
        sys.stdout.flush()


def main() -> None:
    if "--serve" in sys.argv[1:]:
        serve()
        return
    try:
        req = json.load(sys.stdin)
    except json.JSONDecodeError as exc:
        fail(f"the request is not JSON: {exc}")
    check_request(req)
    try:
        import pooltool as pt

        table = build_table(req)
        engine = build_engine(req)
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
    collisions, cue_final = [], []
    for k, (angle, speed) in enumerate(zip(angles, speeds, strict=True)):
        start, cpu_start = time.perf_counter(), time.process_time()
        try:
            out = simulate_shot(req, table, engine, pockets, angle, speed)
        except Exception as exc:  # noqa: BLE001 - a shot pooltool fails on is recorded
            out = {"first": ERROR_CONTACT, "dropped": [], "collisions": -1, "final": [None]}
            errors.append(f"shot {k}: {exc!r}"[:300])
        per_shot.append(time.perf_counter() - start)
        cpu.append(time.process_time() - cpu_start)
        first_contact.append(out["first"])
        pocketed.append(out["dropped"])
        collisions.append(out["collisions"])
        cue_final.append(out["final"][0])

    json.dump(
        {
            "first_contact": first_contact,
            "pocketed": pocketed,
            "collisions": collisions,
            "cue_final": cue_final,
            "seconds": sum(per_shot),
            "per_shot_seconds": per_shot,
            "cpu_seconds": sum(cpu),
            "errors": len(errors),
            "error_messages": errors[:20],
            "version": pt.__version__,
            "models": DEFAULT_MODELS
            if req.get("models") == "default"
            else {
                "ball_ball": "FrictionalInelastic, ball-ball friction 0 (Alciatore a=b=c=0), e_b",
                "ball_linear_cushion": "UnrealisticLinear(restitution=True): v_n *= -e_c",
                "ball_circular_cushion": "UnrealisticCircular(restitution=True): v_n *= -e_c",
                "ball_pocket": "CanonicalBallPocket (centre enters the pocket circle)",
                "transition": "CanonicalTransition",
                "table": "PocketTableSpecs: l=L, w=W, pocket widths = mouths, angles = facing "
                f"angles, jaw radii (at least {JAW_RADIUS} m), pocket circle r = mouth behind "
                "the drop line",
                "frame": "X = W - y, Y = x, phi_pt = phi + pi/2",
                "max_events": MAX_EVENTS,
            },
        },
        sys.stdout,
    )
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
