"""``poolbot bench vision --real``: the pipeline's detect scored on the labelled real photos.

Each photo of ``shared/data/real-photos`` (``--real-photos``, or ``$POOLBOT_REAL_PHOTOS``) that has
a label (:mod:`vision.real_labels`) is read as ``poolbot detect`` reads it (its bytes through
:func:`vision.pipeline.decode_image`) and detected with the parameters of its table (the label's
estimated size, as the user of that table would configure). Nothing here detects: the figures
are those of the pipeline itself.

- *table found*: the detected outline's corners lie within ``CORNER_TOLERANCE`` of the table's
  diagonal from the labelled ones (either end may be corner 0); where no corners are labelled
  (table cut by the frame), every labelled ball lies inside the detected outline and the outline
  is not the whole photo.
- *recall / precision*: detected balls matched one-to-one (Hungarian) to labelled centres within
  ``MATCH_RADII`` of the labelled radius (pixels). A ball the frame cuts is not required (recall)
  but is no false find either.
- *cue, eight, solid/stripe, number*: over matched balls of American sets whose label gives that
  (``kind``, ``id``); English sets are left out (identifying them is refused by design).
- *centre error*: where corners are labelled, the detected and labelled centre pixels, both mapped
  to the plane of the ball centres through the labelled outline (:func:`real_labels.
  outline_homography`), in mm.
- A photo refused (``BadInput``) counts as found nothing, with its reason; one whose identification
  is refused (an English set) still counts its table and balls. A crash is caught and reported.
- *held out*: every figure is printed over all photos, over the photos the detector is tuned on
  and over the held-out ones (the label's ``split``, whole tables: :mod:`vision.real_labels`).
  Targets are judged on all photos and, apart, on the held-out ones.
"""

from __future__ import annotations

import time
import traceback
from pathlib import Path

import numpy as np

from vision.real_labels import SPLITS

CORNER_TOLERANCE = 0.03  # share of the labelled outline's diagonal
MATCH_RADII = 0.6  # a detection within this share of the labelled radius is that ball
TARGETS = {"table_found": 1.0, "recall": 0.97, "precision": 0.98, "cue": 0.95, "eight": 0.95,
           "kind": 0.90, "number": 0.85, "median_mm": 5.0}


def default_photos() -> Path:
    from vision.bench import shared_data

    return shared_data("real-photos", "POOLBOT_REAL_PHOTOS")


def score_photo(label, image, params) -> dict:
    """One photo: what :func:`vision.pipeline.detect` found, scored against ``label``."""
    from physics.errors import BadInput
    from vision.pipeline import IdentificationRefused, detect
    from vision.real_labels import kind_of, outline_homography, pixels_to_table

    p = label.params(params)
    out = {"file": label.file, "english": label.english, "refused": None, "crashed": None,
           "warnings": [], "split": label.split}
    t0 = time.perf_counter()
    found = numbers = None
    try:
        det = detect(image, p)
        found, numbers, corners = det.pixels(), np.asarray(det.numbers), det.corners
        out["warnings"] = list(det.warnings)
    except IdentificationRefused as exc:
        out["refused"] = exc.code
        found, numbers, corners = exc.located.pixels(), None, exc.located.corners
    except BadInput as exc:
        out["refused"] = exc.code
        out["detail"] = exc.detail
        corners = None
    except Exception as exc:  # noqa: BLE001 - the bench reports a crash instead of stopping
        out["crashed"] = f"{type(exc).__name__}: {exc}"
        out["traceback"] = traceback.format_exc(limit=3)
        corners = None
    out["seconds"] = time.perf_counter() - t0
    out["table_found"] = _table_found(label, corners)
    balls = label.balls
    need = np.array([not b.partial for b in balls])
    out["labelled"] = int(need.sum())
    out["found"] = 0 if found is None else len(found)
    out.update(matched=0, cue=[0, 0], eight=[0, 0], kind=[0, 0], number=[0, 0], errors_mm=[])
    if found is None or len(found) == 0:
        return out
    lab_px = np.array([b.px for b in balls])
    lab_r = np.array([b.r for b in balls])
    rows, cols = match(lab_px, lab_r, found)
    out["matched"] = int(len(rows))
    out["matched_required"] = int(need[rows].sum())
    if label.corners is not None and len(rows):
        cam = outline_homography(label, p)
        z = p.ball.radius
        a = pixels_to_table(cam, lab_px[rows], z)
        b = pixels_to_table(cam, found[cols], z)
        out["errors_mm"] = list(np.linalg.norm(a - b, axis=1) * 1000)
    if numbers is None or label.english:
        return out
    for r, c in zip(rows, cols, strict=True):
        truth, n = balls[r], int(numbers[c])
        if truth.kind in ("cue", "eight"):
            out[truth.kind][1] += 1
            out[truth.kind][0] += int(kind_of(n) == truth.kind)
        if truth.kind in ("solid", "stripe"):
            out["kind"][1] += 1
            out["kind"][0] += int(kind_of(n) == truth.kind)
        if truth.id is not None and truth.kind in ("solid", "stripe"):
            out["number"][1] += 1
            out["number"][0] += int(n == truth.id)
    return out


