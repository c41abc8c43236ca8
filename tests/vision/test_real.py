"""The labelled real photos and the vision stage on them: the label file, detect on a few real
photos (skipped where ``shared/data/real-photos`` is not beside the checkout), the EXIF
orientation of uploaded bytes, English pool sets, and photos never refused for one ball."""

from __future__ import annotations

import csv
import json

import cv2
import numpy as np
import pytest

from physics.errors import BadInput
from physics.params import Params
from vision import real_labels
from vision.bench_real import CORNER_TOLERANCE, default_photos, match, score_photo, totals
from vision.identify import BallLook, english_set
from vision.pipeline import IdentificationRefused, decode_image, detect
from vision.table import find_table
from vision.table_sizes import PRESETS, with_preset

PHOTOS = default_photos()
needs_photos = pytest.mark.skipif(not PHOTOS.is_dir(), reason=f"no real photos at {PHOTOS}")
LABELS = real_labels.load()


def test_label_file_loads_and_is_consistent():
    assert len(LABELS) == 21
    for name, p in LABELS.items():
        assert p.balls, name
        if p.corners is not None:
            assert p.corners_from in ("hand", "finder, checked by eye"), name
            poly = p.corners.astype(np.float32).reshape(-1, 1, 2)
            for b in p.balls:  # every labelled ball lies on the labelled table
                assert cv2.pointPolygonTest(poly, tuple(map(float, b.px)), False) >= 0, (name, b)
        for b in p.balls:
            assert b.r > 0
            if p.english:
                assert b.kind in ("cue", "eight", "red", "yellow", "solid", "unknown"), name
        centres = np.array([b.px for b in p.balls])
        gaps = np.linalg.norm(centres[:, None] - centres[None], axis=-1)
        np.fill_diagonal(gaps, np.inf)
        radii = np.array([b.r for b in p.balls])
        assert (gaps.min(axis=1) > 0.9 * radii).all(), f"{name}: two labels on one ball"


@needs_photos
def test_labels_match_the_photos_and_their_index():
    index = {r["file"]: r for r in csv.DictReader(open(PHOTOS / "INDEX.csv"))}
    assert set(index) == set(LABELS)
    for name, p in LABELS.items():
        row = index[name]
        assert (p.width, p.height) == (int(row["width"]), int(row["height"])), name
        assert len(p.balls) == int(row["balls_visible"]), name


@pytest.mark.parametrize("change, message", [
    (lambda p: p.update(corners=p["corners"][::-1]), "table order"),
    (lambda p: p["balls"][0].update(kind="spotted"), "kind"),
    (lambda p: p["balls"][0].update(id=9, kind="solid"), "does not fit"),
    (lambda p: p["balls"][0].update(px=[-500, 10]), "outside"),
])
def test_malformed_labels_are_refused_with_the_photo_named(tmp_path, change, message):
    raw = json.loads(real_labels.DEFAULT_PATH.read_text())
    change(raw["photos"]["leojacob_blue_overhead.jpg"])
    path = tmp_path / "labels.json"
    path.write_text(json.dumps(raw))
    with pytest.raises(BadInput, match=message) as exc:
        real_labels.load(path)
    assert "leojacob_blue_overhead.jpg" in exc.value.detail


def _corner_error(found: np.ndarray, label) -> float:
    """Largest corner distance, as a share of the diagonal, either end being corner 0."""
    diag = np.linalg.norm(label.corners[2] - label.corners[0])
    return min(np.linalg.norm(np.roll(found, -k, axis=0) - label.corners, axis=1).max()
               for k in (0, 2)) / diag


@needs_photos
@pytest.mark.parametrize("name", ["kkoch_tan_fixedcam.jpg", "leojacob_blue_overhead.jpg"])
def test_detect_finds_the_table_of_real_photos(name):
    """Hand-labelled tables: a fixed webcam's tan cloth (once a crash in the ball finder) and a
    phone's upside-down (EXIF 3) photo of a blue table with the room in view."""
    label = LABELS[name]
    image = decode_image((PHOTOS / name).read_bytes())
    assert image.shape[:2] == (label.height, label.width)
    found = detect(image, label.params(Params()))
    assert _corner_error(found.corners, label) <= CORNER_TOLERANCE
    row = score_photo(label, image, Params())
    assert row["table_found"] and not row["refused"] and not row["crashed"]
    assert row["matched"] >= 0.5 * row["labelled"]


