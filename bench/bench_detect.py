"""Benchmark of the SWP detector on rendered stereo pairs with exact ground truth.

Every scene under config/scenes/ (every seam shape, both materials), several cases each: the
default view and jittered capture poses (+-20 mm, +-3 deg), with varied noise and blur. For
each image: found or not, the 2D SWP error of the final (sub-pixel) result, of the coarse step
(paper section 3.1, the initial SWP) and of the paper's pixel-level corner midpoint, the
confidence, and the time per stage. Runs OpenCV on one thread (the target is one core).

Timing: each image is detected REPEATS more times and the best run (least disturbed by the
other processes on this shared machine) gives the stage times; the median over images is printed.

A case is *qualified* (the paper's "experimental conditions qualified: no occlusion and light
reflection") when the SWP is inside the image, not occluded (truth) and not in a saturated
highlight (more than 5 % of the pixels within 6 px of the true SWP at >= 250). A *confident
wrong answer* is a result reported ok whose error exceeds 1 px. Columns: found % of the qualified
images; final 2D error median / p95 and the median |dx| (along the baseline, what depth needs);
the coarse step's (initial SWP) and the paper's pixel-level corner midpoint's median errors; the
EWP's median error; how many found results came from the grey (SUSAN) branch; confident wrong
answers; the median 3D error (mm, left camera frame) of pairs found in both images.

    .venv/bin/python bench/bench_detect.py [--cases-per-scene N] [--scenes a,b] [--cache DIR]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
import zlib
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from dataclasses import replace  # noqa: E402

from swpd.config import VisionSettings  # noqa: E402
from swpd.geometry import Pose  # noqa: E402
from swpd.stereo import calibration  # noqa: E402
from swpd.vision import swp as vswp  # noqa: E402

REGULAR = {"line"}
REPEATS = 3
WRONG_PX = 1.0


def _cases(scene, calib, n: int):
    from swpd.sim import scene as sc

    base = sc.default_capture_pose(scene, calib)
    # zlib.crc32, not hash(): str hashes are salted per process, the cases must not change per run
    rng = np.random.default_rng(zlib.crc32(scene.name.encode()))
    for i in range(n):
        if i == 0:
            pose, knobs = base, {}
        else:
            d = rng.uniform(-1, 1, 6) * [20, 20, 20, 3, 3, 3]
            pose = Pose(base.x + d[0], base.y + d[1], base.z + d[2], base.rx + d[3], base.ry + d[4], base.rz + d[5])
            knobs = {"noise_sigma": float(rng.choice([1.0, 1.5, 3.0, 4.0])), "blur_sigma": float(rng.uniform(0.4, 1.0))}
        yield i, pose, knobs


def _render(scene, calib, pose, seed, knobs, cache: Path | None):
    from swpd.sim import render

    if cache is not None:
        key = cache / f"{scene.name}-{seed}"
        if (key.with_suffix(".npz")).exists():
            z = np.load(key.with_suffix(".npz"), allow_pickle=True)
            return z["left"], z["right"], z["truth"].item()
    r = render.render_pair(scene, calib, pose, seed=seed, knobs=knobs)
    if cache is not None:
        cache.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(key.with_suffix(".npz"), left=r.left, right=r.right, truth=np.array(r.truth, dtype=object))
    return r.left, r.right, r.truth


def _pct(v, q):
    return float(np.percentile(v, q)) if len(v) else float("nan")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases-per-scene", type=int, default=8)
    ap.add_argument("--scenes", help="comma-separated scene names (default: all)")
    ap.add_argument("--cache", help="folder to keep rendered pairs between runs")
    ap.add_argument("--verbose", action="store_true")
    ap.add_argument("--no-joint-hint", action="store_true",
                    help="detect lap and tee scenes with vision.joint auto, not the scene's joint type")
    args = ap.parse_args(argv)
    cv2.setNumThreads(1)
    try:
        from swpd.sim import scene as sc
    except ImportError:
        print("the renderer (swpd.sim.scene/render) is not there yet")
        return 1
    calib = calibration.load(ROOT / "config" / "calibration.example.yaml")
    names = args.scenes.split(",") if args.scenes else sc.available_scenes()
    S0 = VisionSettings()
    cache = Path(args.cache) if args.cache else None
    rows = []
    auto_rows = []  # lap / tee pairs detected without the joint hint (vision.joint auto)
    for name in names:
        scene = sc.load_scene(name)
        # as an integrator configures the cell: vision.joint names a lap or tee workpiece
        hinted = scene.workpiece.joint in ("lap", "tee") and not args.no_joint_hint
        S = replace(S0, joint=scene.workpiece.joint) if hinted else S0
        for i, pose, knobs in _cases(scene, calib, args.cases_per_scene):
            left, right, truth = _render(scene, calib, pose, i, knobs, cache)
            if hinted:
                for side, det in zip(("left", "right"), vswp.detect_pair(left, right, S0, calib)):
                    e = None if det.swp_px is None else float(np.linalg.norm(np.subtract(det.swp_px, truth["swp_px"][side])))
                    auto_rows.append((scene.workpiece.joint, det.ok, e))
            t0 = time.perf_counter()
            an_l = vswp.analyse(left, S)
            an_r = vswp.analyse(right, S)
            dl, dr = an_l.detection, an_r.detection
            # timing: best of REPEATS runs per image (the machine is shared; the best run is the
            # one least disturbed by other processes), CPU time of this thread
            for det, img in ((dl, left), (dr, right)):
                best = None
                for _ in range(REPEATS):
                    c0 = time.thread_time()
                    d2 = vswp.detect_swp(img, S)
                    cpu = (time.thread_time() - c0) * 1e3
                    if best is None or cpu < best[0]:
                        best = (cpu, dict(d2.timings_ms))
                det.timings_ms = {**best[1], "cpu": best[0]}
            # the results are the pair's (what the daemon calls): the closed-seam rule and the
            # joint-type veto need both images
            tl, tr_ = dl.timings_ms, dr.timings_ms
            dl, dr = vswp.detect_pair(left, right, S, calib)
            dl.timings_ms, dr.timings_ms = {**dl.timings_ms, **tl}, {**dr.timings_ms, **tr_}
            pair_ms = (time.perf_counter() - t0) * 1e3
            err3d = None
            if dl.ok and dr.ok:
                try:
                    from swpd.stereo import triangulate

                    tri = triangulate.triangulate(calib, dl.swp_px, dr.swp_px)
                    err3d = float(np.linalg.norm(tri.point_mm - np.asarray(truth["swp_camera_mm"])))
                except ImportError:
                    pass
            for side, det, img in (("left", dl, left), ("right", dr, right)):
                t = np.array(truth["swp_px"][side], float)
                inside = truth["swp_in_image"][side]
                occl = truth.get("swp_occluded", {}).get(side, False)
                ti = np.round(t).astype(int)
                y0, y1 = max(0, ti[1] - 6), max(0, ti[1] + 7)
                x0, x1 = max(0, ti[0] - 6), max(0, ti[0] + 7)
                patch = img[y0:y1, x0:x1]
                sat = float(np.mean(patch >= 250)) if patch.size else 0.0
                qualified = bool(inside and not occl and sat <= 0.05)
                err = float(np.linalg.norm(np.subtract(det.swp_px, t))) if det.swp_px is not None else None
                errx = abs(det.swp_px[0] - t[0]) if det.swp_px is not None else None
                coarse = float(np.linalg.norm(np.subtract(det.initial_px, t))) if det.initial_px is not None else None
                pixel = float(np.linalg.norm(np.subtract(det.pixel_swp_px, t))) if det.pixel_swp_px is not None else None
                ewp_err = None
                if det.ewp_px is not None and truth.get("ewp_px"):
                    ewp_err = float(np.linalg.norm(np.subtract(det.ewp_px, truth["ewp_px"][side])))
                rows.append(dict(scene=name, case=i, side=side, shape=truth["seam_type"], material=truth["material"],
                                 joint=truth.get("joint", "?"),
                                 qualified=qualified, occluded=occl, sat=sat, ok=det.ok, err=err, errx=errx,
                                 coarse=coarse, pixel=pixel, ewp=ewp_err, conf=det.confidence, source=det.source,
                                 reason=det.reason, timings=dict(det.timings_ms), pair_ms=pair_ms,
                                 err3d=err3d if side == "left" else None))
                if args.verbose:
                    print(f"{name:24s} {i:2d} {side:5s} q={qualified:d} ok={det.ok:d} err={err if err is None else round(err, 3)} "
                          f"coarse={coarse if coarse is None else round(coarse, 2)} conf={det.confidence:.2f} {det.source} {det.reason}")
    _report(rows)
    if auto_rows:
        print()
        print("Lap and tee scenes above ran with vision.joint set to the scene's joint (the crevice located beside the step face); "
              "the same images with vision.joint auto:")
        for joint in sorted({r[0] for r in auto_rows}):
            rs = [r for r in auto_rows if r[0] == joint]
            ok = [r for r in rs if r[1]]
            wrong = sum(1 for r in ok if r[2] is None or r[2] > WRONG_PX)
            print(f"  {joint:5s} {len(rs)} images: found {len(ok)}, confident wrong (> {WRONG_PX} px) {wrong}")
    return 0


def _fmt(v, nd=3):
    return "-" if v is None or (isinstance(v, float) and np.isnan(v)) else f"{v:.{nd}f}"


def _report(rows):
    print()
    print(f"SWP detection on {len(rows)} rendered images ({len(rows) // 2} stereo pairs), one OpenCV thread")
    print()
    hdr = f"{'scene':26s} {'imgs':>4s} {'qual':>4s} {'found%':>6s} {'med px':>7s} {'p95 px':>7s} {'med |dx|':>8s} {'coarse':>7s} {'pixel':>7s} {'EWP med':>7s} {'grey':>4s} {'wrong':>5s} {'3D mm':>6s}"
    print(hdr)
    print("-" * len(hdr))
    groups = {}
    for r in rows:
        groups.setdefault(r["scene"], []).append(r)
    for name, rs in list(groups.items()) + [("ALL", rows)]:
        q = [r for r in rs if r["qualified"]]
        found = [r for r in q if r["ok"]]
        errs = [r["err"] for r in found]
        errx = [r["errx"] for r in found]
        co = [r["coarse"] for r in found if r["coarse"] is not None]
        px = [r["pixel"] for r in found if r["pixel"] is not None]
        ew = [r["ewp"] for r in rs if r["ewp"] is not None]
        wrong = sum(1 for r in rs if r["ok"] and (r["err"] is None or r["err"] > WRONG_PX))
        grey = sum(1 for r in found if r["source"] == "grey")
        if name == "ALL":
            print("-" * len(hdr))
        print(f"{name:26s} {len(rs):4d} {len(q):4d} {100 * len(found) / max(len(q), 1):6.1f} {_fmt(_pct(errs, 50)):>7s} "
              f"{_fmt(_pct(errs, 95)):>7s} {_fmt(_pct(errx, 50)):>8s} {_fmt(_pct(co, 50), 2):>7s} {_fmt(_pct(px, 50), 2):>7s} "
              f"{_fmt(_pct(ew, 50), 2):>7s} {grey:4d} {wrong:5d} {_fmt(_pct([r['err3d'] for r in rs if r['err3d'] is not None], 50), 2):>6s}")
    print()
    print("By joint type (qualified images): found %, final error median / p95 px, confident wrong")
    for joint in sorted({r["joint"] for r in rows}):
        q = [r for r in rows if r["qualified"] and r["joint"] == joint]
        f = [r for r in q if r["ok"]]
        e = [r["err"] for r in f]
        wrong = sum(1 for r in rows if r["joint"] == joint and r["ok"] and (r["err"] is None or r["err"] > WRONG_PX))
        print(f"  {joint:10s} n={len(q):3d}  found {100 * len(f) / max(len(q), 1):5.1f} %  "
              f"error {_fmt(_pct(e, 50))} / {_fmt(_pct(e, 95))}  wrong {wrong}")
    print()
    print("Coarse step (paper 3.1, initial SWP) vs final, median / p95 px, qualified and found, butt and V-groove joints:")
    butt = {"butt", "v-groove"}
    for label, sel in (("regular (line)", lambda r: r["shape"] in REGULAR and r["joint"] in butt),
                       ("irregular (curves)", lambda r: r["shape"] not in REGULAR and r["joint"] in butt)):
        f = [r for r in rows if r["qualified"] and r["ok"] and sel(r)]
        co = [r["coarse"] for r in f if r["coarse"] is not None]
        print(f"  {label:20s} n={len(f):3d}  coarse {_fmt(_pct(co, 50), 2)} / {_fmt(_pct(co, 95), 2)}   "
              f"paper fine (pixel corners) {_fmt(_pct([r['pixel'] for r in f if r['pixel'] is not None], 50), 2)}   "
              f"final {_fmt(_pct([r['err'] for r in f], 50))} / {_fmt(_pct([r['err'] for r in f], 95))}")
    print()
    nq = [r for r in rows if not r["qualified"]]
    print(f"Not qualified (occluded / reflective / outside): {len(nq)} images; "
          f"found with error <= {WRONG_PX} px: {sum(1 for r in nq if r['ok'] and r['err'] is not None and r['err'] <= WRONG_PX)}, "
          f"refused: {sum(1 for r in nq if not r['ok'])}, confident wrong: {sum(1 for r in nq if r['ok'] and (r['err'] is None or r['err'] > WRONG_PX))}")
    for r in nq:
        print(f"  {r['scene']} case {r['case']} {r['side']}: ok={r['ok']} conf={r['conf']:.2f} "
              f"err={_fmt(r['err'], 2)} occluded={r['occluded']} sat={r['sat']:.2f} reason={r['reason'] or '-'}")
    miss = [r for r in rows if r["qualified"] and not r["ok"]]
    if miss:
        print(f"Qualified but not found ({len(miss)}):")
        for r in miss:
            print(f"  {r['scene']} case {r['case']} {r['side']}: conf={r['conf']:.2f} err={_fmt(r['err'], 2)} {r['reason']}")
    print()
    stages = sorted({k for r in rows for k in r["timings"]})
    print(f"Time per image, ms: median over all images of the best of {REPEATS} runs ('total' = wall time of the whole "
          "detect_swp, 'cpu' = its CPU time on one thread):")
    print("  " + "  ".join(f"{k}={statistics.median([r['timings'][k] for r in rows if k in r['timings']]):.2f}"
                           f"(n={sum(1 for r in rows if k in r['timings'])})" for k in stages))
    print(f"  p95 total={_pct([r['timings'].get('total', 0.0) for r in rows], 95):.2f}  "
          f"p95 cpu={_pct([r['timings'].get('cpu', 0.0) for r in rows], 95):.2f}")
    print(f"  this machine's speed: {_reference_ms():.2f} ms for a fixed OpenCV + numpy workload (compare "
          "runs on different machines or days by it: shared machines differ 3-4x)")


def _reference_ms() -> float:
    """Median (of 15, best of 3 each) time of a fixed workload like the detector's stages: blur,
    Canny and a black-hat on a 768x576 frame, a 200 x 7 least-squares solve. Shared machines
    differ 3-4x in speed from day to day; the detector's figures are read against this one."""
    rng = np.random.default_rng(0)
    img = (rng.integers(0, 40, (576, 768)) + np.tile(np.linspace(60, 200, 768), (576, 1))).astype(np.uint8)
    se = cv2.getStructuringElement(cv2.MORPH_RECT, (11, 11))
    A, b = rng.normal(size=(200, 7)), rng.normal(size=200)
    times = []
    for _ in range(15):
        best = float("inf")
        for _ in range(3):
            t = time.perf_counter()
            g = cv2.GaussianBlur(img, (0, 0), 1.0)
            cv2.Canny(g, 40.0, 100.0, L2gradient=True)
            cv2.morphologyEx(cv2.pyrDown(img), cv2.MORPH_BLACKHAT, se)
            for _ in range(20):
                np.linalg.solve(A.T @ A + np.eye(7), A.T @ b)
            best = min(best, time.perf_counter() - t)
        times.append(best * 1e3)
    return float(statistics.median(times))


if __name__ == "__main__":
    sys.exit(main())
