"""What an event does to a shot: ``apply_event`` dispatches on its kind to a small function per
kind (a mode change, a cushion / pocket / jaw / facing, a ball–ball contact), each giving the new
velocities, slips and vertical spins of the balls involved; then the modes, the shot's record
(pockets, first contact, cushion after contact) and the re-solved event times.

Collisions go through the chosen model's responses (``physics.sim.collisions``). Around them
sit the rules that keep an impulse model of balls pressed together finite (below): they are the
event scheme's, not a collision model's, and apply to every model.

A pocket takes a ball whose centre crosses its drop line (the back of its throat) at most
``v_sink`` fast; a faster one bounces back off the pocket's back. A ball meeting a facing
rebounds as off a rail, so one driven in too fast or at a bad angle rattles out.
"""

from __future__ import annotations

import jax.numpy as jnp

from physics.sim.collisions import MODELS
from physics.sim.events import rail_in_mouth, refresh_begin, refresh_end, solve_contacts
from physics.sim.motion import mode_of, norm, settle, slip_after, spin, unit
from physics.sim.state import (
    GONE,
    KIND_PAIR,
    KIND_TRANSITION,
    KIND_WALL,
    N_BALLS,
    N_DROPS,
    N_FACINGS,
    N_JAWS,
    N_LINES,
    PAIR_I,
    PAIR_J,
    SLIDING,
    Consts,
    State,
)

# Collisions of a ball again within this time of its last one are elastic (the "TC model" of
# granular event-driven simulation): it stops inelastic collapse, an endless geometric series of
# ever closer contacts of balls pressed together by friction, and never adds energy.
T_COLLAPSE = 1e-3  # s
# Two rolling balls pressed together (one pushing the other) meet again and again, ever closer
# in time, in an impulse model. Below V_PRESS of approach speed, the slower ball, if it creeps
# slower than V_CREEP (it would stop within 2 mm anyway), stops, and the other bounces off it.
V_PRESS = 5e-3  # m/s
V_CREEP = 2e-2  # m/s
V_WEDGE = 5e-2  # m/s: see _pressed (a ball this slow stops within 13 mm anyway)


def _transition(s: State, a):
    """Ball ``a``'s mode change: its slip ends (rolling) or it stops. New ``(v, u)`` of the
    event's two balls (both ``a``: a single-ball event names its ball twice), (2, 2) each."""
    was_sliding = s.mode[a] == SLIDING
    va = jnp.where(was_sliding, s.v[a], 0.0)
    return jnp.stack([va, va]), jnp.zeros((2, 2))


def _collide_pair(k: Consts, s: State, a, b, recent):
    """Balls ``a`` and ``b`` in contact, through the model's ``ball_ball``: their new
    ``(v, u, w_z)`` ((2, 2), (2, 2), (2,)); restitution 1 for a ``recent`` repeat
    (``T_COLLAPSE``)."""
    model = MODELS[k.model]
    va, vb, ua, ub = s.v[a], s.v[b], s.u[a], s.u[b]
    n = unit(s.r[b] - s.r[a])
    e = jnp.where(recent, 1.0, k.e_ball)
    wa, wb = spin(va, ua, s.w_z[a], k.R), spin(vb, ub, s.w_z[b], k.R)
    va2, wa2, vb2, wb2 = model.ball_ball(k.replace(e_ball=e), va, wa, vb, wb, n)
    ua2 = slip_after(ua, va, wa, va2, wa2, k.R)
    ub2 = slip_after(ub, vb, wb, vb2, wb2, k.R)
    return jnp.stack([va2, vb2]), jnp.stack([ua2, ub2]), jnp.stack([wa2[2], wb2[2]])


