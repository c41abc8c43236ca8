"""The one frozen parameters object of poolbot: every constant of the table, balls, physics,
powers, robot and planner, with its unit and source.

Loaded from a TOML file (``poolbot.toml``; every key optional) and overridable by environment
variables ``POOLBOT_<SECTION>_<KEY>`` (for example ``POOLBOT_PHYSICS_SLIDING_FRICTION=0.18``).
Values marked *to be measured* are sourced estimates a user should measure on their own table.

Each section is a frozen dataclass; ``Params`` holds one of each. Change with
``dataclasses.replace`` or :meth:`Params.with_values`.
"""

from __future__ import annotations

import dataclasses
import math
import os
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from physics.errors import BadInput


@dataclass(frozen=True)
class Table:
    """Playing surface between the cushion noses (seed §7.1)."""

    length: float = 1.848  # L, m, along x
    width: float = 0.921  # W, m, along y
    # Pocket mouths, m, between the jaw points: where each cushion nose line meets the line of
    # the pocket's facing (before the rounding of the nose); 0 = no pocket of that kind.
    corner_mouth: float = 0.1  # w_c, m (seed §7.1; pooltool's 7 ft table: 0.118)
    side_mouth: float = 0.114  # w_s, m (seed §7.1; pooltool's 7 ft table: 0.137)
    # Facings: each runs from its jaw point into the pocket, turned this far from the pocket's
    # axis towards it (the throat narrows). 0 = walls parallel to the axis. Degrees; pooltool's
    # "7 Ft Showood" pocket table (objects/table/collection.py); to be measured (protractor).
    corner_facing_angle: float = 5.3
    side_facing_angle: float = 7.14
    # Radius of the rounded nose where a rail turns into its facing, m (pooltool's 7 ft table;
    # 0 = a sharp point jaw); to be measured (a radius gauge on the jaw's nose).
    corner_jaw_radius: float = 0.02095
    side_jaw_radius: float = 0.00795
    # Depth of the throat: a ball is gone once its centre is this far behind the mouth line
    # (the line between the jaw points), along the pocket's axis, m. From pooltool's 7 ft table:
    # its corner pocket circle (r 62 mm, 41.7 mm behind the rails' corner) begins 38.7 mm behind
    # the mouth line on the axis and 44 mm at a ball's edge of the throat; its side circle
    # (r 64.5 mm, 68.5 mm behind the rail) 4 mm on the axis and 14-18 mm at the throat's edge.
    # 0 = the seed's pocket (gone on the mouth line). To be measured: how far in a ball still
    # rests on the slate.
    corner_depth: float = 0.04
    side_depth: float = 0.01
    # "7ft", "8ft" or "9ft" (TABLE_PRESETS): sets length, width and ball.radius, except those
    # given beside it; "" = none
    preset: str = ""


INCH = 0.0254
# The playing areas (between the cushion noses) of the WPA's 7, 8 and 9 ft tables
# (39 × 78, 44 × 88, 50 × 100 in), with 2¼-inch balls: name → (length, width, ball radius), m.
TABLE_PRESETS: dict[str, tuple[float, float, float]] = {
    "7ft": (78 * INCH, 39 * INCH, 0.0286),  # 1.981 × 0.991
    "8ft": (88 * INCH, 44 * INCH, 0.0286),  # 2.235 × 1.118 (a "pro 8" is 92 × 46 in)
    "9ft": (100 * INCH, 50 * INCH, 0.0286),  # 2.540 × 1.270, the tournament table
}


def preset_key(name) -> str:
    """The preset's key (``"7 FT"`` → ``"7ft"``); BadInput naming the presets if unknown."""
    key = str(name).strip().lower().replace(" ", "")
    if key not in TABLE_PRESETS:
        raise BadInput(f"unknown table size preset {name!r}",
                       hint=f"use one of {', '.join(TABLE_PRESETS)}, or set table.length and "
                       "table.width (m) to your table's playing area")
    return key


@dataclass(frozen=True)
class Ball:
    radius: float = 0.0286  # R, m (seed §7.1; WPA 57.15 mm diameter)
    mass: float = 0.163  # m, kg