def match(lab_px: np.ndarray, lab_r: np.ndarray, found: np.ndarray):
    """(label rows, detection columns) matched one-to-one, each pair within ``MATCH_RADII`` of
    the labelled radius: the most pairs, then the least total distance (pairs past that reach
    cost more than any within it, so a far pairing never takes a near one's place)."""
    from scipy.optimize import linear_sum_assignment

    D = np.linalg.norm(lab_px[:, None] - found[None], axis=-1)
    reach = np.maximum(MATCH_RADII * lab_r, 2.0)[:, None]
    within = D <= reach
    cost = np.where(within, D, D.max(initial=0.0) * len(D) + 1e3)
    rows, cols = linear_sum_assignment(cost)
    good = within[rows, cols]
    return rows[good], cols[good]


def _table_found(label, corners) -> bool:
    if corners is None:
        return False
    corners = np.asarray(corners, float)
    if label.corners is not None:
        diag = np.linalg.norm(label.corners[2] - label.corners[0])
        best = min(np.linalg.norm(np.roll(corners, -k, axis=0) - label.corners, axis=1).max()
                   for k in range(4))
        return bool(best <= CORNER_TOLERANCE * diag)
    import cv2

    area = abs(cv2.contourArea(corners.astype(np.float32)))
    if area >= 0.9 * label.width * label.height:
        return False
    poly = corners.astype(np.float32).reshape(-1, 1, 2)
    return all(cv2.pointPolygonTest(poly, (float(b.px[0]), float(b.px[1])), False) >= 0
               for b in label.balls if not b.partial)


def run(params, folder: Path | None = None, labels_path=None, progress=None) -> dict:
    """Every labelled photo found in ``folder``, scored; the totals and each photo's row."""
    from vision.pipeline import decode_image
    from vision.real_labels import load

    folder = Path(folder) if folder else default_photos()
    labels = load(labels_path)
    rows = []
    missing = []
    for name, label in sorted(labels.items()):
        path = folder / name
        if not path.is_file():
            missing.append(name)
            continue
        image = decode_image(path.read_bytes(), params.camera.max_image_pixels)
        if image.shape[:2] != (label.height, label.width):
            rows.append({"file": name, "split": label.split,
                         "crashed": f"size {image.shape[1]}×{image.shape[0]} is not "
                         f"the labelled {label.width}×{label.height}"})
            continue
        row = score_photo(label, image, params)
        rows.append(row)
        if progress:
            progress(row)
    return {"folder": str(folder), "photos": len(rows), "missing": missing,
            **totals(rows), "rows": rows,
            "splits": {split: {"photos": sum(r.get("split") == split for r in rows),
                               **totals([r for r in rows if r.get("split") == split])}
                       for split in SPLITS}}