def _pressed(k: Consts, s: State, a, b, recent, v_p, u_p):
    """The rules for balls pressed together, applied over the collision ``(v_p, u_p)`` (the
    new velocities and slips of ``a`` and ``b``, (2, 2) each).

    - Resting contact: a creeping ball pressed by another at walking pace stops, and the other
      bounces off it (``V_PRESS``, ``V_CREEP``).
    - Pressed again within ``T_COLLAPSE`` with neither creeping (a sliding ball driven by its
      slip into one it grazes): the impulse model has nothing to part them, so they part at
      ``V_PRESS``, the energy that costs taken from their tangential relative motion (total
      energy unchanged). Without enough tangential motion, and after a hold that recurs (a ball
      sliding along one that stopped), their slips end at once, as sliding would end them.
    - Held again within ``T_COLLAPSE`` while slower than ``V_WEDGE``: a ball wedged between held
      ones (it would bounce to and fro between them, thousands of times in no time) stops too.
    """
    va, vb, ua, ub = s.v[a], s.v[b], s.u[a], s.u[b]
    n = unit(s.r[b] - s.r[a])
    vn = jnp.dot(va - vb, n)
    e = jnp.where(recent, 1.0, k.e_ball)
    speed_a, speed_b = norm(va), norm(vb)
    pressed = vn < V_PRESS
    hold_b = pressed & (speed_b < V_CREEP) & (speed_b <= speed_a)
    hold_a = pressed & (speed_a < V_CREEP) & (speed_a < speed_b)
    rebound = (1.0 + e) * jnp.maximum(vn, 0.0) * n
    zero = jnp.zeros(2)
    v_hb, u_hb = jnp.stack([va + (-rebound), zero]), jnp.stack([ua + (-rebound), zero])
    v_ha, u_ha = jnp.stack([zero, vb + rebound]), jnp.stack([zero, ub + rebound])
    t_hat = jnp.stack([-n[1], n[0]])
    vt = jnp.dot(va - vb, t_hat)
    dke = 0.25 * (V_PRESS * V_PRESS - vn * vn)  # per unit mass, for equal masses
    disc = vt * vt - 4.0 * dke
    jn = 0.5 * (vn + V_PRESS)
    jt = 0.5 * (vt - jnp.sign(vt) * jnp.sqrt(jnp.maximum(disc, 0.0)))
    glide = pressed & recent & ~hold_a & ~hold_b & (disc >= 0)
    dv = jn * n + jt * t_hat
    v_g, u_g = jnp.stack([va + (-dv), vb + dv]), jnp.stack([ua + (-dv), ub + dv])
    v_p = jnp.where(hold_b, v_hb, jnp.where(hold_a, v_ha, v_p))
    u_p = jnp.where(hold_b, u_hb, jnp.where(hold_a, u_ha, u_p))
    v_p = jnp.where(glide, v_g, v_p)
    u_p = jnp.where(glide, u_g, u_p)
    wedged = (hold_a | hold_b) & recent & (jnp.maximum(speed_a, speed_b) < V_WEDGE)
    snap = pressed & recent & ~glide
    v_p = jnp.where(snap, v_p + (-(2.0 / 7.0) * u_p), v_p)
    u_p = jnp.where(snap, 0.0, u_p)
    v_p = jnp.where(wedged, 0.0, v_p)
    u_p = jnp.where(wedged, 0.0, u_p)
    return v_p, u_p


def _pair_contact(k: Consts, s: State, a, b):
    """A ball–ball contact of ``a`` and ``b``: their new ``(v, u, w_z)``."""
    recent = (s.t - s.last_hit[a] < T_COLLAPSE) | (s.t - s.last_hit[b] < T_COLLAPSE)
    v_p, u_p, wz_p = _collide_pair(k, s, a, b, recent)
    v_p, u_p = _pressed(k, s, a, b, recent, v_p, u_p)
    return v_p, u_p, wz_p