@needs_photos
def test_a_rail_tinted_like_the_cloth_is_not_the_cloth():
    """``dhz_teal_oblique``: a strong teal cast tints the black rails the cloth's hue (HSV
    saturation ~70 against the cloth's ~175): the outline keeps to the cushions, not to the
    rail's outer edge (before: the left side on the floor, 5.4 % of the diagonal off)."""
    name = "dhz_teal_oblique.jpg"
    label = LABELS[name]
    view = find_table(decode_image((PHOTOS / name).read_bytes()), label.params(Params()))
    assert _corner_error(view.corners, label) <= CORNER_TOLERANCE


def test_bench_matching_takes_the_near_pair():
    """A far pairing of least total distance never takes a near pair's place: label 0 has a
    detection 4 px off (within reach), label 1 none; an assignment of least total distance
    alone would pair 0 with the far one and match nothing."""
    labels = np.array([[0.0, 0.0], [20.0, 0.0]])
    found = np.array([[4.0, 0.0], [-30.0, 0.0]])
    rows, cols = match(labels, np.array([10.0, 10.0]), found)
    assert rows.tolist() == [0] and cols.tolist() == [0]
    rows, cols = match(labels, np.array([10.0, 10.0]), found[:0])
    assert len(rows) == 0


@needs_photos
def test_english_set_is_found_and_its_identification_refused():
    name = "gg_lightblue_uk_overhead.png"
    label = LABELS[name]
    image = decode_image((PHOTOS / name).read_bytes())
    with pytest.raises(IdentificationRefused) as exc:
        detect(image, label.params(Params()))
    assert exc.value.code == "english_pool_set"
    assert "English pool set" in exc.value.detail and "not supported" in exc.value.detail
    located = exc.value.located
    assert _corner_error(located.corners, label) <= CORNER_TOLERANCE
    assert len(located.fits) >= 0.75 * len(label.balls)


def test_english_set_decision():
    red = BallLook(0.02, np.array([120.0, 175, 160]), 500)
    yellow = BallLook(0.03, np.array([190.0, 135, 200]), 500)
    numbered = BallLook(0.45, np.array([120.0, 175, 160]), 500)
    cue = BallLook(0.97, np.array([230.0, 128, 128]), 500)
    assert english_set([red] * 4 + [yellow] * 4 + [cue]) == (4, 4)
    assert english_set([red, yellow] + [numbered] * 8 + [cue]) is None  # an American rack


def _matched(label, pixels):
    """(label rows, detection columns) of ``pixels`` matched to ``label``'s balls, as the bench
    matches them."""
    return match(np.array([b.px for b in label.balls]), np.array([b.r for b in label.balls]),
                 pixels)


def _exif_jpeg(image: np.ndarray, orientation: int) -> bytes:
    """JPEG bytes with an APP1 Exif segment holding only the orientation tag (0x0112)."""
    ok, buf = cv2.imencode(".jpg", image)
    assert ok
    tiff = (b"MM\x00\x2a" + (8).to_bytes(4, "big") + (1).to_bytes(2, "big")
            + (0x0112).to_bytes(2, "big") + (3).to_bytes(2, "big") + (1).to_bytes(4, "big")
            + orientation.to_bytes(2, "big") + b"\x00\x00" + (0).to_bytes(4, "big"))
    body = b"Exif\x00\x00" + tiff
    app1 = b"\xff\xe1" + (len(body) + 2).to_bytes(2, "big") + body
    data = buf.tobytes()
    return data[:2] + app1 + data[2:]