def totals(rows: list[dict]) -> dict:
    def share(a, b):
        return a / b if b else float("nan")

    scored = [r for r in rows if "labelled" in r]
    n = len(scored)
    labelled = sum(r["labelled"] for r in scored)
    found = sum(r["found"] for r in scored)
    matched = sum(r["matched"] for r in scored)
    matched_req = sum(r.get("matched_required", 0) for r in scored)
    sums = {k: np.sum([r[k] for r in scored], axis=0) if scored else np.zeros(2)
            for k in ("cue", "eight", "kind", "number")}
    err = np.array([e for r in scored for e in r["errors_mm"]])
    return {
        "table_found": share(sum(r["table_found"] for r in scored), n),
        "refused": sum(bool(r.get("refused")) for r in scored),
        "crashed": sum(bool(r.get("crashed")) for r in rows),
        "labelled_balls": labelled, "found_balls": found,
        "recall": share(matched_req, labelled), "precision": share(matched, found),
        **{k: share(*v) for k, v in sums.items()},
        **{f"{k}_count": [int(v[0]), int(v[1])] for k, v in sums.items()},
        "median_mm": float(np.median(err)) if len(err) else float("nan"),
        "p95_mm": float(np.percentile(err, 95)) if len(err) else float("nan"),
        "errors_counted": int(len(err)),
        "seconds_per_photo": float(np.median([r["seconds"] for r in scored])) if n else 0.0,
    }


def _figures(c: dict) -> list[tuple[str, str, str, bool | None]]:
    """(name, value, target, met) of one set of totals."""
    return [
        ("table found", f"{c['table_found']:.1%}", ">= 100%", c["table_found"] >= 1.0),
        (f"ball recall ({c['labelled_balls']} labelled)", f"{c['recall']:.1%}", ">= 97%",
         c["recall"] >= TARGETS["recall"]),
        (f"ball precision ({c['found_balls']} found)", f"{c['precision']:.1%}", ">= 98%",
         c["precision"] >= TARGETS["precision"]),
        (f"cue ball right ({c['cue_count'][1]})", f"{c['cue']:.1%}", ">= 95%",
         c["cue"] >= TARGETS["cue"]),
        (f"eight ball right ({c['eight_count'][1]})", f"{c['eight']:.1%}", ">= 95%",
         c["eight"] >= TARGETS["eight"]),
        (f"solid/stripe right ({c['kind_count'][1]})", f"{c['kind']:.1%}", ">= 90%",
         c["kind"] >= TARGETS["kind"]),
        (f"number right where legible ({c['number_count'][1]})", f"{c['number']:.1%}", ">= 85%",
         c["number"] >= TARGETS["number"]),
        (f"centre error median ({c['errors_counted']} balls)", f"{c['median_mm']:.1f} mm",
         "<= 5 mm", c["median_mm"] <= TARGETS["median_mm"]),
        ("centre error 95th percentile", f"{c['p95_mm']:.1f} mm", "", None),
        ("time per photo (median)", f"{c['seconds_per_photo']:.2f} s", "", None),
    ]


def print_report(out: dict) -> None:
    print(f"vision bench — real photos: {out['photos']} labelled photos in {out['folder']} "
          f"({out['refused']} refused, {out['crashed']} crashed)")
    if out["missing"]:
        print(f"  missing photos: {', '.join(out['missing'])}")
    tune, held = out["splits"]["tune"], out["splits"]["held-out"]
    heads = f"tune ({tune['photos']})", f"held out ({held['photos']})"
    print(f"  {'':<44} {'all':>10}  {'target':<10}{'':<9}{heads[0]:>12} {heads[1]:>14}")
    for (name, value, target, ok), (_, v_tune, _, _), (_, v_held, _, ok_held) in zip(
            _figures(out), _figures(tune), _figures(held), strict=True):
        mark = "" if ok is None else ("met" if ok else "NOT met")
        held_mark = "" if ok_held is None else (" " if ok_held else "*")
        print(f"  {name:<44} {value:>10}  {target:<10}{mark:<9}{v_tune:>12} "
              f"{v_held:>13}{held_mark}")
    print("  (ball counts are those of all photos; * marks a held-out figure short of its target)")
    print("  per photo: table / balls found of labelled / matched / outcome (H: held out)")
    for r in out["rows"]:
        tag = "H" if r.get("split") == "held-out" else " "
        if "labelled" not in r:
            print(f"  {tag} {r['file']:<34} {r.get('crashed')}")
            continue
        what = (f"crashed: {r['crashed']}" if r.get("crashed")
                else f"refused: {r['refused']}" if r.get("refused") else
                f"{len(r['warnings'])} warnings")
        print(f"  {tag} {r['file']:<34} {'yes' if r['table_found'] else 'NO ':<4} "
              f"{r['found']:>3}/{r['labelled']:<3} {r['matched']:>3}  {what}")