@dataclass(frozen=True)
class Physics:
    restitution_ball: float = 0.96  # C_Rb, seed §7.1
    restitution_cushion: float = 0.866  # C_Rw, seed §7.1
    # Coulomb friction of ball on cushion; 0 = seed eq. (3), parallel component unchanged.
    cushion_friction: float = 0.0
    sliding_friction: float = 0.2  # mu_s, ball-cloth sliding; to be measured (pooltool 0.2)
    rolling_friction: float = 0.01  # mu_r, rolling resistance; to be measured (pooltool 0.01)
    gravity: float = 9.807  # g, m/s^2
    sink_speed: float = 6.0  # v_sink, m/s: a faster ball rattles out; to be measured
    time_step: float = 0.01  # T, s: sampling of recorded paths (the simulator is event-driven)
    # mu_sp, ball-cloth spinning friction (dimensionless): spin about the vertical decays at
    # 5 mu_sp g / (2 R) rad/s^2. pooltool's default (u_sp = u_sp_proportionality * R with
    # u_sp_proportionality = 10 * 2 / 5 / 9 per metre, for its R = 0.028575 m); to be measured.
    spinning_friction: float = 0.0127
    # Collision responses (physics.sim.collisions): "realistic" = ball-ball friction and the
    # cushion nose above the centre (pooltool's default models; the keys below); "seed" = seed
    # eqs. (1)-(3), frictionless (tests, comparison).
    model: str = "realistic"
    # Realistic collisions (physics/sim/realistic.py; the models pooltool 0.6.0 uses by
    # default). Ball-ball friction of a measured ball pair, mu(s) = a + b exp(-c s) at the
    # surfaces' slip speed s (Alciatore, TP A-14 fit; pooltool's defaults).
    ball_friction_a: float = 0.009951  # 1
    ball_friction_b: float = 0.108  # 1
    ball_friction_c: float = 1.088  # s/m
    # Cushion nose above the cloth: the contact normal tilts down into the ball (pooltool
    # 0.64 x 2R = 36.6 mm; WPA: 62.5-64.5 % of the ball diameter); to be measured.
    nose_height: float = 0.0366  # m
    nose_friction: float = 0.2  # mu_c, ball on the cushion nose (pooltool f_c 0.2); to be measured
    # Stronge's compliant cushion: tangential / normal frequency ratio, in (1, 2) (pooltool 1.8).
    cushion_omega_ratio: float = 1.8


@dataclass(frozen=True)
class Powers:
    # Cue-ball launch speed of power 1, 2, 3 (soft, medium, hard), m/s; to be measured.
    speeds: tuple[float, ...] = (1.0, 2.5, 4.5)


@dataclass(frozen=True)
class Machine:
    """The gantry robot: where the striker tip can be placed and what it occupies."""

    # Reachable striker-tip x and y, m (table frame); None: the cushion-nose rectangle, [0, L]
    # and [0, W] (physics.geometry derives it).
    x_range: tuple[float, float] | None = field(default=None, metadata={"like": (0.0, 0.0)})
    y_range: tuple[float, float] | None = field(default=None, metadata={"like": (0.0, 0.0)})
    standoff: float = 0.01  # gap between striker tip and cue-ball surface before the stroke, m
    # The striker's low part (at ball-centre height, below the cushion tops) behind its tip,
    # along the shot line: it must clear every other ball and stay inside the cushion noses.
    # The carriage above it clears balls and rails. Both to be measured on the real machine.
    striker_length: float = 0.06  # m
    striker_width: float = 0.03  # m
    clearance: float = 0.002  # least gap between the striker footprint and a ball, m
    # The two "move" set points, m; None: opposite corners of the nose rectangle, (0, 0), (L, W).
    park_positions: tuple[tuple[float, float], ...] | None = field(
        default=None, metadata={"like": ((0.0, 0.0),)}
    )


@dataclass(frozen=True)
class Noise:
    """Execution noise of the robot (1 sigma), used for robust planning and self-play."""

    angle_deg: float = 0.25  # aim error, degrees
    speed_rel: float = 0.03  # launch speed error, fraction
    position: float = 0.001  # cue-ball contact point / table-state error, m
    # Model error: each table state of the robustness stage is simulated with both frictions and
    # both restitutions scaled by 1 + model_rel·N(0, 1) (a real table never matches the model).
    # Measured (python -m physics.model_error, 2026-12-15): the realistic model against
    # pooltool's default models, cue ball at rest after <= 3 collisions, 125 shots: 0.00 cm
    # median, 0.01 cm 90th percentile apart, below the spread of a 0.25 % off-model table
    # (1.00 cm): the implied model error is 0. Raise it for a real table off its measured constants;
    # a file from ``poolbot calibrate`` sets it (physics.calibrate.result: at least 3 %).
    model_rel: float = 0.0


