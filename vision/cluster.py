"""Dense clusters of touching balls (a rack): placed together, on the lattice they pack in.

Owns what :mod:`vision.balls` hands over once a search is done: the fits that lie in a *dense
cluster* (each closer than ``NEIGHBOUR`` radii to two others or more, on the plane of the ball
centres) are placed again, together, in the one arrangement equal touching balls take: a
triangular lattice of pitch ``2R`` (a triangle rack; any tight clump of three mutually touching
balls is one). Fitted one at a time, the balls of a rack slide onto a neighbour's outline, the
rack's frame or a number disc, or one circle takes the halves of two balls; together they
cannot, and where the lattice is, the balls the search missed are too:

1. *Hypotheses*: from each triangle of neighbouring fits, the lattice it spans (an origin and
   two lattice vectors: affine, not forced to 60° and ``2R``: where a cut table's pose is off in
   tilt, its table frame is sheared and the rack with it, ``AXES_ANGLE``), refined by least
   squares on the fits that lie on it (``ON_SITE``: a site is linear in the origin and the
   vectors); one per set of fits on it, the best supported triangles first.
2. *Joint fit*: a lattice's origin and vectors, and the balls' common size, are fitted to the
   edges of all its balls at once (robust least squares on the sphere model of
   :mod:`vision.balls`: each ray's residual is its ball's centre moving along it and its outline
   growing, and every centre moves with the lattice), the rays hidden by a ball nearer the
   camera left out (:class:`Occlusion`); a weak prior holds the lattice's shape.
3. *Sites*: a site next to an occupied one holds a ball where its visible outline has edges
   (``SITE_SUPPORT`` of its visible rays, ``MIN_VISIBLE`` of them in view) and its visible inside
   is not the cloth (``SITE_PAINT``); sites are added nearest the camera first (a ball in front
   decides what one behind it shows) and the lattice fitted again, round by round; then every
   site is judged again behind all the others.
4. *Choice*: of the hypotheses, the one whose balls explain the edges best
   (:func:`vision.balls._completeness`, each ball judged over its rays in view) is kept. A fit
   of the search that lies on one of its balls (``KEEP``) and explains its edges as well is
   kept as it was (exact where the lattice is a little off); the lattice's balls replace every
   fit that overlaps one of them (``OVERLAP``: the same ball, or a circle across two) where
   together they explain the edges better than those fits. A fit clear of the lattice's balls
   (a ball against the rack off its lattice) stays.

Only dense clusters are touched: photos of scattered balls are left as the search found them.
"""

from __future__ import annotations

import copy
import math

import cv2
import numpy as np

from physics.params import Params
from vision.balls import (
    INLIER_BAND,
    MAX_BALLS,
    MIN_EDGE,
    SCALE_RANGE,
    BallFit,
    _completeness,
    _rays,
    _silhouettes,
)
from vision.camera import Pinhole

