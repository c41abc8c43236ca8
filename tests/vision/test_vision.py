"""The vision stage on small rendered photos: table finding, sphere fitting (with parallax),
identification, the pipeline's errors, image decoding, and the CLI."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from app.cli import main as cli
from physics import table_state
from physics.errors import BadInput
from physics.layouts import crowded_layout
from physics.params import Params
from vision.camera import pose_from_homography
from vision.pipeline import decode_image, detect, draw
from vision.synthetic import render, render_scene
from vision.table import find_table, outline_points

WIDTH, HEIGHT = 1600, 1200
CORNER_TOLERANCE_PX = 0.6  # table-outline corner against the true projection
CENTRE_TOLERANCE_M = 0.003  # detected ball centre against the truth
PARALLAX_AT_45 = 0.0286  # m: what a flat (no-parallax) mapping would be off by, R cot 45°

PARAMS = Params()


def spread_layout() -> np.ndarray:
    """Eight balls well apart, one of each kind, including the 6 (green on green)."""
    b = np.full((16, 2), np.nan)
    spots = [(0.4, 0.3), (0.9, 0.25), (1.4, 0.3), (0.5, 0.65), (1.0, 0.6), (1.5, 0.65),
             (0.7, 0.46), (1.2, 0.45)]
    for n, xy in zip([0, 1, 6, 8, 9, 11, 3, 14], spots, strict=True):
        b[n] = xy
    return b


@pytest.fixture(scope="module")
def oblique():
    truth = spread_layout()
    image, cam = render_scene(truth, PARAMS, 45, -80, "green", 7, WIDTH, HEIGHT)
    return truth, image, cam


def test_table_corners_match_projection(oblique):
    _, image, cam = oblique
    view = find_table(image, PARAMS)
    h = PARAMS.camera.cushion_height
    truth = cam.project(np.column_stack([outline_points(PARAMS), np.full(4, h)]))
    err = np.linalg.norm(view.corners - truth, axis=1)
    assert err.max() < CORNER_TOLERANCE_PX, err


def test_pose_from_exact_homography_recovers_camera(oblique):
    _, _, cam = oblique
    H = cam.plane_homography(0.0)
    est = pose_from_homography(H, cam.width, cam.height, f_prior=0.9 * cam.f)
    assert abs(est.f - cam.f) / cam.f < 1e-3
    assert np.allclose(est.centre, cam.centre, atol=1e-3)


def test_detect_finds_and_identifies_every_ball(oblique):
    truth, image, _ = oblique
    found = detect(image, PARAMS)
    present = ~np.isnan(truth[:, 0])
    assert (~np.isnan(found.balls[:, 0]) == present).all(), found.balls
    err = np.linalg.norm(found.balls[present] - truth[present], axis=1)
    assert err.max() < CENTRE_TOLERANCE_M, err
    assert (found.confidence[present] > 0).all() and (found.confidence[~present] == 0).all()


def test_parallax_is_corrected(oblique):
    """Mapping the ball's image centre through the cloth plane would be ~R cot(elev) off."""
    truth, image, cam = oblique
    found = detect(image, PARAMS)
    H0 = cam.plane_homography(0.0)
    px = found.fits[0].pixel
    flat = np.linalg.inv(H0) @ np.array([px[0], px[1], 1.0])
    flat = flat[:2] / flat[2]
    assert np.linalg.norm(flat - found.fits[0].xy) > 0.5 * PARALLAX_AT_45
    n = found.numbers[0]
    assert np.linalg.norm(found.fits[0].xy - truth[n]) < CENTRE_TOLERANCE_M


def test_top_down_blue_cloth():
    rng = np.random.default_rng(4)
    truth = crowded_layout(PARAMS, rng, 9)
    image = render(truth, PARAMS, 90, -90, "blue", 3, WIDTH, HEIGHT)
    found = detect(image, PARAMS)
    present = ~np.isnan(truth[:, 0])
    assert (~np.isnan(found.balls[:, 0]) == present).all()
    err = np.linalg.norm(found.balls[present] - truth[present], axis=1)
    assert err.max() < CENTRE_TOLERANCE_M, err


def test_calibration_corners_override_search(oblique):
    truth, image, cam = oblique
    h = PARAMS.camera.cushion_height
    corners = cam.project(np.column_stack([outline_points(PARAMS), np.full(4, h)]))
    found = detect(image, PARAMS, calibration={"corners": corners.tolist()})
    present = ~np.isnan(truth[:, 0])
    assert np.linalg.norm(found.balls[present] - truth[present], axis=1).max() < 0.003


def test_empty_table_is_no_balls():
    image = render(np.full((16, 2), np.nan), PARAMS, 60, -90, "green", 1, WIDTH, HEIGHT)
    with pytest.raises(BadInput) as exc:
        detect(image, PARAMS)
    assert exc.value.code == "no_balls" and "lighting" in exc.value.hint


def test_photo_without_table_is_no_table():
    rng = np.random.default_rng(0)
    image = rng.integers(0, 60, (HEIGHT, WIDTH, 3), dtype=np.uint8)
    with pytest.raises(BadInput) as exc:
        detect(image, PARAMS)
    assert exc.value.code == "no_table"


def test_decode_image_rejects_non_images_and_bombs(oblique):
    _, image, _ = oblique
    with pytest.raises(BadInput) as exc:
        decode_image(b"hello, not a picture")
    assert exc.value.code == "bad_image" and exc.value.hint
    ok, png = cv2.imencode(".png", image)
    assert decode_image(png.tobytes()).shape == image.shape
    with pytest.raises(BadInput):
        decode_image(png.tobytes(), max_pixels=1000)
    ok, jpg = cv2.imencode(".jpg", image)
    with pytest.raises(BadInput):
        decode_image(jpg.tobytes()[:600])  # truncated: header readable, data broken


def test_render_is_deterministic():
    b = spread_layout()
    a1 = render(b, PARAMS, 50, -90, "teal", 5, 320, 240)
    a2 = render(b, PARAMS, 50, -90, "teal", 5, 320, 240)
    assert np.array_equal(a1, a2)


def test_draw_marks_the_balls(oblique):
    _, image, _ = oblique
    found = detect(image, PARAMS)
    out = draw(image, found)
    assert out.shape == image.shape and (out != image).any()