class _Wall:
    """What ball ``a``'s wall event is: its code split into line / drop line / jaw / facing,
    and the one contact normal (and reach) the cushion response is called with."""

    def __init__(self, k: Consts, s: State, a):
        code = s.wall_kind[a]
        first_jaw = N_LINES + N_DROPS
        self.is_line = code < N_LINES
        self.is_drop = (code >= N_LINES) & (code < first_jaw)
        self.is_jaw = (code >= first_jaw) & (code < first_jaw + N_JAWS)
        self.is_facing = code >= first_jaw + N_JAWS
        self.line = jnp.clip(code, 0, N_LINES - 1)
        self.drop = jnp.clip(code - N_LINES, 0, N_DROPS - 1)
        self.jaw = jnp.clip(code - first_jaw, 0, N_JAWS - 1)
        facing = jnp.clip(code - first_jaw - N_JAWS, 0, N_FACINGS - 1)
        s_rail = jnp.where(self.line % 2 == 0, s.r[a, 0], s.r[a, 1])
        self.mouth = self.is_line & rail_in_mouth(k, self.line, s_rail)
        self.normal = jnp.where(
            self.is_line, k.line_n[self.line],
            jnp.where(self.is_drop, k.drop_n[self.drop],
                      jnp.where(self.is_jaw, unit(s.r[a] - k.jaws[self.jaw]),
                                k.facing_n[facing])),
        )  # fmt: skip
        # From the touching edge to the centre: R, or R + r for a rounded nose of radius r.
        self.reach = k.R + jnp.where(self.is_jaw, k.jaw_r[self.jaw], 0.0)
        self.sinks = self.is_drop & (norm(s.v[a]) <= k.v_sink)
        self.bounces = (
            (self.is_line & ~self.mouth) | self.is_jaw | self.is_facing
            | (self.is_drop & ~self.sinks)
        )  # fmt: skip


def _wall_contact(k: Consts, s: State, a, wall: _Wall, response=None):
    """Ball ``a`` at a cushion line (a bounce, or nothing in a mouth), a drop line (it sinks, or
    rattles back off the pocket's back), a jaw's nose or a facing (a bounce: one cushion
    response for all, with the event's normal): new ``(v, u, w_z)`` of the event's balls (both
    ``a``). ``response``: the cushion response ``(v, w)`` when it was computed outside (see
    ``cushion_inputs``)."""
    w = spin(s.v[a], s.u[a], s.w_z[a], k.R)
    if response is None:
        response = MODELS[k.model].ball_cushion(k, s.v[a], w, wall.normal, wall.reach)
    vb, wb = response
    ub = slip_after(s.u[a], s.v[a], w, vb, wb, k.R)
    vb = jnp.where(wall.bounces, vb, jnp.where(wall.sinks, 0.0, s.v[a]))
    ub = jnp.where(wall.bounces, ub, jnp.where(wall.sinks, 0.0, s.u[a]))
    wz = jnp.where(wall.bounces, wb[2], jnp.where(wall.sinks, 0.0, s.w_z[a]))
    return jnp.stack([vb, vb]), jnp.stack([ub, ub]), jnp.stack([wz, wz])


def _event_balls(s: State, kind, index):
    """The event's two balls ``(a, b)`` (a single-ball event names its ball twice) and whether
    it is a recheck (a lower bound come due: nothing happens but re-solving)."""
    a = jnp.where(kind == KIND_PAIR, jnp.asarray(PAIR_I)[index], index)
    b = jnp.where(kind == KIND_PAIR, jnp.asarray(PAIR_J)[index], index)
    recheck = jnp.where(kind == KIND_PAIR, s.pair_bound[index],
                        (kind == KIND_WALL) & s.wall_bound[a])  # fmt: skip
    return a, b, recheck


def cushion_inputs(k: Consts, s: State, kind, index):
    """The arguments ``(v, w, n, reach)`` of the cushion response the event ``(kind, index)``
    would call, and whether its result is used (a wall event that bounces). A batch computes
    the response for the lanes that use it only (``physics.sim.queue.step_batch``) and passes
    it to ``apply_event``: the same numbers, on a fifth of the lanes."""
    a, _, recheck = _event_balls(s, kind, index)
    wall = _Wall(k, s, a)
    w = spin(s.v[a], s.u[a], s.w_z[a], k.R)
    used = (kind == KIND_WALL) & ~recheck & wall.bounces
    return (s.v[a], w, wall.normal, wall.reach), used


def apply_event(k: Consts, s: State, kind, index, going=True, cushion=None) -> State:
    """Apply the event ``(kind, index)`` at the current time; re-solve what it changed
    (``apply_begin``, the exact contact solves, ``events.refresh_end``)."""
    s, pair, r = apply_begin(k, s, kind, index, going, cushion)
    return refresh_end(k, s, pair, r, solve_contacts(r.contacts.exact), going)