NEIGHBOUR = 2.3  # R (times the size factor where above 1): two balls this close touch
DENSE = 2  # a ball with this many neighbours or more is in a dense cluster
MIN_CLUSTER = 3  # dense balls of a cluster, at least
PITCH_RANGE = (0.8, 1.25)  # a lattice vector's length within this factor of 2R (the size
# factor widening it: a wrong scale shrinks the table frame, a wrong tilt does not)
AXES_ANGLE = (40.0, 80.0)  # degrees between the two lattice vectors: 60 on the table, more or
# less through a pose whose tilt is off (the rack of kento_navy_racked: 67°)
ON_SITE = 0.5  # R: a fit this close to a lattice site is on it (fits in a rack slide up to
# half a radius; a circle fitted across two touching balls lies a radius from both sites)
MIN_ON_SITE = 3  # fits on a seed lattice, at least (its triangle's)
SIDE_RATIO = 1.3  # a seed triangle's longest side at most this times its shortest
REFINE_ROUNDS = 2  # a seed lattice refitted to the points on it, then those taken again
HYPOTHESES = 6  # seed lattices fitted to the image at most (the best supported triangles)
JOINT_ITERATIONS = 8  # Gauss-Newton steps of the joint fit
RIDGE = 1e-3  # the joint fit's damping, a share of its normal matrix's mean diagonal (a
# direction its sites do not fix, the second vector of one row of balls, stays where it is)
SHAPE_PRIOR = 10.0  # rays: the weight of the lattice's shape prior (:func:`_joint_fit`)
TUKEY = (0.9, 0.6, 0.35)  # R: Tukey cut-off of the joint fit's residuals per iteration
# (coarse to fine: a lattice grown from a few balls may be half a radius off at the next)
SETTLED = 0.05  # px: the joint fit stops where no ball moves more
HIDDEN_MARGIN = 0.08  # a ray's outline point less than this share of a nearer ball's radius
# outside that ball's outline is hidden by it (the nearer ball's own edge lies there)
MIN_VISIBLE = 0.3  # share of a site's rays in view, at least, to judge it
SITE_SUPPORT = 0.42  # share of a site's visible rays with an edge on its outline: a ball (the
# rack of kento_navy_racked: 0.51-0.86 on its 15 balls, at most 0.30 on the sites around it)
CLOTH_COLOUR = 20.0  # LAB distance from the cloth of a ball's inside pixel, at least
SITE_PAINT = 0.35  # share of a site's visible inside unlike the cloth, at least (a black
# ball on navy cloth: 0.54 of it; a site on bare cloth beside a rack: 0.06 at most)
KEEP = 0.25  # R: a fit this near a lattice's ball may be kept in its place (:func:`_merge`)
OVERLAP = 0.8  # of the pitch: a fit this close to an occupied site overlaps its ball (it is
# that ball, or a circle fitted across two)
GROW_ROUNDS = 8  # rounds of growth at most (each adds the sites next to the last ones)
RECHECK_ROUNDS = 3  # rounds of judging every site again behind all the others
INSIDE_RADII = np.linspace(0.15, 0.8, 6)  # radii of the inside's sample rings
INSIDE_ANGLES = 24  # samples per ring

_STEPS = np.array([[1, 0], [0, 1], [-1, 1], [-1, 0], [0, -1], [1, -1]])  # a site's neighbours


def refine_clusters(image_bgr, view, params: Params, fits: list[BallFit]) -> list[BallFit]:
    """``fits`` (found on the table of ``view``, a :class:`vision.table.TableView`) with each
    dense cluster's balls placed on its lattice (module docstring): the lattice's balls replace
    every fit that overlaps one of them (``OVERLAP``), where they explain the edges better than
    those fits (:func:`vision.balls._completeness`, each judged over its rays in view behind
    the others); the fits outside dense clusters, and every cluster no lattice explains better,
    as they were."""
    if len(fits) < MIN_CLUSTER:
        return fits
    R = params.ball.radius
    xy = np.array([f.xy for f in fits])
    keep = np.ones(len(fits), bool)
    added: list[BallFit] = []
    for members in dense_clusters(xy, NEIGHBOUR * R * max(1.0, float(np.median(
            [f.scale for f in fits])))):
        group = [fits[i] for i in members]
        size = float(np.median([f.scale for f in group]))
        pitch_range = (2 * R * PITCH_RANGE[0] * min(1.0, size),
                       2 * R * PITCH_RANGE[1] * max(1.0, size))
        seeds = hypotheses(xy[members], np.array([f.support for f in group]), pitch_range,
                           ON_SITE * R * size)
        if not seeds:
            continue
        scene = _Scene(image_bgr, view.camera, params, size, view.cloth_lab)
        placed = _place(scene, seeds, pitch_range)
        if placed is None:
            continue
        balls, pitch = placed
        sites = np.array([f.xy for f in balls])
        gaps = np.linalg.norm(xy[:, None] - sites[None], axis=-1)
        covered = keep & (gaps.min(axis=1) < OVERLAP * pitch)
        scene.size = balls[0].scale  # the lattice's own
        merged = _merge(scene, balls, fits, np.flatnonzero(covered), gaps)
        if _explained(scene, merged) > _explained(scene, [fits[i] for i in
                                                          np.flatnonzero(covered)]):
            keep &= ~covered
            added += merged
    return [f for f, k in zip(fits, keep, strict=True) if k] + added