@dataclass(frozen=True)
class Planner:
    game: str = "eight_ball"  # the rules played (physics.rules registry): the one place to choose
    angle_step_deg: float = 0.25  # candidate sweep increment, degrees (1440 angles)
    robust_top: int = 24  # candidates re-simulated under noise
    robust_samples: int = 32  # noise samples per re-simulated candidate
    # Outcome weights (rules of 8-ball), score units.
    weight_pot: float = 1.0
    weight_foul: float = -1.0
    weight_scratch: float = -1.5
    weight_win: float = 10.0
    weight_loss: float = -10.0
    # Value of the next shot's success probability. Self-play before safety play (session 2),
    # 6 racks, seed 1: 2.0 potted 75.4 % of shots, 0.5 potted 71.4 % (±10 points between seeds).
    weight_position: float = 2.0
    # Practice: the robot plays alone and the table comes back after a miss (self-play, the
    # virtual robot): a shot that pots nothing is a position shot valued by the robot's own next
    # chance, not a safety valued by the opponent's.
    practice: bool = False
    weight_opponent_pot: float = -0.2  # an opponent's ball pocketed (no foul, but helps them)
    # A shot that ends the visit hands the table over: minus this × the opponent's best next-pot
    # chance from where the balls stop (1 after a foul: ball in hand). Symmetric with
    # weight_position (what is good for the robot's next shot is as good for the opponent's).
    weight_opponent_table: float = 2.0
    # Pots predicted to succeed less often than this are not attempted while a safety can be
    # played instead (the robot's own odds under noise decide). Self-play (practice), 24 racks:
    # seed 1 88.6 % of attempts potted, 37 % position shots, 1.27 balls/visit; seed 5 86.4 %;
    # seed 3 87.8 %. In game mode, before the confirmation stage, 0 → 77.7 %, 6.5 % safeties,
    # 2.15 balls/visit; 0.6 → 83.4 %, 27 %, 1.55 (seed 3). Lower it against a weak opponent.
    min_pot_chance: float = 0.75
    # ... and only for a safety that leaves the opponent at most this next-pot chance (the
    # mean over its noisy samples, 1 after a foul); 1: any safety. In practice a position shot
    # leaves the opponent nothing (only its fouls count), so this applies to game mode.
    # selfplay --world pooltool --game --racks 8 --seed 1 (2026-12-15, under load): 1 (before)
    # 85.9 % potted, 1.58x the baseline's balls per visit (24 racks); 0.3 76.9 % (predicted
    # 77.7), 3.24x; 0.5 87.0 % (83.5), 2.69x, scratches 2.3 %; 0.3 with least_pot_chance 0.6
    # 95.2 % (88.4), 2.17x, scratches 1.3 %, safeties 58 % of shots; but seed 2 (4 racks)
    # 63.6 % (83.1), fouls 17.9 %, 2.06x: not robust yet, so off by default (1 and 0).
    safety_max_leave: float = 1.0
    # Where only safeties that leave more are left, pots below this still give way to them.
    least_pot_chance: float = 0.0
    confirm_top: int = 4  # finalists whose odds are measured again on fresh samples ...
    confirm_samples: int = 64  # ... this many each (0: no confirmation)
    robust_safeties: int = 8  # non-potting candidates (safeties) re-simulated besides robust_top
    alternatives: int = 3  # runner-up shots reported with a plan
    robust_separation_deg: float = 0.5  # least angle between two candidates of one power
    seed: int = 0  # seed of the noise samples of the robustness stage (plans are repeatable)
    # Cheap next-shot estimate (position play): cut angles above this count as impossible, and
    # a pocket's usable half-opening is 0.5 * mouth * cos(approach) - pocket_allowance * R.
    max_cut_deg: float = 80.0
    pocket_allowance: float = 0.5