def test_cli_render_then_detect(tmp_path, capsys):
    state = tmp_path / "state.txt"
    table_state.write(state, spread_layout())
    photo = tmp_path / "photo.png"
    assert cli(["render", str(state), "-o", str(photo), "--elevation", "55", "--width",
                str(WIDTH), "--height", str(HEIGHT), "--seed", "2"]) == 0
    out_state = tmp_path / "found.txt"
    capsys.readouterr()
    assert cli(["detect", str(photo), "-o", str(out_state), "--json",
                "--draw", str(tmp_path / "drawn.png")]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert set(doc) == {"balls", "confidence", "warnings"} and len(doc["balls"]) == 16
    back = table_state.read(out_state)  # a valid 16-line state (accuracy: the tests above)
    assert not np.isnan(back[0, 0]) and np.isnan(back[2, 0])
    assert (tmp_path / "drawn.png").exists()


def test_cli_detect_bad_file_exits_2(tmp_path, capsys):
    bad = tmp_path / "notes.jpg"
    bad.write_text("not a photo")
    assert cli(["detect", str(bad)]) == 2
    assert "hint:" in capsys.readouterr().err


def test_second_pass_finds_balls_the_first_seeds_missed(oblique, monkeypatch):
    """With no first-pass seeds at all, the blobs no fit explains still yield every ball."""
    import vision.balls as balls

    truth, image, _ = oblique
    monkeypatch.setattr(balls, "_blob_seeds", lambda *a: [])
    monkeypatch.setattr(balls, "HOUGH_VOTES", 10_000)
    fits = balls.find_balls(image, find_table(image, PARAMS), PARAMS)
    present = truth[~np.isnan(truth[:, 0])]
    assert len(fits) == len(present)
    err = np.linalg.norm(present[:, None] - np.array([f.xy for f in fits])[None], axis=-1)
    assert err.min(axis=1).max() < CENTRE_TOLERANCE_M


@pytest.mark.parametrize("cloth, elevation", [("teal", 50), ("blue", 90)])
def test_image_space_finds_and_categorises_balls(cloth, elevation):
    """The detector for unknown tables (broadcast frames): every ball and nothing else (two
    balls by corner pockets), cue and eight named, solids and stripes told apart (one slip
    allowed at this small size). Its pocket rejection is measured on the real frames by the
    bench."""
    from vision.bench import kind
    from vision.image_space import find_balls_in_image

    truth = spread_layout()
    truth[2], truth[12] = (0.12, 0.1), (1.72, 0.82)  # two balls near corner pockets
    image, cam = render_scene(truth, PARAMS, elevation, -90, cloth, 3, 1024, 576)
    found = find_balls_in_image(image)
    present = np.flatnonzero(~np.isnan(truth[:, 0]))
    assert len(found) == len(present)
    px = cam.project(np.column_stack([truth[present], np.full(len(present), PARAMS.ball.radius)]))
    got = np.array([f[0] for f in found])
    nearest = np.linalg.norm(px[:, None] - got[None], axis=-1).argmin(axis=1)
    assert len(set(nearest)) == len(present)
    assert np.linalg.norm(px - got[nearest], axis=1).max() < 0.5 * np.mean([f[1] for f in found])
    cats = [found[k][2] for k in nearest]
    want = [kind(int(n)) for n in present]
    assert cats[list(present).index(0)] == "cue" and cats[list(present).index(8)] == "eight"
    assert sum(c != w for c, w in zip(cats, want, strict=True)) <= 1, cats


def test_cli_archetypes_from_a_known_layout(tmp_path, capsys):
    """Colours measured from one photo of a known layout, saved, then used to detect."""
    from vision.archetypes import ARCHETYPES, load

    truth = spread_layout()
    state = tmp_path / "known.txt"
    table_state.write(state, truth)
    photo = tmp_path / "rack.png"
    image = render(truth, PARAMS, 60, -90, "blue", 4, WIDTH, HEIGHT, light=0.8)
    cv2.imwrite(str(photo), image)
    colours = tmp_path / "colours.json"
    assert cli(["detect", str(photo), "--known", str(state), "--save-archetypes",
                str(colours)]) == 0
    table = load(colours)
    measured = {n if n <= 8 else n - 8 for n in np.flatnonzero(~np.isnan(truth[:, 0])) if n}
    for base in range(1, 9):
        moved = np.linalg.norm(np.subtract(table[base], ARCHETYPES[base]))
        assert (moved > 0) == (base in measured) and moved < 30, (base, moved)
    capsys.readouterr()
    assert cli(["detect", str(photo), "--archetypes", str(colours), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    balls = np.array([b if b else [np.nan] * 2 for b in doc["balls"]])
    present = ~np.isnan(truth[:, 0])
    assert (~np.isnan(balls[:, 0]) == present).all()
    assert np.linalg.norm(balls[present] - truth[present], axis=1).max() < CENTRE_TOLERANCE_M
    assert cli(["detect", str(photo), "--known", str(state)]) == 2


def test_facing_number_disc_is_a_solid_rim_white_a_stripe():
    """A quarter of a solid is white when its number disc faces the camera, but its rim is not;
    a stripe with as much white shows it at the rim."""
    from vision.identify import kind_cost

    assert kind_cost(6, 0.26, 0.05) < kind_cost(14, 0.26, 0.05)
    assert kind_cost(14, 0.26, 0.45) < kind_cost(6, 0.26, 0.45)
    assert kind_cost(14, 0.6) < kind_cost(6, 0.6)  # no rim measured: the white share alone
    # a solid whose disc and glare whiten 40 % of it, its rim hardly: still a solid
    assert kind_cost(4, 0.42, 0.18) < kind_cost(12, 0.42, 0.18)


def test_stripe_evidence_decides_the_kind_where_measured():
    """The sphere models' stripe evidence (> 0: a stripe's caps fit better than a solid's
    disc) tells a stripe seen from its pole (white middle, coloured rim) from a solid; the rim
    still counts where the two disagree."""
    from vision.identify import kind_cost

    assert kind_cost(14, 0.45, 0.15, 0.15) < kind_cost(6, 0.45, 0.15, 0.15)
    assert kind_cost(6, 0.2, 0.15, -0.15) < kind_cost(14, 0.2, 0.15, -0.15)
    assert kind_cost(6, 0.2, 0.15, -0.15) == 0.0
    # weak evidence for a stripe, a rim with no white at all (a dark solid's highlights)
    assert kind_cost(8 - 1, 0.18, 0.05, 0.01) < kind_cost(15, 0.18, 0.05, 0.01)


def test_a_straight_band_is_no_ball():
    """Edges only on two opposite arcs, none at all across them: the two sides of a straight
    band (a cue's shaft, a far cushion's top), not a ball's outline; one side hidden (a ball
    in front) or a few rays lost is still a ball."""
    from vision.balls import RAYS, _strip

    angle = np.linspace(0, 2 * np.pi, RAYS, endpoint=False)
    band = np.abs(np.sin(angle)) > 0.6  # the band runs along x: edges above and below only
    assert _strip(band)
    assert not _strip(np.ones(RAYS, bool))
    one_side = np.cos(angle) < 0.3  # the right-hand side hidden
    assert not _strip(one_side)
    few = np.ones(RAYS, bool)
    few[::5] = False
    assert not _strip(few)


def test_white_balance_under_a_coloured_light():
    """Under a violet light no ball's white looks white: the brightest ball pixels are taken as
    the white, so the cue ball is white again and a blue ball is not."""
    from vision.identify import describe

    rng = np.random.default_rng(3)
    violet = np.array([235.0, 90, 170])  # BGR: white under the light
    cue = np.clip(violet * rng.uniform(0.8, 1.0, (400, 1)), 0, 255).astype(np.uint8)
    blue = np.clip(np.array([160.0, 20, 40]) * rng.uniform(0.6, 1.0, (400, 1)), 0, 255)
    grey = np.full((100, 3), 150, np.uint8)  # the few greyish pixels: a dull grey, not the white
    looks = describe([cue, np.concatenate([blue.astype(np.uint8), grey])])
    assert looks[0].white > 0.88 and looks[1].white < 0.3, (looks[0].white, looks[1].white)


def _rendered_balls(numbers, seed):
    """A small (broadcast-sized) photo of ``numbers`` well apart; each ball's detected centre,
    radius and LAB pixels (from the image-space detector), in the order of ``numbers``."""
    from vision.image_space import _find

    truth = np.full((16, 2), np.nan)
    spots = [(0.35 + 0.3 * (i % 5), 0.3 + 0.3 * (i // 5)) for i in range(len(numbers))]
    for n, xy in zip(numbers, spots, strict=True):
        truth[n] = xy
    image, cam = render_scene(truth, PARAMS, 60, -90, "blue", seed, 1024, 576)
    centres, radii, labs, _ = _find(image)
    px = cam.project(np.column_stack([truth[numbers], np.full(len(numbers), PARAMS.ball.radius)]))
    got = np.array(centres)
    order = np.linalg.norm(px[:, None] - got[None], axis=-1).argmin(axis=1)
    assert len(centres) == len(numbers) and len(set(order)) == len(numbers)
    return image, [centres[k] for k in order], [radii[k] for k in order], [labs[k] for k in order]


@pytest.mark.parametrize("seed", [5, 6])
def test_rendered_stripes_fit_the_cap_model_solids_the_disc_model(seed):
    """Crop level: on ~10 px rendered balls in random orientations, each stripe's white is
    explained better by two caps, each solid's by one number disc."""
    from vision.image_space import ball_evidence

    numbers = [0, 1, 2, 3, 5, 6, 9, 10, 11, 13, 14]
    image, centres, radii, labs = _rendered_balls(numbers, seed)
    evidence = ball_evidence(image, centres, radii, labs, [(0.25, 0.45)])[0]
    wrong = [n for n, e in zip(numbers, evidence, strict=True)
             if n and (e > 0) != (n > 8)]
    assert not wrong, dict(zip(numbers, np.round(evidence, 3), strict=True))


def test_stripe_evidence_caps_disc_and_dark_paint():
    """The models on clean pictures: caps at the rim are a stripe; a number disc facing the
    camera (a fifth of the ball white) is a solid; a dark saturated ball whose only lit pixels
    are its disc is still a solid (its dark paint counts)."""
    from vision.image_space import _grid, stripe_evidence

    grid, inside = _grid()
    u, v = grid[..., 0][inside], grid[..., 1][inside]
    caps = np.abs(u) > 0.5
    disc = u * u + v * v < 0.4**2
    paint, white = 0.8, 0.05
    sat_caps = np.where(caps, white, paint)
    assert stripe_evidence(sat_caps, np.ones_like(u)) > 0
    sat_disc = np.where(disc, white, paint)
    assert stripe_evidence(sat_disc, np.ones_like(u)) < 0
    dark = np.where(disc, 1.0, 0.2)  # only the disc lit
    assert stripe_evidence(sat_disc, dark) < 0


def test_joint_kinds_keep_at_most_seven_of_each_and_one_cue_one_eight():
    """Nine balls that each look a little like a stripe: seven stripes, the two weakest solids;
    a photo with two white balls and two black ones still has one cue and one eight."""
    from vision.image_space import assign_kinds, categorise

    evidence = [0.05, 0.2, 0.01, 0.3, 0.02, 0.4, 0.15, 0.25, 0.35]
    kinds = assign_kinds(evidence)
    assert kinds.count("stripe") == 7
    assert {i for i, k in enumerate(kinds) if k == "solid"} == {2, 4}
    assert assign_kinds([-0.1, 0.1]) == ["solid", "stripe"]
    assert len(assign_kinds(np.full(17, 0.1))) == 17  # more than a table holds: no failure
    rng = np.random.default_rng(0)

    def ball(lab, n=200):
        return np.clip(np.asarray(lab, float) + rng.normal(0, 2, (n, 3)), 0, 255)

    labs = [ball([245, 128, 130]), ball([240, 128, 131]), ball([20, 128, 128]),
            ball([25, 129, 127]), ball([120, 180, 170])]
    cats = categorise(labs, [0.0, 0.0, 0.0, 0.0, -0.1])
    assert cats.count("cue") == 1 and cats.count("eight") == 1, cats


def test_evaluate_frames_scores_labelled_boxes_held_out(tmp_path):
    """The real-frame scorer on a folder laid out like the broadcast data set (two matches,
    one clip each, rendered): every labelled ball matched, categories scored at the default
    setting and held out (a clip, and a whole match, at a setting chosen on the others)."""
    from vision.image_space import evaluate_frames

    kinds = {0: 1, 8: 2}
    for game, (seed, cloth) in enumerate([(11, "blue"), (13, "blue")], start=1):
        truth = spread_layout()
        image, cam = render_scene(truth, PARAMS, 55, -90, cloth, seed, 1024, 576)
        present = np.flatnonzero(~np.isnan(truth[:, 0]))
        px = cam.project(np.column_stack([truth[present],
                                          np.full(len(present), PARAMS.ball.radius)]))
        size = 22.0
        rows = [[x - size / 2, y - size / 2, size, size, kinds.get(n, 3 if n < 8 else 4)]
                for (x, y), n in zip(px, present, strict=True)]
        clip = tmp_path / f"game{game}_clip1"
        clip.mkdir()
        cv2.imwrite(str(clip / "frame_first.png"), image)
        np.savetxt(clip / "frame_first_bbox.txt", rows, fmt="%.1f")
    r = evaluate_frames(tmp_path)
    assert r["frames"] == 2 and r["labels"] == 16 and r["recall"] == 1.0
    assert r["category"] >= 0.85 and r["category_held_out"] >= 0.85, r
    assert set(r["held_out_settings"]) == {"game1_clip1", "game2_clip1"}
    assert 0 <= r["category_game_out"] <= 1


def test_eight_is_the_dark_ball_tinted_only_by_the_cloth():
    """Two dark, weakly coloured balls on green cloth: the one whose tint is the cloth's hue
    (a glossy black ball mirroring the cloth) is the eight, not the one with a red hue of its
    own (a maroon in dim light), even though its raw chroma is the larger; with no cloth
    colour given, the raw chroma decides."""
    from vision.image_space import categorise

    rng = np.random.default_rng(1)

    def ball(lab, n=300):
        return np.clip(np.asarray(lab, float) + rng.normal(0, 2, (n, 3)), 0, 255)

    cloth = np.array([150.0, 88.0, 132.0])  # green: a < 128
    labs = [ball([245, 127, 130]), ball([65, 112, 131]), ball([60, 141, 133])]
    clothes = [cloth] * 3
    assert categorise(labs, [0.0, -0.1, -0.1], clothes)[1:] == ["eight", "solid"]
    assert categorise(labs, [0.0, -0.1, -0.1])[1:] == ["solid", "eight"]


def test_a_cue_stick_across_the_cloth_does_not_cut_the_table(monkeypatch):
    """A light stick lying corner to corner parts the cloth's grown region in two; the two
    halves, of one colour and a stick's width apart, are one cloth."""
    import vision.table

    image = np.full((480, 640, 3), 40, np.uint8)
    cv2.rectangle(image, (70, 70), (570, 410), (40, 70, 110), -1)  # wooden rails
    cv2.rectangle(image, (100, 100), (540, 380), (60, 140, 40), -1)  # green cloth
    cv2.line(image, (40, 440), (600, 40), (150, 200, 230), 4)  # the stick, rail to rail
    cloth = np.zeros(image.shape[:2], bool)
    cloth[100:381, 100:541] = True
    mask, _ = vision.table._cloth_region(image)
    assert (mask[cloth] > 0).mean() > 0.9
    monkeypatch.setattr(vision.table, "_rejoined", lambda regions, lab: [])
    mask, _ = vision.table._cloth_region(image)
    assert (mask[cloth] > 0).mean() < 0.7  # without: one half only


def test_balls_of_another_size_than_the_pose_predicts_are_found(oblique):
    """A camera whose pose predicts the balls 12 % too large (here: the ball radius configured
    12 % too large, as a misplaced hidden rail does) still finds the balls: their size is
    fitted freely once the balls fitted first show it is off."""
    from vision.balls import _photo_size, find_balls

    truth, image, _ = oblique
    wrong = PARAMS.with_values({"ball": {"radius": 1.12 * PARAMS.ball.radius}})
    view = find_table(image, wrong)
    fits = find_balls(image, view, wrong)
    assert _photo_size(image, view.camera, fits, wrong, 10.0) is not None
    assert _photo_size(image, view.camera, find_balls(image, view, PARAMS), PARAMS, 10.0) is None
    present = truth[~np.isnan(truth[:, 0])]
    found = np.array([f.xy for f in fits])
    nearest = np.linalg.norm(present[:, None] - found[None], axis=-1).min(axis=1)
    assert len(fits) == len(present) and nearest.max() < 0.02, nearest
    assert all(0.85 < f.scale < 0.95 for f in fits if f.scale != 1.0)


SIZE_MEASURED = 0.06  # the photo's size factor measured within this of the truth
SIZE_CENTRES = 0.02  # m: balls found within this where the configured radius is 25 % off


@pytest.mark.parametrize("wrong", [1.25])
def test_a_size_at_the_free_fits_reach_is_measured_and_the_balls_found(oblique, wrong):
    """A pose predicting the balls 1.25× their size (the configured radius; the ball's height
    allows no more): a free fit reaches 0.8 of where it starts, so the first round ends at its
    range's end and a second round from there measures it; the whole search is run again at
    that size and finds every ball."""
    from vision.balls import _find_at, _photo_size, find_balls

    truth, image, _ = oblique
    params = PARAMS.with_values({"ball": {"radius": wrong * PARAMS.ball.radius}})
    view = find_table(image, params)
    first = _find_at(image, view, params, 1.0)
    size = _photo_size(image, view.camera, first, params, 10.0)
    assert size is not None and abs(size - 1 / wrong) < SIZE_MEASURED, size
    fits = find_balls(image, view, params)
    present = truth[~np.isnan(truth[:, 0])]
    found = np.array([f.xy for f in fits])
    nearest = np.linalg.norm(present[:, None] - found[None], axis=-1).min(axis=1)
    assert len(fits) == len(present) and nearest.max() < SIZE_CENTRES, (len(fits), nearest)


def test_the_size_ladder_takes_the_most_complete_outlines(monkeypatch):
    """A cut table whose balls are too wrong at the predicted size to measure theirs: the size
    of the ladder whose search's outlines are the most complete is taken (many partial fits
    count less than a few whole ones); none where the prediction is the best."""
    from vision import balls

    def fits(*supports):
        return [balls.BallFit(np.zeros(2), np.zeros(2), 10.0, np.zeros((4, 2)), s, 1.0)
                for s in supports]

    found = {0.6: fits(*[0.45] * 12), 0.77: fits(0.6, 0.6), 1.3: fits(0.97, 0.95, 0.9),
             1.7: fits(0.5)}
    monkeypatch.setattr(balls, "fit_balls",
                        lambda image, cam, starts, *a, **k: [None] * len(starts))
    assert set(found) == set(balls.SIZE_LADDER)
    from types import SimpleNamespace

    view = SimpleNamespace(camera=None)
    assert balls._size_from_ladder(None, view, PARAMS, fits(0.5, 0.5, 0.5), found.get) == 1.3
    assert balls._size_from_ladder(None, view, PARAMS, fits(1.0, 1.0, 1.0), found.get) is None


def test_a_weak_fit_needs_the_cloth_around_it():
    """``balls._cloth_around``: a ball on the cloth has the cloth all round (less the ball it
    touches); a circle on a hand (skin around it) has little; all round other balls (a rack)
    there is nothing to judge by."""
    from vision import balls

    cloth_bgr = (40, 140, 30)
    image = np.zeros((200, 300, 3), np.uint8)
    image[:] = cloth_bgr
    cloth_lab = cv2.cvtColor(np.uint8([[cloth_bgr]]), cv2.COLOR_BGR2LAB)[0, 0].astype(np.float32)

    def fit(x, y, r=10.0):
        return balls.BallFit(np.zeros(2), np.array([x, y], float), r, np.zeros((4, 2)), 0.4, 1.0)

    on_cloth, touching = fit(60, 100), fit(80, 100)
    cv2.circle(image, (60, 100), 10, (200, 200, 200), -1)
    assert balls._cloth_around(image, on_cloth, [on_cloth, touching], cloth_lab) == 1.0
    image[:, 150:] = (150, 170, 230)  # a hand
    on_hand = fit(225, 100)
    assert balls._cloth_around(image, on_hand, [on_hand], cloth_lab) < balls.CLOTH_AROUND
    ring = [fit(225 + 20 * np.cos(a), 100 + 20 * np.sin(a)) for a in np.linspace(0, 6.28, 12)]
    assert balls._cloth_around(image, on_hand, [on_hand, *ring], cloth_lab) == 1.0


def test_more_than_16_shapes_the_ones_on_a_hand_are_left_out_first():
    """``balls.most_ball_like``: more ball-like shapes than a table holds, those with a sign of
    being no ball on the cloth go last, whatever their edge support — a circle on a hand is part
    of a region off the cloth's colour spilling far past its outline (``balls._spill``, over
    ``SPILL_MAX`` ball areas), a ball on the cloth is an island (a ball touching it cut out). A
    weakly supported ball on open cloth is kept before them; with 16 or fewer, nothing is judged
    but the support."""
    from types import SimpleNamespace

    from vision import balls
    from vision.camera import look_at

    cloth_bgr = (120, 60, 20)
    image = np.zeros((240, 400, 3), np.uint8)
    image[:] = cloth_bgr
    cloth_lab = cv2.cvtColor(np.uint8([[cloth_bgr]]), cv2.COLOR_BGR2LAB)[0, 0].astype(np.float32)
    L, W = PARAMS.table.length, PARAMS.table.width
    # looking straight down on the middle of the cloth: the whole photo is the playing surface
    cam = look_at((L / 2, W / 2, 3.0), (L / 2, W / 2, 0.0), (0, -1, 0), 800.0, 400, 240)
    view = SimpleNamespace(camera=cam, border_sides=(), cloth_lab=cloth_lab)

    def fit(x, y, support, r=8.0):
        return balls.BallFit(np.zeros(2), np.array([x, y], float), r, np.zeros((4, 2)),
                             support, 1.0)

    grid = [fit(30 + 30 * (i % 5), 30 + 45 * (i // 5), 0.9) for i in range(15)]
    for f in grid:
        cv2.circle(image, tuple(int(v) for v in f.pixel), 8, (230, 230, 230), -1)
    weak = fit(60, 215, 0.4)  # a ball whose outline found few edges
    cv2.circle(image, (60, 215), 8, (40, 200, 230), -1)
    image[60:110, 250:400] = (170, 160, 235)  # an arm from the photo's edge, its hand's fingers
    for y in (120, 140, 160):
        image[y:y + 10, 250:330] = (170, 160, 235)
    image[110:170, 320:330] = (170, 160, 235)
    on_hand = [fit(300, 85, 0.8), fit(290, 140, 0.7)]
    assert balls._spill(image, grid[0], grid, cloth_lab) < 0.5
    assert balls._spill(image, grid[1], grid, cloth_lab) < 0.5  # its neighbour is cut out
    for f in on_hand:
        assert balls._spill(image, f, grid + on_hand, cloth_lab) > balls.SPILL_MAX
    found = grid + on_hand + [weak]
    ranked = balls.most_ball_like(image, found, view, PARAMS)
    assert len(found) > balls.MAX_BALLS
    assert set(map(id, ranked[-2:])) == set(map(id, on_hand))
    assert id(weak) in map(id, ranked[:balls.MAX_BALLS])
    few = grid[:10] + on_hand + [weak]
    assert list(map(id, balls.most_ball_like(image, few, view, PARAMS))) == list(
        map(id, sorted(few, key=lambda f: -f.support)))


def test_real_reds_lighter_than_the_renderers_are_told_apart():
    """A phone's red, orange and maroon solids (as measured on the kento table: LAB and (r, g)
    chromaticity of their purest pixels) are lighter than the renderer's, which moves their
    chromaticity towards the darker maroon's; their LAB hue and chroma still tell them apart
    (before: the red called maroon, the maroon orange)."""
    from vision.identify import BallLook, identify

    measured = {3: ([118, 184.6, 162.0], [0.62, 0.18]), 7: ([95, 165.7, 146.4], [0.55, 0.21]),
                5: ([127, 178.4, 176.6], [0.65, 0.23])}
    looks = [BallLook(0.0, np.array(lab, float), 500, np.array(rg), 0.0, -0.2)
             for lab, rg in measured.values()]
    numbers, _, _ = identify(looks)
    assert [int(n) for n in numbers] == list(measured)


VEIL_LAB = 12.0  # LAB units: a ball's colour read through a veil within this of without one


def test_a_veiled_photos_colours_are_read_from_its_black_level():
    """A veil (haze, soft focus, glare on the lens) lifts every pixel by the same amount: the
    darkest ball pixels above a clear photo's black level give its level, taken off before the
    white balance, so a red ball reads about as red through it as without it (before: washed
    out towards pink)."""
    from vision.identify import describe

    rng = np.random.default_rng(3)

    def ball(bgr, veil):
        px = np.clip(np.array(bgr, float) + veil + rng.normal(0, 2, (400, 3)), 0, 255)
        return px.astype(np.uint8)

    from vision.identify import VEIL_FLOOR

    # a white, a red and a black ball, the black at a clear photo's black level
    colours = [(180, 180, 180), (40, 40, 160), (VEIL_FLOOR - 5,) * 3]
    clear = describe([ball(c, 0) for c in colours])
    veiled = describe([ball(c, 60) for c in colours])
    assert np.linalg.norm(veiled[1].lab - clear[1].lab) < VEIL_LAB, (veiled[1].lab, clear[1].lab)


BATCH_SAME_M = 1e-9  # m: a fit in a batch against the same fit on its own (rounding only)


def test_fits_in_one_batch_are_the_fits_one_at_a_time(oblique):
    """``balls.fit_balls`` fits many starts as rows of the same arrays: each row's fit is the
    fit of that start alone (the same centre, support and size; None for the same starts),
    with the size fixed and free; and the seeds taken in batches skip a seed on a ball already
    fitted, as one at a time would."""
    from vision import balls

    truth, image, _ = oblique
    view = find_table(image, PARAMS)
    cam = view.camera
    present = truth[~np.isnan(truth[:, 0])]
    rng = np.random.default_rng(3)
    starts = np.concatenate([present + rng.normal(0, 0.004, present.shape),
                             [[0.2, 0.8], [1.7, 0.1], [0.95, 0.46]]])  # bare cloth too
    for free in (False, True):
        batch = balls.fit_balls(image, cam, starts, PARAMS, balls.MIN_EDGE, free, 1.0)
        alone = [balls.fit_ball(image, cam, s, PARAMS, balls.MIN_EDGE, free, 1.0)
                 for s in starts]
        assert [f is None for f in batch] == [f is None for f in alone]
        assert sum(f is not None for f in batch) >= len(present)
        for a, b in zip(batch, alone, strict=True):
            if a is not None:
                assert np.abs(a.xy - b.xy).max() < BATCH_SAME_M
                assert a.support == b.support and abs(a.scale - b.scale) < 1e-9
    H_inv = np.linalg.inv(cam.plane_homography(PARAMS.ball.radius))
    seeds = np.array([cam.project([x, y, PARAMS.ball.radius]) for x, y in present])
    fits: list = []
    failed = balls._fit_seeds(image, cam, H_inv, np.concatenate([seeds, seeds + 1.0]), PARAMS,
                              balls.MIN_EDGE, 1.0, fits)
    assert len(fits) == len(present) and not failed  # each ball once, its second seed skipped


RESTART_BASIN = 0.05  # m: the fake fit's support falls from 1 to 0 over this distance


def test_a_weak_fit_is_restarted_until_it_stops_improving(monkeypatch):
    """``balls._restarts``: a weak fit (under ``RESTART_BELOW``) is replaced by the best of the
    fits started around it, and restarted around again while that improves it and it is still
    weak (a basin climbed a ring at a time), at most ``RESTART_ROUNDS`` rounds; a fit no start
    around improves is left as it was."""
    from vision import balls

    target = np.array([0.5, 0.5])
    calls = []

    def fake(image, cam, starts, params, min_edge=None, free=False, scale=1.0, open_sides=()):
        calls.append(len(starts))
        return [balls.BallFit(s.copy(), s.copy(), 10.0, np.zeros((4, 2)),
                              max(0.0, 1 - np.linalg.norm(s - target) / RESTART_BASIN), 1.0)
                for s in np.asarray(starts)]

    monkeypatch.setattr(balls, "fit_balls", fake)
    start = target + [0.03, 0.0]  # 0.4 R rings: two rounds reach the basin's good part
    weak = fake(None, None, [start], PARAMS)[0]
    assert weak.support < balls.RESTART_BELOW
    calls.clear()
    (better,) = balls._restarts(None, None, [weak], PARAMS, balls.MIN_EDGE, 1.0)
    assert better.support >= balls.RESTART_BELOW and 2 <= len(calls) <= balls.RESTART_ROUNDS
    lone = balls.BallFit(np.array([0.9, 0.9]), np.zeros(2), 10.0, np.zeros((4, 2)), 0.5, 1.0)
    calls.clear()
    monkeypatch.setattr(balls, "fit_balls", lambda image, cam, starts, *a, **k:
                        [None] * len(starts))
    assert balls._restarts(None, None, [lone], PARAMS, balls.MIN_EDGE, 1.0)[0] is lone


RESEED_DECOYS = 20  # unexplained blobs holding no ball, ahead of the balls' own


def test_a_balls_blob_behind_many_without_a_ball_is_still_fitted(oblique, monkeypatch):
    """The second pass fits up to ``RESEED_MAX`` unexplained blobs, largest first: a cue, an
    arm or a rail in view makes dozens of blob peaks larger than a dark ball's, and the ball's
    blob behind them is still fitted (here: no first-pass seeds at all, and ``RESEED_DECOYS``
    blobs on bare cloth ahead of the balls')."""
    from vision import balls

    truth, image, _ = oblique
    view = find_table(image, PARAMS)
    cam = view.camera
    decoys = [cam.project([x, 0.15, PARAMS.ball.radius])
              for x in np.linspace(0.2, 1.6, RESEED_DECOYS)]  # bare cloth: no ball there
    assert RESEED_DECOYS + 8 <= balls.RESEED_MAX
    unexplained = balls._unexplained_seeds
    monkeypatch.setattr(balls, "_unexplained_seeds", lambda *a, **k: decoys + unexplained(*a, **k))
    monkeypatch.setattr(balls, "_blob_seeds", lambda *a, **k: [])
    monkeypatch.setattr(balls.cv2, "HoughCircles", lambda *a, **k: None)
    fits = balls._find_at(image, view, PARAMS, 1.0)
    present = truth[~np.isnan(truth[:, 0])]
    found = np.array([f.xy for f in fits]).reshape(-1, 2)
    nearest = np.linalg.norm(present[:, None] - found[None], axis=-1).min(axis=1)
    assert len(fits) == len(present) and nearest.max() < CENTRE_TOLERANCE_M, nearest


def test_a_fit_clamped_onto_the_cushion_needs_the_cloth_around_it():
    """``balls._with_cloth_around``: a fit whose centre was clamped back onto the cushion line
    needs the cloth around it however well it fits (a pocket's hole, a net, a jaw beyond the
    line fit a circle well); a ball against the cushion, the cushion of the cloth's colour,
    has it; a fit not clamped needs it only when weak."""
    from vision import balls

    cloth_bgr = (40, 140, 30)
    image = np.zeros((200, 300, 3), np.uint8)
    image[:] = cloth_bgr
    cloth_lab = cv2.cvtColor(np.uint8([[cloth_bgr]]), cv2.COLOR_BGR2LAB)[0, 0].astype(np.float32)
    cv2.circle(image, (225, 100), 22, (20, 20, 20), -1)  # a pocket's hole: dark all round

    def fit(x, y, clamped, support=0.9):
        return balls.BallFit(np.zeros(2), np.array([x, y], float), 10.0, np.zeros((4, 2)),
                             support, 1.0, 1.0, clamped)

    in_the_hole, at_cushion = fit(225, 100, True), fit(60, 100, True)
    strong, weak = fit(225, 100, False), fit(225, 100, False, 0.4)
    kept = balls._with_cloth_around(image, [in_the_hole, at_cushion], cloth_lab)
    assert kept == [at_cushion]
    assert balls._with_cloth_around(image, [strong], cloth_lab) == [strong]
    assert balls._with_cloth_around(image, [weak], cloth_lab) == []


POSE_JITTER_PX = 1.5  # table-outline corners moved up to this, each axis


def test_the_balls_found_hold_under_a_pixel_or_two_of_pose(oblique):
    """The ball finder is not thrown by the table's outline a pixel or two off (a real photo's
    corners are never exact): with every corner moved up to ``POSE_JITTER_PX``, the camera
    posed again from them, every ball is still found, nothing else, each within
    ``CENTRE_TOLERANCE_M`` of where that pose puts the true centre."""
    from dataclasses import replace

    from vision import balls
    from vision.camera import prior_focal

    truth, image, true_cam = oblique
    view = find_table(image, PARAMS)
    R = PARAMS.ball.radius
    present = truth[~np.isnan(truth[:, 0])]
    pixels = true_cam.project(np.column_stack([present, np.full(len(present), R)]))
    h, w = image.shape[:2]
    rng = np.random.default_rng(4)
    for _ in range(3):
        corners = view.corners + rng.uniform(-POSE_JITTER_PX, POSE_JITTER_PX, (4, 2))
        H = cv2.getPerspectiveTransform(outline_points(PARAMS).astype(np.float32),
                                        corners.astype(np.float32))
        cam = pose_from_homography(H, w, h, prior_focal(PARAMS.camera.focal_ratio, w, h),
                                   plane_z=PARAMS.camera.cushion_height)
        # where this pose puts the true centres (the pose's own error moves every ball)
        H_inv = np.linalg.inv(cam.plane_homography(R))
        seen = np.array([balls._to_plane(H_inv, q) for q in pixels])
        fits = balls.find_balls(image, replace(view, corners=corners, camera=cam), PARAMS)
        found = np.array([f.xy for f in fits]).reshape(-1, 2)
        nearest = np.linalg.norm(seen[:, None] - found[None], axis=-1).min(axis=1)
        assert len(fits) == len(present) and nearest.max() < CENTRE_TOLERANCE_M, nearest


def test_of_the_searches_at_measured_sizes_the_most_complete_is_kept(monkeypatch):
    """``balls.find_balls``: where the balls are measured another size than predicted, the
    search is run at that size and ``SIZE_TRY`` either side of it, and of every search run
    (the prediction's, the ladder's) the most complete is kept: a search a percent off the
    right size can fall apart (a rack), and a size measured on wrong fits must not replace a
    search that explained the outlines better."""
    from types import SimpleNamespace

    from vision import balls

    def fits(*supports):
        return [balls.BallFit(np.zeros(2), np.zeros(2), 10.0, np.zeros((4, 2)), s, 1.0)
                for s in supports]

    tried = []
    found = {1.0: fits(0.7, 0.7), 0.8: fits(0.9, 0.9, 0.9)}

    def search(image, view, params, size):
        tried.append(round(size, 6))
        return found.get(round(size, 6), fits(0.5))

    monkeypatch.setattr(balls, "_find_at", search)
    view = SimpleNamespace(camera=None, cut_sides=0)
    monkeypatch.setattr(balls, "_photo_size", lambda *a, **k: 0.8 / (1 - balls.SIZE_TRY))
    best = balls.find_balls(None, view, PARAMS)
    assert best == found[0.8] and len(tried) == 4  # 0.8: the step below the measured size
    monkeypatch.setattr(balls, "_photo_size", lambda *a, **k: 1.5)  # measured on wrong fits
    assert balls.find_balls(None, view, PARAMS) == found[1.0]  # the prediction explains more
    monkeypatch.setattr(balls, "_photo_size", lambda *a, **k: None)
    tried.clear()
    assert balls.find_balls(None, view, PARAMS) == found[1.0] and tried == [1.0]


def test_a_balls_outline_is_closed():
    """``balls._closed``: a ball has an edge on nearly every ray (where something lies in front
    of it, that thing's own outline); a circle fitted on a cushion's shadow has edges on its
    sides only: on under ``CLOSED_OUTLINE`` of its rays."""
    from vision.balls import CLOSED_OUTLINE, RAYS, _closed

    angle = np.linspace(0, 2 * np.pi, RAYS, endpoint=False)
    assert _closed(np.ones(RAYS, bool))
    hidden = np.ones(RAYS, bool)
    hidden[np.cos(angle) > 0.7] = False  # a quarter of it without an edge: a faint side
    assert _closed(hidden)
    shadow = np.sin(angle) < -0.3  # edges on the shadow's one side (and a few in the cloth)
    shadow[::9] = True
    assert shadow.mean() < CLOSED_OUTLINE and not _closed(shadow)


CUSHION_OFF_M = 0.015  # the configured cushion width this much wider than the table's


def test_a_ball_against_a_cushion_past_the_cushion_line_is_kept():
    """A ball touching a cushion, seen through a table frame whose cushion line lies inside the
    real one (the cushion configured ``CUSHION_OFF_M`` wider than it is: its centre fitted about
    half a radius past the line) is a ball: clamped back onto the line, its pixel where it is
    seen; the ball in the open is unchanged. (Seen from 70°: from lower down the near cushion
    hides the ball's foot and its outline is not whole.)"""
    R = PARAMS.ball.radius
    truth = np.full((16, 2), np.nan)
    truth[0] = (0.8, 0.5)
    truth[3] = (1.6, R)  # against the y = 0 cushion, well away from the pockets
    image, cam = render_scene(truth, PARAMS, 70, -85, "green", 3, WIDTH, HEIGHT)
    wide = PARAMS.with_values(
        {"camera": {"cushion_width": PARAMS.camera.cushion_width + CUSHION_OFF_M}})
    found = detect(image, wide)
    xy = np.array([f.xy for f in found.fits])
    assert len(xy) == 2, xy
    against = found.fits[int(np.argmin(xy[:, 1]))]
    assert against.clamped and abs(against.xy[1] - R) < 1e-9
    seen = cam.project(np.array([[*truth[3], R]]))[0]
    assert np.linalg.norm(against.pixel - seen) < 0.3 * against.radius_px


# (white share, rim white share, stripe evidence, LAB) of the 15 balls of a real overhead photo
# (gg_green_overhead_player: small balls seen from above, every stripe with its band up)
ALL_LOOK_SOLID = [
    (0.09, 0.05, -0.119, [119, 193, 135]), (0.05, 0.0, -0.152, [170, 144.5, 198]),
    (0.09, 0.01, -0.155, [105, 195, 175]), (0.98, 0.98, 0.595, [124.5, 120, 148]),
    (0.08, 0.01, -0.131, [147, 158, 191]), (0.10, 0.04, -0.149, [136, 179, 72]),
    (0.08, 0.01, -0.131, [182, 71, 152]), (0.32, 0.19, 0.040, [27, 119, 131]),
    (0.08, 0.0, -0.152, [202, 66, 154]), (0.08, 0.01, -0.147, [78, 167, 58]),
    (0.09, 0.02, -0.024, [132, 185, 130]), (0.07, 0.0, -0.146, [101, 159, 59]),
    (0.01, 0.01, -0.139, [181, 133, 199]), (0.09, 0.01, -0.160, [106, 195, 166]),
    (0.12, 0.11, -0.082, [141, 175, 77])]


def test_the_eight_is_told_by_its_colour_before_the_doubtful_kinds(monkeypatch):
    """Fourteen object balls that all look solid (the stripes' bands face the camera): the
    kinds cannot all be right, and one optimal assignment over every number traded the eight
    (ball 7: dark, nearly grey, the likeliest eight of all) for a stripe's number to give the
    8 to a dark blue ball. The cue and the eight, told by colour alone, are numbered first."""
    from vision import identify as ident

    looks = [ident.BallLook(w, np.array(lab, float), 500, ident._lab_to_rg(lab), rim, st)
             for w, rim, st, lab in ALL_LOOK_SOLID]
    numbers = ident.identify(looks)[0]
    assert numbers[7] == 8 and numbers[3] == 0
    assert sorted(numbers) == sorted(set(numbers))  # each number once
    monkeypatch.setattr(ident, "BY_COLOUR", ())
    assert ident.identify(looks)[0][7] != 8  # one assignment over all of them


def _painted_disc(image, x, bgr, highlight=False):
    """A disc of radius 20 px painted at ``(x, 60)`` of ``image`` (with a highlight if asked),
    and the :class:`vision.balls.BallFit` of it."""
    from vision import balls

    cv2.circle(image, (x, 60), 20, tuple(int(c) for c in bgr), -1)
    if highlight:
        cv2.circle(image, (x - 6, 54), 4, (250, 250, 250), -1)
    return balls.BallFit(np.zeros(2), np.array([x, 60.0]), 20.0, np.zeros((4, 2)), 0.8, 1.0)


def test_a_shadow_on_the_cloth_is_no_ball():
    """``balls._shadow``: a disc of the cloth darkened (a shadow at a cushion's foot) shows no
    sign of a ball; a ball of the cloth's own colour shows its highlight, a dark red one its
    paint, and a black one too dark for its colour to be read is never called a shadow."""
    from vision import balls

    cloth = np.array([150, 160, 170], float)  # BGR of a light, nearly grey cloth
    image = np.zeros((120, 520, 3), np.uint8)
    image[:] = cloth

    def disc(x, bgr, highlight=False):
        return _painted_disc(image, x, bgr, highlight)

    shadow = disc(50, 0.45 * cloth)
    same_colour = disc(150, 0.6 * cloth, highlight=True)
    red = disc(250, (40, 40, 130))
    black = disc(350, (25, 25, 25))
    assert balls._shadow(image, shadow)
    assert not balls._shadow(image, same_colour)
    assert not balls._shadow(image, red)
    assert not balls._shadow(image, black)


def test_at_the_tables_edge_a_shadow_may_be_tinted():
    """``balls._shadow`` with ``_shadow_chroma``: at the table's edge (within ``EDGE_REACH``
    radii of a cushion line) the cushions' shadows and the pockets' holes lie, the cloth
    darkened under another light: an inside without a highlight whose chromaticity is 0.11 off
    the red cloth's is a shadow there, not in the middle of the table (``SHADOW_CHROMA``). A
    ball there shows its highlight or its own paint, and the photo's border casts no shadow."""
    from vision import balls
    from vision.identify import chromaticity

    cloth = np.array([60, 60, 170], float)  # BGR of a red cloth
    tint = np.array([45, 30, 70], float)  # its shadow under a bluish light
    off = float(np.linalg.norm(chromaticity(tint) - chromaticity(cloth)))
    assert balls.SHADOW_CHROMA < off < balls.EDGE_CHROMA
    image = np.zeros((120, 420, 3), np.uint8)
    image[:] = cloth

    def disc(x, bgr, highlight=False):
        return _painted_disc(image, x, bgr, highlight)

    shadow = disc(50, tint)
    glossy = disc(150, tint, highlight=True)
    blue = disc(250, (110, 40, 30))  # as dark, its own paint
    assert not balls._shadow(image, shadow)  # in the middle of the table: a ball
    assert balls._shadow(image, shadow, balls.EDGE_CHROMA)  # at the edge: the cloth darkened
    assert not balls._shadow(image, glossy, balls.EDGE_CHROMA)
    assert not balls._shadow(image, blue, balls.EDGE_CHROMA)

    R, L, W = PARAMS.ball.radius, PARAMS.table.length, PARAMS.table.width

    def at(x, y):
        return balls.BallFit(np.array([x, y]), np.zeros(2), 20.0, np.zeros((4, 2)), 0.8, 1.0)

    reach = balls.EDGE_REACH * R
    assert balls._shadow_chroma(at(L / 2, W / 2), PARAMS) == balls.SHADOW_CHROMA
    assert balls._shadow_chroma(at(L / 4, 0.9 * reach), PARAMS) == balls.EDGE_CHROMA
    assert balls._shadow_chroma(at(L - 0.9 * reach, W / 2), PARAMS) == balls.EDGE_CHROMA
    assert balls._shadow_chroma(at(L / 4, 1.1 * reach), PARAMS) == balls.SHADOW_CHROMA
    assert balls._shadow_chroma(at(L / 4, 0.9 * reach), PARAMS, (0,)) == balls.SHADOW_CHROMA


def test_a_ball_against_a_cushion_is_told_from_the_jaws():
    """``balls._against_cushion``: a whole outline (``RESTART_BELOW`` support) fitted past the
    cushion line between the pockets is a ball against the cushion (clamped onto the line, no
    clamp check); a weaker one, one beside a pocket or one in a pocket's mouth is not."""
    from vision.balls import RESTART_BELOW, _against_cushion

    R, L = PARAMS.ball.radius, PARAMS.table.length
    past = np.array([L / 4, R - 0.3 * R])
    line = np.array([L / 4, R])
    assert _against_cushion(past, line, RESTART_BELOW, PARAMS)
    assert not _against_cushion(past, line, RESTART_BELOW - 0.05, PARAMS)
    assert not _against_cushion(np.array([2 * R, R - 0.3 * R]), np.array([2 * R, R]),
                                1.0, PARAMS)
    assert not _against_cushion(np.array([L / 2, 0.0]), np.array([L / 2, R]), 1.0, PARAMS)


def test_the_cushion_beside_a_ball_is_its_cloth_in_another_light():
    """``balls._cloth_around`` with the ring's points past the cushion line told apart
    (``_past_cushions``): a ball against a cushion whose nose, beside it, is the cloth in its
    own shade (the cloth's hue, 0.55 of its lightness) has the cloth all round; the same ball
    beside a pocket's black hole, or any ball judged without that, has not."""
    from vision import balls

    cloth = np.array([200, 170, 140], np.uint8)  # BGR of a light blue cloth
    lab = cv2.cvtColor(cloth.reshape(1, 1, 3), cv2.COLOR_BGR2LAB)[0, 0].astype(float)
    shade = lab.copy()
    shade[0] *= 0.55
    nose = cv2.cvtColor(np.clip(shade, 0, 255).astype(np.uint8).reshape(1, 1, 3),
                        cv2.COLOR_LAB2BGR)[0, 0]

    def photo(beyond):
        image = np.zeros((200, 200, 3), np.uint8)
        image[:] = cloth
        image[:88] = beyond  # past the line y = 88 px: the cushion (or a hole)
        cv2.circle(image, (100, 100), 20, (40, 30, 190), -1)
        return image

    ball = balls.BallFit(np.zeros(2), np.array([100.0, 100.0]), 20.0, np.zeros((4, 2)), 0.85,
                         1.0, clamped=True)

    def past(pixels):
        return np.asarray(pixels)[:, 1] < 88

    shaded, hole = photo(nose), photo((10, 10, 10))
    assert balls._cloth_around(shaded, ball, [ball], lab) < balls.CLOTH_AROUND
    assert balls._cloth_around(shaded, ball, [ball], lab, past) >= balls.CLOTH_AROUND
    assert balls._cloth_around(hole, ball, [ball], lab, past) < balls.CLOTH_AROUND


def test_past_the_cushion_line_near_a_pocket_is_not_against_a_cushion():
    """``balls._near_pocket``: within ``POCKET_CLEAR`` radii of a corner or of a side pocket's
    middle a centre past the cushion line is in the jaws or the net, so the clamp up to a
    radius is not offered there; along a rail between the pockets it is."""
    from vision.balls import POCKET_CLEAR, _near_pocket

    R, L, W = PARAMS.ball.radius, PARAMS.table.length, PARAMS.table.width
    assert _near_pocket(np.array([R, R]), PARAMS)
    assert _near_pocket(np.array([L / 2 + 1.5 * R, W - R]), PARAMS)
    assert not _near_pocket(np.array([L / 4, R]), PARAMS)
    assert not _near_pocket(np.array([L / 2 + (POCKET_CLEAR + 0.5) * R, R]), PARAMS)


SMALL_TABLE = PARAMS.with_values({"table": {"length": 1.69, "width": 0.845}})  # a bar table:
# both its end rails, run over, make its outline 13 % too long (past the aspect warning's 12 %)
RAIL_LIKE_CLOTH = 0.7  # the end rails' colour, a share of the cloth's: a seam still seen
RAIL_TOO_LIKE_CLOTH = 0.9  # ... the cushions are the cloth's 0.93: no seam left to see
MOVED_RAIL_TOLERANCE_PX = 1.5  # corner of an outline whose end rails were moved in, vs truth


@pytest.mark.parametrize("shade, moved", [(RAIL_LIKE_CLOTH, True), (RAIL_TOO_LIKE_CLOTH, False)])
def test_end_rails_of_the_cloths_colour_are_not_the_cloth(shade, moved, monkeypatch):
    """Rails that take the cloth's colour (a coloured light) are grown over with the cloth: the
    outline is a rail too long at both ends, not the configured table's shape. The seam between
    cushion and rail is a straight edge inside it, parallel to the far rail: the outline is taken
    there (vision.inner_rail), with a warning. Where the rail is too like the cushion to show a
    seam, the outline stays and the aspect warning says the table is not the configured one."""
    import vision.table
    from vision.synthetic import cloth_rgb

    rails = tuple(shade * c for c in cloth_rgb("green"))
    image, cam = render_scene(spread_layout(), SMALL_TABLE, 80, -90, "green", 3, WIDTH, HEIGHT,
                              end_rails_rgb=rails)
    h = SMALL_TABLE.camera.cushion_height
    truth = cam.project(np.column_stack([outline_points(SMALL_TABLE), np.full(4, h)]))

    def error(view):
        return min(np.linalg.norm(np.roll(view.corners, -k, axis=0) - truth, axis=1).max()
                   for k in (0, 2))

    view = find_table(image, SMALL_TABLE)
    if moved:
        assert error(view) < MOVED_RAIL_TOLERANCE_PX
        assert any("sides were moved" in w for w in view.warnings)
        assert not any("configured one" in w for w in view.warnings)
        monkeypatch.setattr(vision.table, "_inner_rails",
                            lambda image, corners, cam, p, w: (corners, cam))
        view = find_table(image, SMALL_TABLE)  # without: the outer edges of the rails
    assert error(view) > 0.5 * SMALL_TABLE.camera.rail_width / (
        SMALL_TABLE.table.length + 2 * SMALL_TABLE.camera.cushion_width) * np.linalg.norm(
        truth[1] - truth[0])
    assert any("configured one" in w for w in view.warnings)