def _merge(scene: _Scene, balls: list[BallFit], fits: list[BallFit], covered: np.ndarray,
           gaps: np.ndarray) -> list[BallFit]:
    """The lattice's ``balls``, where a fit of ``covered`` (indices into ``fits``; ``gaps``
    their table distances from the balls) lies on one of them (within ``KEEP`` radii) and its
    centre explains the edges as well or better (both judged at the lattice's size, over
    their rays in view behind the lattice's other balls) that fit as it was: the search's fit
    is exact where the lattice is a little off (touching balls a millimetre apart)."""
    R = scene.R
    if not len(covered):
        return balls
    own = [int(covered[np.argmin(gaps[covered, j])]) for j in range(len(balls))]
    near = np.array([gaps[i, j] < KEEP * R * scene.size for j, i in enumerate(own)])
    if not near.any():
        return balls
    sites = np.array([f.xy for f in balls])
    idx = np.flatnonzero(near)
    judged = scene.sites(np.vstack([sites, [fits[own[j]].xy for j in idx]]),
                         np.arange(len(balls)), np.concatenate([np.full(len(balls), -1), idx]))
    support, _, _ = judged.judge(np.arange(len(balls) + len(idx)) < len(balls))
    out = list(balls)
    for n, j in enumerate(idx):
        if support[len(balls) + n] >= support[j]:
            out[j] = fits[own[j]]
    return out


def _explained(scene: _Scene, fits: list[BallFit]) -> float:
    """:func:`vision.balls._completeness` of the ``fits``, each judged at its own size over
    its rays in view behind the others."""
    if not fits:
        return 0.0
    support, _, _ = scene.sites(np.array([f.xy for f in fits]), sizes=np.array(
        [f.scale for f in fits])).judge(np.ones(len(fits), bool))
    return float((support**4).sum())


def dense_clusters(xy: np.ndarray, reach: float) -> list[np.ndarray]:
    """Index arrays of the dense clusters of the points ``xy`` (n, 2): the points with ``DENSE``
    neighbours or more (closer than ``reach``), joined where neighbours, each with the other
    neighbours of its points; those of ``MIN_CLUSTER`` dense points at least."""
    xy = np.asarray(xy, float).reshape(-1, 2)
    n = len(xy)
    if n < MIN_CLUSTER:
        return []
    d = np.linalg.norm(xy[:, None] - xy[None], axis=-1)
    near = (d < reach) & ~np.eye(n, dtype=bool)
    dense = near.sum(axis=1) >= DENSE
    seen = np.zeros(n, bool)
    out = []
    for s in np.flatnonzero(dense):
        if seen[s]:
            continue
        stack, core = [s], []
        seen[s] = True
        while stack:
            i = stack.pop()
            core.append(i)
            for j in np.flatnonzero(near[i] & dense & ~seen):
                seen[j] = True
                stack.append(j)
        if len(core) >= MIN_CLUSTER:
            rim = np.flatnonzero(near[core].any(axis=0) & ~dense)
            out.append(np.concatenate([np.sort(core), rim]))
    return out