def test_uploaded_bytes_honour_the_exif_orientation():
    """A phone stores a portrait photo as a landscape sensor image plus 'rotate 90° clockwise'
    (orientation 6): the decoded picture must be the portrait one."""
    image = np.zeros((120, 200, 3), np.uint8)
    image[:, :40] = (0, 0, 255)  # red along the stored image's left edge
    upright = decode_image(_exif_jpeg(image, 6))
    assert upright.shape[:2] == (200, 120)
    top = upright[:30].reshape(-1, 3).mean(axis=0)  # stored left edge → top after the turn
    assert top[2] > 150 and top[0] < 80, top
    assert decode_image(_exif_jpeg(image, 1)).shape[:2] == (120, 200)


def test_one_unidentifiable_ball_is_a_warning_not_a_refusal(monkeypatch):
    """A ball painted in no ball's colours (the yellow 1 made blue-grey: its best number costs
    some 38, over a limit lowered to 10 for the test) is numbered with a warning; the photo's
    other balls are kept."""
    import vision.pipeline
    from vision.synthetic import render

    truth = np.full((16, 2), np.nan)
    for n, xy in zip([0, 1, 8, 9], [(0.4, 0.3), (0.9, 0.5), (1.3, 0.4), (0.7, 0.7)],
                     strict=True):
        truth[n] = xy
    params = Params()
    image = render(truth, params, 60, -90, "green", 3, 1600, 1200)
    found = detect(image, params)
    fit = found.fits[int(np.flatnonzero(found.numbers == 1)[0])]
    disc = np.zeros(image.shape[:2], np.uint8)
    cv2.circle(disc, tuple(np.round(fit.pixel).astype(int)), int(1.1 * fit.radius_px), 1, -1)
    image[disc > 0] = image[disc > 0][:, [1, 0, 2]]  # the yellow ball turned blue-grey, shaded
    monkeypatch.setattr(vision.pipeline, "UNIDENTIFIABLE_COST", 10.0)
    found = detect(image, params)
    assert (~np.isnan(found.balls[:, 0])).sum() == 4
    assert any("matches no ball's colours" in w for w in found.warnings), found.warnings


@needs_photos
def test_a_rail_of_the_cloths_colour_under_a_coloured_light_is_not_the_cloth():
    """``rin_green_overhead_bluelight``: under a blue light the right rail takes the cloth's
    colour and the cloth's region runs over it, while the long rails' cushions, lit unlike the
    cloth, stop it at their noses (the outline 2.18:1 against the table's 1.89:1, the right
    corners 4.8 % of the diagonal off). The seams beside them are straight edges parallel to the
    far rails: the outline is taken there (vision.inner_rail), of the table's shape (1.5 %)."""
    name = "rin_green_overhead_bluelight.jpg"
    label = LABELS[name]
    view = find_table(decode_image((PHOTOS / name).read_bytes()), label.params(Params()))
    assert _corner_error(view.corners, label) <= CORNER_TOLERANCE
    assert not any("configured one" in w for w in view.warnings)


def test_table_presets_and_the_aspect_warning():
    from vision.synthetic import render
    from vision.table import find_table

    nine = with_preset(Params(), "9ft")
    assert (nine.table.length, nine.table.width) == pytest.approx(PRESETS["9ft"][:2])
    with pytest.raises(BadInput, match="preset"):
        with_preset(Params(), "12ft")
    image = render(np.full((16, 2), np.nan), nine, 88, -90, "blue", 2, 1600, 1200)
    assert not find_table(image, nine).warnings
    squat = Params().with_values({"table": {"length": 1.6, "width": 1.2}})
    assert any("configured" in w for w in find_table(image, squat).warnings)


def test_the_table_preset_parameter():
    nine = Params().with_values({"table": {"preset": "9 FT"}})
    assert (nine.table.length, nine.table.width, nine.ball.radius) == pytest.approx(PRESETS["9ft"])
    assert nine.table.preset == "9ft"
    # keys given beside the preset win; the environment works as for any key
    own = Params().with_values({"table": {"preset": "7ft", "length": 2.0}})
    assert own.table.length == 2.0 and own.table.width == pytest.approx(PRESETS["7ft"][1])
    env = Params.load(env={"POOLBOT_TABLE_PRESET": "8ft"})
    assert env.table.length == pytest.approx(PRESETS["8ft"][0])
    with pytest.raises(BadInput, match="preset") as exc:
        Params().with_values({"table": {"preset": "10ft"}})
    assert "7ft, 8ft, 9ft" in exc.value.hint
    assert Params().table.length != PRESETS["9ft"][0]  # no preset: the defaults