def apply_begin(k: Consts, s: State, kind, index, going=True, cushion=None):
    """``apply_event`` up to the exact contact solves of its re-solving: the state, the event's
    balls (2,) and the ``events.Refresh`` for ``events.refresh_end``.

    Every kind is computed and the one that happened selected (the shot is traced once for all
    kinds), on the event's two balls only (a single-ball event names its ball twice): each
    state array is written once. A *recheck* (a lower bound come due) changes nothing but the
    re-solved times. ``going`` false: nothing is written, the state stays as it is (a shot
    that is over, in a batch: cheaper than selecting the old state afterwards). ``cushion``:
    the cushion response ``(v, w)`` of ``cushion_inputs``, computed outside (None: here).
    """
    a, b, recheck = _event_balls(s, kind, index)
    pair = jnp.stack([a, b])

    v_t, u_t = _transition(s, a)
    v_p, u_p, wz_p = _pair_contact(k, s, a, b)
    wall = _Wall(k, s, a)
    v_w, u_w, wz_w = _wall_contact(k, s, a, wall, cushion)

    is_t, is_w, is_p = kind == KIND_TRANSITION, kind == KIND_WALL, kind == KIND_PAIR
    is_w, is_p = is_w & ~recheck, is_p & ~recheck
    v0, u0, wz0 = s.v[pair], s.u[pair], s.w_z[pair]
    v = jnp.where(is_t, v_t, jnp.where(is_w, v_w, jnp.where(is_p, v_p, v0)))
    u = jnp.where(is_t, u_t, jnp.where(is_w, u_w, jnp.where(is_p, u_p, u0)))
    w_z = jnp.where(is_w, wz_w, jnp.where(is_p, wz_p, wz0))
    s = _record(s, pair, is_w & going, is_p & going, wall, v, u, w_z, going)
    # A pair event touches two balls; a single-ball event re-solves that ball only (refresh
    # rewrites the mode-change and wall times of the event's balls).
    force_pair = jnp.where(recheck & (kind == KIND_PAIR), index, -1)
    force_jaws = recheck & (kind == KIND_WALL)
    s, r = refresh_begin(k, s, pair, force_pair, force_jaws, going)
    return s, pair, r


def _record(s: State, pair, is_w, is_p, wall: _Wall, v, u, w_z, going=True) -> State:
    """The event's new motion ``(v, u, w_z)`` of its balls ``pair`` (2,) into the state: settled
    slips and modes, and the shot's record (pockets, first contact, cushion after it). Nothing
    is written unless ``going`` (``is_w`` and ``is_p`` are false then too)."""
    a, b = pair[0], pair[1]
    rows = jnp.where(going, pair, N_BALLS)  # out of range: dropped
    # Only the balls of this event change: settling or re-moding any other ball here would leave
    # its cached events stale (a ball switched to rolling whose slide-end timer then stops it).
    v, u = settle(v, u)
    gone = is_w & wall.sinks
    present_a = (s.mode[a] != GONE) & ~gone
    present = jnp.stack([present_a, jnp.where(b == a, present_a, s.mode[b] != GONE)])
    pocket = s.pocket.at[rows[0]].set(jnp.where(gone, wall.drop, s.pocket[a]), mode="drop")
    mode = s.mode.at[rows].set(mode_of(v, u, present), mode="drop")

    last_hit = s.last_hit.at[rows].set(jnp.where(is_p, s.t, s.last_hit[pair]), mode="drop")
    cue_hit = is_p & (a == 0) & (s.first_contact < 0)
    first = jnp.where(cue_hit, b, s.first_contact)
    cushion = s.cushion_after | (is_w & (wall.bounces & ~wall.is_drop) & (s.first_contact >= 0))
    return s._replace(
        v=s.v.at[rows].set(v, mode="drop"), u=s.u.at[rows].set(u, mode="drop"),
        w_z=s.w_z.at[rows].set(w_z, mode="drop"), mode=mode, pocket=pocket, first_contact=first,
        cushion_after=cushion, last_hit=last_hit, events=s.events + jnp.where(going, 1, 0),
    )  # fmt: skip