def hypotheses(xy: np.ndarray, support: np.ndarray, pitch_range: tuple[float, float],
               on_site: float) -> list:
    """Seed lattices of the points ``xy`` (n, 2): per triangle of three points a pitch apart
    from each other (``pitch_range``, m; sides within ``SIDE_RATIO`` of each other: touching
    balls), the lattice it spans (its first point the origin, the other two its vectors),
    refined by least squares on the points within ``on_site`` of its sites; the best supported
    triangles (``support`` (n,)) first, one per set of points on it (a triangle of points on a
    lattice found already is not tried), ``HYPOTHESES`` at most.
    Each is (origin (2,), axes (2, 2): the lattice vectors as rows, the sites of the points on
    it: lattice coordinates ``(m, k)``, the site ``origin + m·axes[0] + k·axes[1]``)."""
    xy = np.asarray(xy, float).reshape(-1, 2)
    d = np.linalg.norm(xy[:, None] - xy[None], axis=-1)
    near = (d >= pitch_range[0]) & (d <= pitch_range[1])
    triangles = []
    for i in range(len(xy)):
        for j in np.flatnonzero(near[i]):
            for k in np.flatnonzero(near[i] & near[j]):
                if not i < j < k:
                    continue
                sides = (d[i, j], d[i, k], d[j, k])
                if max(sides) <= SIDE_RATIO * min(sides):
                    triangles.append((float(support[[i, j, k]].sum()), (i, j, k)))
    out: dict[frozenset, tuple] = {}
    for _, (i, j, k) in sorted(triangles, reverse=True):
        if any({i, j, k} <= on for on in out):
            continue  # a triangle of a lattice found already
        origin, axes = xy[i].copy(), np.array([xy[j] - xy[i], xy[k] - xy[i]])
        if not plausible(axes, pitch_range):
            continue
        for _ in range(REFINE_ROUNDS):
            on = _on_sites(xy, origin, axes, on_site)
            origin, axes = _least_squares(xy[on], origin, axes)
            if not plausible(axes, pitch_range):  # (and never two vectors on one line)
                break
        else:
            on = _on_sites(xy, origin, axes, on_site)
        if on.sum() >= MIN_ON_SITE and plausible(axes, pitch_range):
            sites = {(int(m), int(k)) for m, k in lattice_index(xy[on], origin, axes)}
            out.setdefault(frozenset(np.flatnonzero(on).tolist()), (origin, axes, sites))
        if len(out) >= HYPOTHESES:
            break
    return list(out.values())


def _least_squares(xy, origin, axes):
    """Origin and vectors of the lattice through the points ``xy`` at their nearest sites (a
    site ``o + m a + k b`` is linear in them); as they were where the points do not fix them
    (all on one row of sites)."""
    mk = lattice_index(xy, origin, axes)
    A = np.column_stack([np.ones(len(mk)), mk])
    if np.linalg.matrix_rank(A) < 3:
        return origin, axes
    sol = np.linalg.lstsq(A, xy, rcond=None)[0]
    return sol[0], sol[1:]


def plausible(axes: np.ndarray, pitch_range) -> bool:
    """Whether the lattice vectors ``axes`` (2, 2) are each a pitch long (``pitch_range``, m)
    and ``AXES_ANGLE`` apart."""
    n = np.linalg.norm(axes, axis=1)
    if not ((pitch_range[0] <= n) & (n <= pitch_range[1])).all():
        return False
    cross = axes[0, 0] * axes[1, 1] - axes[0, 1] * axes[1, 0]
    angle = abs(math.degrees(math.atan2(cross, float(axes[0] @ axes[1]))))
    return AXES_ANGLE[0] <= angle <= AXES_ANGLE[1]


def lattice_index(xy: np.ndarray, origin: np.ndarray, axes: np.ndarray) -> np.ndarray:
    """(n, 2) integer lattice coordinates ``(m, k)`` of the site nearest each point of ``xy``:
    the site ``origin + m·axes[0] + k·axes[1]``."""
    xy = np.asarray(xy, float).reshape(-1, 2)
    mk = np.linalg.solve(axes.T, (xy - origin).T).T
    corners = np.floor(mk)[:, None] + np.array([[0, 0], [1, 0], [0, 1], [1, 1]])[None]
    d = np.linalg.norm(origin + corners @ axes - xy[:, None], axis=-1)
    return corners[np.arange(len(mk)), d.argmin(axis=1)].astype(int)


def site_points(mk, origin: np.ndarray, axes: np.ndarray) -> np.ndarray:
    """(n, 2) table points of the sites ``mk`` (n, 2) lattice coordinates."""
    return origin + np.asarray(mk, float).reshape(-1, 2) @ axes


def _on_sites(xy, origin, axes, on_site) -> np.ndarray:
    """Which points lie within ``on_site`` of a site (of two on one site, the nearer)."""
    mk = lattice_index(xy, origin, axes)
    d = np.linalg.norm(site_points(mk, origin, axes) - xy, axis=1)
    on = d < on_site
    for key in {tuple(k) for k in mk[on]}:
        same = np.flatnonzero(on & (mk == key).all(axis=1))
        if len(same) > 1:
            on[same[d[same] > d[same].min()]] = False
    return on