def test_totals_of_the_real_bench_rows():
    rows = [{"labelled": 4, "found": 4, "matched": 4, "matched_required": 4, "table_found": True,
             "cue": [1, 1], "eight": [0, 1], "kind": [2, 2], "number": [1, 2],
             "errors_mm": [1.0, 2.0, 3.0, 4.0], "seconds": 1.0},
            {"labelled": 2, "found": 0, "matched": 0, "table_found": False, "refused": "no_table",
             "cue": [0, 0], "eight": [0, 0], "kind": [0, 0], "number": [0, 0], "errors_mm": [],
             "seconds": 1.0}]
    t = totals(rows)
    assert t["table_found"] == 0.5 and t["recall"] == pytest.approx(4 / 6)
    assert t["precision"] == 1.0 and t["eight"] == 0.0 and t["number"] == 0.5
    assert t["median_mm"] == 2.5 and t["refused"] == 1


def test_cushions_keep_the_cloths_saturation_a_tinted_rail_does_not():
    """The hue region joined to the cloth (vision.table): a shaded cushion (the cloth's hue and
    saturation, darker) is the cloth's, a rail tinted the cloth's hue under a coloured light
    (its saturation 0.4 of the cloth's) is not."""
    from vision.table import CLOTH_SATURATION, _cloth_hued

    hsv = np.zeros((3, 10, 3), np.uint8)
    hsv[0] = (80, 175, 200)  # the cloth
    hsv[1] = (80, 170, 90)  # a cushion in shadow
    hsv[2] = (82, 70, 110)  # the tinted rail
    assert 70 < CLOTH_SATURATION * 175 < 170
    where = np.zeros((3, 10), bool)
    where[0] = True
    got = _cloth_hued(hsv, 80.0, where)
    assert got[0].all() and got[1].all() and not got[2].any()


@needs_photos
def test_a_ball_of_another_size_than_the_rest_is_found():
    """``gg_lightblue_uk_overhead``: the English set's cue ball is smaller than its object
    balls (its edges lie 2-5 px inside the predicted 25 px outline): the blob no fitted ball
    explains is fitted again with its size free."""
    from vision.bench_real import MATCH_RADII

    name = "gg_lightblue_uk_overhead.png"
    label = LABELS[name]
    image = decode_image((PHOTOS / name).read_bytes())
    with pytest.raises(IdentificationRefused) as exc:
        detect(image, label.params(Params()))
    cue = next(b for b in label.balls if b.kind == "cue")
    found = exc.value.located.pixels()
    assert np.linalg.norm(found - cue.px, axis=1).min() <= MATCH_RADII * cue.r


@needs_photos
def test_no_ball_on_a_cushions_shadow_and_the_eight_is_the_eight():
    """``kento_navy_corner_oblique``: the dark band at the far cushion's foot is no ball (a
    circle fitted on it finds an edge on under half its rays: the outline is not closed), so
    it no longer takes the 8 from the real eight; the 5 against the cut rail, whose centre the
    placed frame puts most of a radius past the cushion line, is a ball against the cushion.
    Every ball found is a labelled one, and every labelled ball is found."""
    name = "kento_navy_corner_oblique.jpg"
    label = LABELS[name]
    det = detect(decode_image((PHOTOS / name).read_bytes()), label.params(Params()))
    lab_px = np.array([b.px for b in label.balls])
    rows, cols = match(lab_px, np.array([b.r for b in label.balls]), det.pixels())
    assert len(cols) == len(det.fits) == len(label.balls)
    eight = next(i for i, b in enumerate(label.balls) if b.kind == "eight")
    assert det.numbers[cols[list(rows).index(eight)]] == 8


