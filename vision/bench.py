"""``poolbot bench vision``: accuracy and speed of the vision stage.

Part 1, rendered photos: seeded random layouts (a share of balls touching another) photographed
by the synthetic camera over elevations 35–90°, azimuths around the default side, four cloth
colours, varied light and colour casts, at 4032×3024; each is detected and compared with the
truth. Figures: centre error (median, 95th percentile, mm, over balls found), recall and
precision (a detection within 10 mm of a true ball), identification (16-way, and by kind: cue /
eight / solid / stripe, over matched balls), the share of photos whose whole state is right
(every ball found, numbered right, within 10 mm, nothing extra), time per photo.

Part 2, real broadcast frames (``--frames``, default ``../shared/data/broadcast-frames`` from the
repository, or ``$POOLBOT_FRAMES``): recall, precision and category accuracy of
:mod:`vision.image_space` against the labelled boxes. The category accuracy that counts is held
out: each clip scored at the model setting best on the other nine. The frames are never copied
into the repo.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np

from physics.jsonable import plain

TARGETS = {
    "median_mm": 2.0, "p95_mm": 5.0, "recall": 0.99, "precision": 0.99, "id_16": 0.98,
    "whole_state": 0.90, "seconds_per_photo": 0.5,
    "frames_recall": 0.95, "frames_category": 0.90,
}
MATCH_MM = 10.0
CLOTH_CYCLE = ["green", "blue", "teal", "red"]


def register(parser) -> None:
    parser.add_argument("--photos", type=int, default=40, help="rendered photos (default 40)")
    parser.add_argument("--width", type=int, default=4032)
    parser.add_argument("--height", type=int, default=3024)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--frames", help="folder of the broadcast frames")
    parser.add_argument("--real", action="store_true",
                        help="score detect on the labelled real photos instead (vision/bench_real)")
    parser.add_argument("--real-photos", metavar="DIR",
                        help="folder of the real photos (default ../shared/data/real-photos)")
    parser.add_argument("--labels", metavar="JSON", help="label file (default vision/data)")


def shared_data(folder: str, env: str) -> Path:
    """``$env`` if set, else ``shared/data/<folder>`` beside the checkout (or a worktree's)."""
    if os.environ.get(env):
        return Path(os.environ[env])
    repo = Path(__file__).resolve().parent.parent
    for up in (repo.parent, repo.parent.parent):
        if (up / "shared" / "data" / folder).is_dir():
            return up / "shared" / "data" / folder
    return repo.parent / "shared" / "data" / folder


def default_frames() -> Path:
    return shared_data("broadcast-frames", "POOLBOT_FRAMES")


def kind(n: int) -> str:
    return "cue" if n == 0 else "eight" if n == 8 else "solid" if n < 8 else "stripe"


def rendered(params, photos: int, width: int, height: int, seed: int) -> dict:
    from scipy.optimize import linear_sum_assignment

    from physics.errors import BadInput
    from physics.layouts import crowded_layout
    from vision.pipeline import detect
    from vision.synthetic import render

    rng = np.random.default_rng(seed)
    errors, times, cpu = [], [], []
    n_true = n_found = n_match = id_ok = kind_ok = whole = failed = 0
    for i in range(photos):
        count = int(rng.integers(6, 17))
        truth = crowded_layout(params, rng, count)
        elevation = float(rng.uniform(35, 90))
        azimuth = float(-90 + rng.uniform(-35, 35))
        image = render(truth, params, elevation, azimuth, CLOTH_CYCLE[i % 4], seed + i, width,
                       height, light=float(rng.uniform(0.75, 1.2)), tint=0.06,
                       noise=float(rng.uniform(1.5, 4)), jpeg_quality=int(rng.integers(80, 96)),
                       cue_stick=bool(rng.random() < 0.2))
        present = np.flatnonzero(~np.isnan(truth[:, 0]))
        n_true += len(present)
        t0, c0 = time.perf_counter(), time.process_time()
        try:
            found = detect(image, params)
        except BadInput:
            failed += 1
            found = None
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
        if found is None:
            continue
        det = np.array([f.xy for f in found.fits])
        nums = np.asarray(found.numbers)
        n_found += len(det)
        D = np.linalg.norm(truth[present][:, None] - det[None], axis=-1) * 1000
        rows, cols = linear_sum_assignment(D)
        good = D[rows, cols] < MATCH_MM
        n_match += int(good.sum())
        errors += list(D[rows, cols][good])
        ids_right = 0
        for r, c in zip(rows[good], cols[good], strict=True):
            ids_right += int(nums[c] == present[r])
            kind_ok += int(kind(int(nums[c])) == kind(int(present[r])))
        id_ok += ids_right
        if good.sum() == len(present) == len(det) and ids_right == len(present):
            whole += 1
    e = np.array(errors) if errors else np.array([np.nan])
    return {
        "photos": photos, "size": f"{width}x{height}", "failed_photos": failed,
        "median_mm": float(np.median(e)), "p95_mm": float(np.percentile(e, 95)),
        "recall": n_match / max(n_true, 1), "precision": n_match / max(n_found, 1),
        "id_16": id_ok / max(n_match, 1), "id_kind": kind_ok / max(n_match, 1),
        "whole_state": whole / max(photos, 1),
        "seconds_per_photo": float(np.median(times)) if times else float("nan"),
        "seconds_per_photo_max": float(np.max(times)) if times else float("nan"),
        "cpu_seconds_per_photo": float(np.median(cpu)) if cpu else float("nan"),
        "load_average": os.getloadavg()[0],
    }


def frames(folder: Path) -> dict:
    from vision.image_space import evaluate_frames

    return evaluate_frames(folder)


def main(args) -> int:
    from physics.params import Params

    params = Params.from_args(args)
    if getattr(args, "real", False):
        return _real(args, params)
    out = {"rendered": rendered(params, args.photos, args.width, args.height, args.seed)}
    folder = Path(args.frames) if args.frames else default_frames()
    if folder.is_dir():
        out["frames"] = frames(folder)
    else:
        out["frames"] = {"missing": str(folder)}
    if args.json:
        print(json.dumps(out))
        return 0
    r = out["rendered"]
    print(f"vision bench — rendered photos: {r['photos']} at {r['size']}, elevations 35-90°, "
          f"cloths {'/'.join(CLOTH_CYCLE)} ({r['failed_photos']} raised BadInput)")
    rows = [
        ("centre error median", f"{r['median_mm']:.2f} mm", f"<= {TARGETS['median_mm']} mm",
         r["median_mm"] <= TARGETS["median_mm"]),
        ("centre error 95th pct", f"{r['p95_mm']:.2f} mm", f"<= {TARGETS['p95_mm']} mm",
         r["p95_mm"] <= TARGETS["p95_mm"]),
        ("recall", f"{r['recall']:.1%}", ">= 99%", r["recall"] >= TARGETS["recall"]),
        ("precision", f"{r['precision']:.1%}", ">= 99%", r["precision"] >= TARGETS["precision"]),
        ("identification 16-way", f"{r['id_16']:.1%}", ">= 98%", r["id_16"] >= TARGETS["id_16"]),
        ("identification cue/eight/solid/stripe", f"{r['id_kind']:.1%}", "", None),
        ("whole state right", f"{r['whole_state']:.1%}", ">= 90%",
         r["whole_state"] >= TARGETS["whole_state"]),
        ("time per photo (median)", f"{r['seconds_per_photo']:.3f} s", "<= 0.5 s",
         r["seconds_per_photo"] <= TARGETS["seconds_per_photo"]),
        ("time per photo (max)", f"{r['seconds_per_photo_max']:.3f} s", "", None),
        ("CPU time per photo (median, all threads)", f"{r['cpu_seconds_per_photo']:.3f} s", "",
         None),
        ("machine load average during the run", f"{r['load_average']:.1f}", "", None),
    ]
    f = out["frames"]
    if "missing" in f:
        print(f"real frames: MISSING — no folder {f['missing']} (set --frames or $POOLBOT_FRAMES)")
    else:
        rows += [
            (f"real frames ({f['frames']}, {f['labels']} balls) recall", f"{f['recall']:.1%}",
             ">= 95%", f["recall"] >= TARGETS["frames_recall"]),
            ("real frames precision", f"{f['precision']:.1%}", "", None),
            ("real frames category, held out (1 clip out)", f"{f['category_held_out']:.1%}",
             ">= 90%", f["category_held_out"] >= TARGETS["frames_category"]),
            ("real frames category, held out (1 match out)", f"{f['category_game_out']:.1%}",
             "", None),
            ("real frames category at the default setting", f"{f['category']:.1%}",
             "(setting chosen on all frames)", None),
        ]
        for cat, row in f.get("confusion", {}).items():
            n = sum(row.values())
            wrong = ", ".join(f"{k} {v}" for k, v in sorted(row.items()) if k != cat)
            rows.append((f"  real {cat}: right (called instead)",
                         f"{row.get(cat, 0)}/{n}", f"({wrong or 'none'})", None))
    for name, value, target, ok in rows:
        mark = "" if ok is None else ("  met" if ok else "  NOT met")
        print(f"  {name:<44} {value:>10}  {target:<10}{mark}")
    return 0


def _real(args, params) -> int:
    from vision import bench_real

    folder = Path(args.real_photos) if args.real_photos else bench_real.default_photos()
    if not folder.is_dir():
        from physics.errors import BadInput

        raise BadInput(f"no folder of real photos at {folder}",
                       hint="give --real-photos DIR or set $POOLBOT_REAL_PHOTOS")
    out = bench_real.run(params, folder, args.labels)
    if args.json:
        print(json.dumps(plain(out)))
    else:
        bench_real.print_report(out)
    return 0