class Occlusion:
    """Which points of each sphere the others nearer the camera hide: for spheres with projected
    centres ``centre_px`` (B, 2), ray directions ``u`` (B, RAYS, 2), outline radii ``r_pred``
    (B, RAYS) and ``distance`` (B,) from the camera, the points ``points`` (B, P, 2) of each
    (its outline's, its inside's), behind the spheres ``front`` (indices: those that may be
    present; all by default) other than the one ``same`` (B,) names for each (another fit of
    the same ball; -1 for none). Every outline is taken in polar form about its centre, a
    second-order Fourier series of its radii (a sphere's outline is an ellipse, nearly a
    circle); a point lies behind sphere ``j`` where it is nearer ``j``'s centre than that
    outline grown by ``margin`` of it. Kept per pair of overlapping spheres, so that any choice
    of the spheres present is judged at once (:meth:`hidden`)."""

    def __init__(self, points: np.ndarray, centre_px: np.ndarray, u: np.ndarray,
                 r_pred: np.ndarray, distance: np.ndarray, margin: float,
                 front: np.ndarray | None = None, same: np.ndarray | None = None):
        n = len(points)
        front = np.arange(n) if front is None else np.asarray(front, int)
        coef = _polar_fit(np.arctan2(u[front, :, 1], u[front, :, 0]), r_pred[front])
        reach = r_pred.max(axis=1) * (1 + margin)
        gap = np.linalg.norm(centre_px[:, None] - centre_px[None, front], axis=-1)
        near = (gap < reach[:, None] + reach[None, front]) & (
            distance[None, front] < distance[:, None])
        if same is not None:  # a sphere in the place of another is not behind it
            near &= np.asarray(same)[:, None] != front[None]
        self.i, k = np.nonzero(near)  # sphere i's points, sphere front[k] in front of it
        self.j = front[k]
        rel = points[self.i] - centre_px[self.j, None]
        edge = np.einsum("pqk,pk->pq", _polar_basis(np.arctan2(rel[..., 1], rel[..., 0])),
                         coef[k])
        self.pair_hidden = np.sqrt((rel * rel).sum(-1)) < edge * (1 + margin)
        self.shape = (n, points.shape[1])

    def hidden(self, present: np.ndarray | None = None) -> np.ndarray:
        """(B, P) the points hidden by a ``present`` sphere (B,) nearer the camera (all by
        default)."""
        out = np.zeros(self.shape, bool)
        keep = np.ones(len(self.j), bool) if present is None else np.asarray(present)[self.j]
        if keep.any():
            np.logical_or.at(out, self.i[keep], self.pair_hidden[keep])
        return out


def _polar_basis(phi: np.ndarray) -> np.ndarray:
    """(..., 5) the second-order Fourier basis at the angles ``phi``."""
    return np.stack([np.ones_like(phi), np.cos(phi), np.sin(phi), np.cos(2 * phi),
                     np.sin(2 * phi)], -1)


def _polar_fit(phi: np.ndarray, r: np.ndarray) -> np.ndarray:
    """(B, 5) per outline (angles ``phi``, radii ``r`` (B, RAYS)) its Fourier coefficients."""
    X = _polar_basis(phi)
    return np.linalg.solve(np.einsum("brk,brl->bkl", X, X),
                           np.einsum("brk,br->bk", X, r)[..., None])[..., 0]


def visible_rays(centre_px: np.ndarray, u: np.ndarray, r_pred: np.ndarray,
                 distance: np.ndarray) -> np.ndarray:
    """(B, RAYS) whether each ray's outline point of the spheres (projected centres
    ``centre_px`` (B, 2), rays ``u`` (B, RAYS, 2), outline radii ``r_pred`` (B, RAYS)) is in
    view: not hidden (``HIDDEN_MARGIN``) by another sphere nearer the camera (``distance``
    (B,) from it)."""
    points = centre_px[:, None] + u * r_pred[..., None]
    return ~Occlusion(points, centre_px, u, r_pred, distance, HIDDEN_MARGIN).hidden()