@dataclass(frozen=True)
class Camera:
    """The synthetic camera and the vision stage."""

    elevation_deg: float = 60.0  # camera elevation above the cloth plane, degrees
    azimuth_deg: float = -90.0  # direction table centre → camera, from +x; -90 = the y<0 side
    image_width: int = 4032
    image_height: int = 3024
    cloth_color: tuple[int, int, int] = (40, 110, 60)  # RGB
    focal_ratio: float = 0.75  # focal length / the photo's longer side (a phone's ~26 mm eq.)
    # The table's rails as the camera sees them: cushions (cloth-covered) run from the nose line
    # outwards `cushion_width` at height `cushion_height`; the wooden rail is `rail_width` wide.
    # The vision stage finds the cloth's outline = the cushion/rail seam. To be measured.
    cushion_width: float = 0.05  # m
    cushion_height: float = 0.036  # m, nose height (WPA: 63.5 % of the ball diameter)
    rail_width: float = 0.12  # m
    max_image_pixels: int = 50_000_000  # larger photos are refused (decompression bombs)


@dataclass(frozen=True)
class Serial:
    """The PC's links: the µC serial port and the camera (seed §8, §9.1, §9.3)."""

    baudrate: int = 115200  # 8N1
    receipt_timeout: float = 0.5  # s, wait for a 200 after a shot frame before resending
    attempts: int = 5  # tries of every hop (shot frame, capture request) before the user is told
    photo_timeout: float = 5.0  # s, wait for a camera photo after a capture request
    upload_limit: int = 25_000_000  # bytes, largest photo an HTTP client may upload


@dataclass(frozen=True)
class Params:
    """Every parameter of poolbot. ``Params()`` holds the defaults."""

    table: Table = field(default_factory=Table)
    ball: Ball = field(default_factory=Ball)
    physics: Physics = field(default_factory=Physics)
    powers: Powers = field(default_factory=Powers)
    machine: Machine = field(default_factory=Machine)
    noise: Noise = field(default_factory=Noise)
    planner: Planner = field(default_factory=Planner)
    camera: Camera = field(default_factory=Camera)
    serial: Serial = field(default_factory=Serial)

    @classmethod
    def load(cls, path: str | os.PathLike | None = None, env: dict | None = None) -> Params:
        """Defaults, then the TOML file at ``path`` (if given), then ``POOLBOT_*`` variables."""
        data: dict[str, dict[str, Any]] = {}
        if path is not None:
            p = Path(path)
            try:
                data = tomllib.loads(p.read_text(encoding="utf-8"))
            except FileNotFoundError:
                raise BadInput(
                    f"parameters file {p} not found", hint="give an existing poolbot.toml"
                ) from None
            except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
                raise BadInput(
                    f"parameters file {p} is not valid TOML: {exc}",
                    hint="see the parameters file in DESIGN.md for the format",
                ) from None
        env = os.environ if env is None else env
        for key, text in env.items():
            if not key.startswith("POOLBOT_"):
                continue
            rest = key[len("POOLBOT_") :].lower()
            for section in (f.name for f in fields(cls)):
                if rest.startswith(section + "_"):
                    data.setdefault(section, {})[rest[len(section) + 1 :]] = _parse_env(text)
                    break
        return cls().with_values(data)

    @classmethod
    def from_args(cls, args) -> Params:
        """The parameters a command was given: ``args.params`` (``--params FILE``) if any, then
        ``POOLBOT_*`` variables. The one loader of the CLI and the benchmarks."""
        return cls.load(getattr(args, "params", None))

    def with_values(self, data: dict[str, dict[str, Any]]) -> Params:
        """A copy with ``{section: {key: value}}`` applied, each value checked against its type.
        A ``table.preset`` sets ``table.length``, ``table.width`` and ``ball.radius`` where they
        are not given beside it."""
        data = _with_preset(data)
        sections = {}
        for f in fields(self):
            current = getattr(self, f.name)
            given = data.get(f.name, {})
            if not isinstance(given, dict):
                raise BadInput(f"[{f.name}] must be a table of keys", hint="see DESIGN.md")
            known = {g.name: g for g in fields(current)}
            changes = {}
            for key, value in given.items():
                if key not in known:
                    raise BadInput(
                        f"unknown parameter {f.name}.{key}",
                        hint=f"known keys of [{f.name}]: {', '.join(sorted(known))}",
                    )
                like = known[key].metadata.get("like")
                default = getattr(current, key)
                changes[key] = (
                    None if value is None and like is not None
                    else _coerce(f"{f.name}.{key}", default if default is not None else like, value)
                )
            sections[f.name] = dataclasses.replace(current, **changes)
        unknown = set(data) - set(sections)
        if unknown:
            raise BadInput(
                f"unknown parameter section(s) {sorted(unknown)}",
                hint=f"known sections: {', '.join(sections)}",
            )
        out = Params(**sections)
        out.validate()
        return out

    def validate(self) -> None:
        t, b, ph = self.table, self.ball, self.physics
        checks = [
            (t.length > 4 * b.radius and t.width > 4 * b.radius, "table smaller than two balls"),
            (b.radius > 0 and b.mass > 0, "ball radius and mass must be positive"),
            (0 <= ph.restitution_ball <= 1, "restitution_ball must be in [0, 1]"),
            (0 <= ph.restitution_cushion <= 1, "restitution_cushion must be in [0, 1]"),
            (ph.sliding_friction > 0 and ph.rolling_friction > 0, "friction must be positive"),
            (ph.cushion_friction >= 0, "cushion_friction must be >= 0"),
            (
                ph.ball_friction_a >= 0 and ph.ball_friction_b >= 0 and ph.ball_friction_c >= 0,
                "ball_friction_a, _b, _c must be >= 0",
            ),
            (ph.nose_friction >= 0, "nose_friction must be >= 0"),
            (b.radius <= ph.nose_height < 2 * b.radius, "nose_height must be in [R, 2R)"),
            (1 < ph.cushion_omega_ratio < 2, "cushion_omega_ratio must be in (1, 2)"),
            (ph.gravity > 0 and ph.time_step > 0, "gravity and time_step must be positive"),
            (ph.spinning_friction >= 0, "spinning_friction must be >= 0"),
            (t.corner_mouth >= 0 and t.side_mouth >= 0, "pocket mouths must be >= 0"),
            (
                0 <= t.corner_facing_angle < 45 and 0 <= t.side_facing_angle < 45,
                "facing angles must be in [0, 45) degrees",
            ),
            (t.corner_jaw_radius >= 0 and t.side_jaw_radius >= 0, "jaw radii must be >= 0"),
            (t.corner_depth >= 0 and t.side_depth >= 0, "pocket depths must be >= 0"),
            (len(self.powers.speeds) == 3, "powers.speeds needs three speeds (power 1, 2, 3)"),
            (all(s > 0 for s in self.powers.speeds), "power speeds must be positive"),
        ]
        for ok, what in checks:
            if not ok:
                raise BadInput(f"invalid parameters: {what}", hint="fix poolbot.toml")
        from physics import rules  # here, not at the top: the rules modules import Params

        rules.get(self.planner.game)  # an unknown game is refused with the known ones

    def power_speed(self, power: int) -> float:
        """Cue-ball launch speed of power 1, 2 or 3, m/s."""
        if power not in (1, 2, 3):
            raise BadInput(f"power must be 1, 2 or 3, not {power}", hint="use --power 1|2|3")
        return float(self.powers.speeds[power - 1])