@needs_photos
def test_no_ball_in_the_shadow_at_a_cushions_foot():
    """``kkoch_tan_fixedcam``: the shadow at the far cushion's foot beside the side pocket is
    the cloth darkened, with no highlight and no paint of its own: no ball. The small eight,
    as dark against the light cloth and without a highlight either, is still found."""
    name = "kkoch_tan_fixedcam.jpg"
    label = LABELS[name]
    det = detect(decode_image((PHOTOS / name).read_bytes()), label.params(Params()))
    rows, cols = _matched(label, det.pixels())
    assert len(cols) == len(det.fits) == len(label.balls)
    assert any(label.balls[r].kind == "eight" for r in rows)


@needs_photos
def test_no_ball_in_a_pockets_hole_or_a_cushions_tinted_shadow():
    """``dapeef_red_oblique`` (held out): the hole of a pocket and a cushion's shadow, each the
    red cloth darkened under another light (0.09-0.10 off its chromaticity) and without a
    highlight, lie at the table's edge: no balls (``balls.EDGE_CHROMA``). Every labelled ball
    is still found, and nothing else."""
    name = "dapeef_red_oblique.jpg"
    label = LABELS[name]
    det = detect(decode_image((PHOTOS / name).read_bytes()), label.params(Params()))
    rows, cols = _matched(label, det.pixels())
    assert len(cols) == len(det.fits) == len(label.balls)


@needs_photos
def test_a_ball_against_a_cushion_beside_its_shaded_nose_is_found():
    """``gg_lightblue_uk_overhead``: the red against the far cushion (blurred, its centre a
    third of a radius past the frame's cushion line, the cushion's shaded nose behind it) is a
    whole outline: clamped onto the line without the clamp check, the nose counted as the
    cloth around it. Every labelled ball is found, and nothing else."""
    name = "gg_lightblue_uk_overhead.png"
    label = LABELS[name]
    with pytest.raises(IdentificationRefused) as exc:  # an English set: found, not numbered
        detect(decode_image((PHOTOS / name).read_bytes()), label.params(Params()))
    found = exc.value.located.pixels()
    rows, cols = _matched(label, found)
    assert len(cols) == len(found) == len(label.balls)


@needs_photos
def test_a_cut_tables_balls_are_found_where_its_tilt_is_off():
    """``kento_navy_steep_closeup``: two rails in view, the table's ends cut by the photo's
    left and right edges. The pose placed from that outline predicts the balls 1.14-1.77 times
    too small, more at the near edge, so no one size fits them: the balls found first measure
    the size field over the photo (:class:`vision.balls.SizeField`), and the search run with
    it finds every ball. The outline's sides along the photo's border are no rails
    (``border_sides``): the 12 near the left edge, 1.8 R past that side's cushion line, is on
    the table, clamped onto the line, and no aspect is judged from the photo's width. Before:
    8 of the 11 balls the frame does not cut, and two fits in a pocket."""
    name = "kento_navy_steep_closeup.jpg"
    label = LABELS[name]
    params = label.params(Params())
    image = decode_image((PHOTOS / name).read_bytes())
    assert find_table(image, params).border_sides == (1, 3)
    det = detect(image, params)
    rows, cols = _matched(label, det.pixels())
    required = {i for i, b in enumerate(label.balls) if not b.partial}
    assert required <= set(rows)
    assert len(cols) == len(det.fits)  # no false find
    assert len({round(f.scale, 3) for f in det.fits}) > 1  # sizes vary over the photo
    assert not any("configured" in w for w in det.warnings)
    assert any("cuts the table" in w for w in det.warnings)


@needs_photos
def test_more_than_16_shapes_the_circles_on_a_persons_hand_are_left_out():
    """``rin_green_overhead_bluelight``: a person's arm and hand over the table fit circles too
    (19 ball-like shapes), two of them better supported than the purple 4 on the dark cloth.
    Those on the hand have little cloth around them or are part of the hand and arm spilling
    past their outline (``balls.most_ball_like``): the 16 kept are the 16 labelled balls."""
    name = "rin_green_overhead_bluelight.jpg"
    label = LABELS[name]
    det = detect(decode_image((PHOTOS / name).read_bytes()), label.params(Params()))
    rows, cols = _matched(label, det.pixels())
    assert len(cols) == len(det.fits) == len(label.balls) == 16
    assert any("least ball-like" in w for w in det.warnings)