class _Scene:
    """The photo, camera, size factor and cloth colour a cluster's spheres are measured with."""

    def __init__(self, image_bgr, cam: Pinhole, params: Params, size: float,
                 cloth_lab: np.ndarray):
        self.image, self.cam, self.params, self.size = image_bgr, cam, params, size
        self.R = params.ball.radius
        self.cloth = np.asarray(cloth_lab, np.float32)

    def measure(self, xy: np.ndarray, sizes: np.ndarray | None = None):
        """The spheres at ``xy`` (B, 2) against the photo, of the scene's size (or ``sizes``
        (B,)): projected centres, rays, predicted and measured edge radii, edge found
        (:func:`vision.balls._rays`), and each sphere's distance from the camera."""
        centre_px, u, r_pred, measured, ok = _rays(self.image, self.cam, xy, self.R, MIN_EDGE,
                                                   self.size if sizes is None else sizes)
        S = np.column_stack([xy, np.full(len(xy), self.R)])
        return centre_px, u, r_pred, measured, ok, np.linalg.norm(S - self.cam.centre, axis=1)

    def sites(self, xy: np.ndarray, front: np.ndarray | None = None,
              same: np.ndarray | None = None, sizes: np.ndarray | None = None) -> _Sites:
        return _Sites(self, xy, front, same, sizes)


class _Sites:
    """The evidence of spheres at the table points ``xy`` (B, 2): which rays have an edge on
    the outline, which inside samples are unlike the cloth, and which of both each sphere of
    ``front`` (indices; all by default) would hide (:class:`Occlusion`; ``same``: each one's
    other fit); judged for any choice of the spheres present (:meth:`judge`: what is measured
    does not depend on it)."""

    def __init__(self, scene: _Scene, xy: np.ndarray, front: np.ndarray | None = None,
                 same: np.ndarray | None = None, sizes: np.ndarray | None = None):
        self.xy = np.asarray(xy, float).reshape(-1, 2)
        c, u, r_pred, measured, ok, dist = scene.measure(self.xy, sizes)
        self.dist = dist
        base = np.maximum(1.0, INLIER_BAND * r_pred.mean(axis=1))
        self.inlier = ok & (np.abs(measured - r_pred) < base[:, None])
        ang = np.linspace(0, 2 * math.pi, INSIDE_ANGLES, endpoint=False)
        ring = (INSIDE_RADII[:, None, None] * np.stack([np.cos(ang), np.sin(ang)], -1)
                ).reshape(-1, 2)
        inside = c[:, None] + r_pred.mean(axis=1)[:, None, None] * ring[None]
        maps = inside.astype(np.float32)
        prof = cv2.remap(scene.image, maps[..., 0], maps[..., 1], cv2.INTER_LINEAR,
                         borderMode=cv2.BORDER_REPLICATE)
        lab = cv2.cvtColor(prof, cv2.COLOR_BGR2LAB).astype(np.float32)
        self.unlike = np.linalg.norm(lab - scene.cloth, axis=-1) > CLOTH_COLOUR
        outline = c[:, None] + u * r_pred[..., None]
        self.ray_hidden = Occlusion(outline, c, u, r_pred, dist, HIDDEN_MARGIN, front, same)
        self.inside_hidden = Occlusion(inside, c, u, r_pred, dist, 0.0, front, same)

    def judge(self, present: np.ndarray):
        """Per sphere: its support (share of its visible rays with an edge on the outline),
        the share of its rays in view and the share of its visible inside unlike the cloth,
        behind the ``present`` spheres (B,) nearer the camera."""
        present = np.asarray(present, bool)
        vis = ~self.ray_hidden.hidden(present)
        shown = ~self.inside_hidden.hidden(present)
        support = (self.inlier & vis).sum(axis=1) / np.maximum(vis.sum(axis=1), 1)
        paint = (self.unlike & shown).sum(axis=1) / np.maximum(shown.sum(axis=1), 1)
        return support, vis.mean(axis=1), paint

    def balls(self, present: np.ndarray) -> np.ndarray:
        """(B,) whether each sphere shows a ball behind the ``present`` ones."""
        support, seen, paint = self.judge(present)
        return (support >= SITE_SUPPORT) & (seen >= MIN_VISIBLE) & (paint >= SITE_PAINT)