def _parse_env(text: str) -> Any:
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def _with_preset(data: dict) -> dict:
    table = data.get("table")
    if not isinstance(table, dict) or not table.get("preset"):
        return data
    key = preset_key(table["preset"])
    length, width, radius = TABLE_PRESETS[key]
    ball = data.get("ball") if isinstance(data.get("ball"), dict) else {}
    return {**data, "table": {"length": length, "width": width, **table, "preset": key},
            "ball": {"radius": radius, **ball}}


def _coerce(name: str, default: Any, value: Any) -> Any:
    try:
        if isinstance(default, bool):
            if not isinstance(value, bool):
                raise TypeError
            return value
        if isinstance(default, int):
            if isinstance(value, float) and not value.is_integer():
                raise TypeError
            return int(value)
        if isinstance(default, float):
            v = float(value)
            if not math.isfinite(v):
                raise TypeError
            return v
        if isinstance(default, tuple):
            if not isinstance(value, list | tuple):
                raise TypeError
            if default and isinstance(default[0], tuple):
                return tuple(tuple(float(c) for c in item) for item in value)
            kind = type(default[0]) if default else float
            return tuple(kind(v) for v in value)
        if isinstance(default, str):
            return str(value)
    except (TypeError, ValueError):
        pass
    else:
        return value
    raise BadInput(
        f"parameter {name} = {value!r} has the wrong type (default {default!r})",
        hint="see DESIGN.md for the parameters file",
    )