def _place(scene: _Scene, seeds: list, pitch_range):
    """The balls of one dense cluster on the lattice that explains the edges best
    (:func:`vision.balls._completeness`) of those grown from the ``seeds`` (:func:`hypotheses`):
    (balls, the lattice's pitch), or None where none is a rack's."""
    best = None
    for origin, axes, given in seeds:
        placed = _lattice_balls(copy.copy(scene), origin, axes, given, pitch_range)
        if placed is not None and (best is None or
                                   _completeness(placed[0]) > _completeness(best[0])):
            best = placed
    return best


def _lattice_balls(scene: _Scene, origin, axes, given: set, pitch_range):
    """The balls of the lattice ``origin, axes`` seeded by the sites ``given`` (those of the fits
    on it): fitted jointly to them, grown (:func:`_grow`) and fitted again round by round; then
    every site judged behind all the others (the seeds too), and those that show no ball
    dropped: (the balls, the lattice's pitch). None where fewer than ``MIN_CLUSTER`` remain or
    the lattice is not a rack's."""
    occupied = set(given)
    origin, axes = _joint_fit(scene, origin, axes, occupied)
    for _ in range(GROW_ROUNDS):
        grown = _grow(scene, origin, axes, occupied)
        if grown == occupied:
            break
        occupied = grown
        origin, axes = _joint_fit(scene, origin, axes, occupied)
    for _ in range(RECHECK_ROUNDS):
        mk = sorted(occupied)
        shows = scene.sites(site_points(mk, origin, axes)).balls(np.ones(len(mk), bool))
        if shows.all():
            break
        occupied = {k for k, ok in zip(mk, shows, strict=True) if ok}
    if len(occupied) < MIN_CLUSTER or not plausible(axes, pitch_range):
        return None
    pitch = float(np.linalg.norm(axes, axis=1).mean())
    return _site_fits(scene, site_points(sorted(occupied), origin, axes)), pitch


def _homography_jacobian(H: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """(B, 2, 2) d pixel / d table point of the homography ``H`` at the points ``xy``."""
    p = np.column_stack([xy, np.ones(len(xy))]) @ H.T
    w = p[:, 2]
    J = np.empty((len(xy), 2, 2))
    for r in (0, 1):
        for c in (0, 1):
            J[:, r, c] = (H[r, c] * w - p[:, r] * H[2, c]) / (w * w)
    return J


def _joint_fit(scene: _Scene, origin, axes, sites: set):
    """The lattice's origin and vectors, and the balls' common size, fitted to the visible
    edges of the balls on ``sites`` (lattice coordinates) at once: each ray's residual
    (measured edge less predicted) is its ball's centre moving along the ray and its outline
    growing, and the site ``o + m a + k b`` moves with ``o, a, b``. The size (``scene.size``,
    updated) stays within ``SCALE_RANGE`` of where it started. A prior of the weight of
    ``SHAPE_PRIOR`` rays holds ``b`` near ``a`` turned by 60° (touching balls on the table): a
    few balls cannot shear the lattice much, a whole rack seen through a pose off in tilt (its
    frame sheared) can."""
    mk = np.array(sorted(sites), float)
    H = scene.cam.plane_homography(scene.R)
    eye = np.broadcast_to(np.eye(2), (len(mk), 2, 2))
    d_site = np.concatenate([eye, mk[:, 0, None, None] * eye, mk[:, 1, None, None] * eye],
                            axis=2)  # (B, 2, 6): d site / d (o, a, b)
    origin, axes = np.array(origin, float), np.array(axes, float)
    turn = math.copysign(math.pi / 3, axes[0, 0] * axes[1, 1] - axes[0, 1] * axes[1, 0])
    Q = np.array([[math.cos(turn), -math.sin(turn)], [math.sin(turn), math.cos(turn)]])
    shape = np.hstack([np.zeros((2, 2)), -Q, np.eye(2), np.zeros((2, 1))])  # d (b - Q a)
    lo, hi = scene.size * SCALE_RANGE[0], scene.size * SCALE_RANGE[1]
    for it in range(JOINT_ITERATIONS):
        xy = site_points(mk, origin, axes)
        centre_px, u, r_pred, measured, ok, dist = scene.measure(xy)
        vis = visible_rays(centre_px, u, r_pred, dist)
        resid = measured - r_pred
        c = TUKEY[min(it, len(TUKEY) - 1)] * r_pred.mean(axis=1)[:, None]
        w = np.where(ok & vis & (np.abs(resid) < c), (1 - (resid / c) ** 2) ** 2, 0.0)
        if w.sum() < 6:
            break
        J = _homography_jacobian(H, xy)
        G = np.einsum("bij,bjk->bik", J, d_site)
        rows = np.concatenate([np.einsum("bri,bik->brk", u, G),
                               (r_pred / scene.size)[..., None]], axis=2)
        A = np.einsum("brk,br,brl->kl", rows, w, rows)
        rhs = np.einsum("brk,br,br->k", rows, w, resid)
        # the prior: b - Q a, in px (the table's scale here), as SHAPE_PRIOR rays
        lam = SHAPE_PRIOR * float(np.mean(np.linalg.svd(J, compute_uv=False))) ** 2
        A += lam * shape.T @ shape
        rhs -= lam * shape.T @ (axes[1] - Q @ axes[0])
        A += RIDGE * np.trace(A) / len(A) * np.eye(len(A))
        step = np.linalg.solve(A, rhs)
        origin, axes = origin + step[:2], axes + step[2:6].reshape(2, 2)
        size = float(np.clip(scene.size + step[6], lo, hi))
        grew = abs(size - scene.size) * float(r_pred.mean()) / scene.size
        scene.size = size
        if max(np.abs(np.einsum("bik,k->bi", G, step[:6])).max(), grew) < SETTLED:
            break
    return origin, axes


def _on_table(scene: _Scene, xy: np.ndarray) -> np.ndarray:
    R, t = scene.R, scene.params.table
    return ((xy[:, 0] >= R) & (xy[:, 0] <= t.length - R) & (xy[:, 1] >= R)
            & (xy[:, 1] <= t.width - R))


def _grow(scene: _Scene, origin, axes, occupied: set) -> set:
    """``occupied`` (lattice coordinates) and the sites next to them that show a ball behind
    the others (:meth:`_Sites.balls`), added nearest the camera first (a ball hides part of
    those behind it)."""
    occupied = set(occupied)
    cands = sorted({(m + a, k + b) for (m, k) in occupied for a, b in _STEPS} - occupied)
    if cands:
        cands = [c for c, ok in zip(cands, _on_table(scene, site_points(cands, origin, axes)),
                                    strict=True) if ok]
    if not cands:
        return occupied
    mk = sorted(occupied) + cands
    sites = scene.sites(site_points(mk, origin, axes))
    present = np.array([k in occupied for k in mk])
    for i in np.argsort(sites.dist):
        if len(occupied) >= MAX_BALLS:
            break
        if not present[i] and sites.balls(present)[i]:
            present[i] = True
            occupied.add(mk[i])
    return occupied


def _site_fits(scene: _Scene, xy: np.ndarray) -> list[BallFit]:
    """A :class:`BallFit` per sphere at ``xy`` (n, 2), its support that over its rays in view
    (the others of ``xy`` in front)."""
    R, s, cam = scene.R, scene.size, scene.cam
    S = np.column_stack([xy, np.full(len(xy), R)])
    sil, centre_px = _silhouettes(cam, S, R)
    outlines = centre_px[:, None] + s * (sil - centre_px[:, None])
    radii = np.sqrt(((outlines - centre_px[:, None]) ** 2).sum(-1)).mean(axis=1)
    support, _, _ = scene.sites(xy).judge(np.ones(len(xy), bool))
    depths = cam.depth(S)
    return [BallFit(xy[i].copy(), centre_px[i], float(radii[i]), outlines[i],
                    float(support[i]), float(depths[i]), s) for i in range(len(xy))]
