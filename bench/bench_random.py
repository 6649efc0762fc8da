"""The detector on the random cell family: scenes that look like real cells, exact truth.

Renders COUNT randomised stereo pairs (``swpd.sim.random_scene``: tacks, tabs, staggered ends,
soft edges, defocus, either contrast polarity, hairline gaps, slotted / holed tables, clamps,
rulers, wire, a torch, marks, bright tee webs, 640x480 to 1280x1024 sensors, 400-800 mm) and
runs the current detector on each (``swpd.vision.detect_pair``, default vision settings; with
the workpiece's joint as ``vision.joint`` for lap and tee pairs, as an integrator configures
the cell, unless --no-joint-hint).

Seeds. ``--seeds dev`` (default) uses DEV seeds from 1000: develop and tune on them.
``--seeds test`` uses THE test range (900000 ...; ``random_scene.TEST_SEEDS``). It is never
tuned on: run it to report, and change nothing because of what it shows.

Definitions (a pair is what the daemon uses: it moves only when both images are found):

- *qualified*: the truth's ``qualified`` (the SWP cleanly visible in both images: inside them by
  10 px, not hidden by the torch, a tab, a tack, a clamp or a wire, its seam in view and
  visibly darker than the plate, not saturated). Unqualified pairs should be refused.
- *found*: a qualified pair reported ok in both images with both SWPs within WRONG_PX (5 px)
  of the truth; found % = found / qualified pairs.
- *confident wrong*: a pair reported ok in both images with an image's SWP more than WRONG_PX
  off (a qualified or an unqualified pair): the torch would go to the wrong place, unless the
  daemon's stereo checks (``stereo.max_epipolar_px``, ``max_ray_gap_mm``, as ``swpd detect L R
  --calib`` applies them) stop it; the bench says how many they stop. The detector's rule is
  per image: a stopped pair still counts as confident wrong.
- *loose*: found, but an image more than LOOSE_PX (1 px) off (counted, not failed).
- *images*: one image at a time, as ``swpd detect IMG`` answers: ok images, those within
  LOOSE_PX on qualified pairs, and ok images more than WRONG_PX off (confident wrong in 2D; the
  pair is refused only because the other view is).
- 2D error median / p95: over the images of found pairs; 3D: the triangulated SWP against
  ``swp_camera_mm`` over found pairs.
- *refused-unqualified*: unqualified pairs not reported ok in both images.
- per-knob failures: for every drawn feature (``knob=value``), the qualified pairs that have it,
  how many were not found, how many were confidently wrong.

``--out DIR`` (dev seeds only) writes an annotated PNG of every failure (qualified not found, confident wrong,
an answer on an unqualified pair): left | right, the truth SWP in green, the detection in red
(yellow: reported but not ok), the seed, the reasons. ``--cache DIR`` keeps the renders.

    .venv/bin/python bench/bench_random.py [--seeds dev|test] [--count 60] [--start N] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import time
from collections import defaultdict
from dataclasses import dataclass, field, replace
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from swpd.config import StereoSettings, VisionSettings  # noqa: E402
from swpd.sim import random_scene  # noqa: E402
from swpd.stereo import calibration, triangulate  # noqa: E402
from swpd.vision import detect_pair  # noqa: E402

WRONG_PX = 5.0
#: A pair answered this far (mm) from the true SWP in 3D is a wrong answer whatever its pixel
#: errors (the outside bench's success limit): 5 px are several mm at 800 mm on a 640x480 sensor
WRONG_MM = 5.0
LOOSE_PX = 1.0


@dataclass
class PairResult:
    seed: int
    qualified: bool
    ok: dict                      # {"left": bool, "right": bool}
    err_px: dict                  # side -> error of the reported SWP (None: none reported)
    reasons: dict                 # side -> the detector's reason
    err_mm: float | None
    tags: dict
    unqualified_reasons: list = field(default_factory=list)
    stereo_refusal: str | None = None   # why the daemon's stereo checks refuse the pair (both ok)

    @property
    def answered(self) -> bool:
        return self.ok["left"] and self.ok["right"]

    @property
    def wrong(self) -> bool:
        return self.answered and any(e is None or e > WRONG_PX for e in self.err_px.values())

    @property
    def found(self) -> bool:
        return self.qualified and self.answered and not self.wrong


def _render(cell, cache: Path | None):
    key = cache / f"random-{cell.seed}.npz" if cache is not None else None
    if key is not None and key.exists():
        z = np.load(key, allow_pickle=True)
        truth = z["truth"].item()
        # the images are the seed's; the qualification is today's
        q = random_scene.qualify(cell, truth, {"left": z["left"], "right": z["right"]})
        truth.update(qualified=q.qualified, unqualified_reasons=list(q.reasons), cell=cell.tags)
        return z["left"], z["right"], truth
    r = random_scene.render_cell(cell)
    if key is not None:
        cache.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(key, left=r.left, right=r.right, truth=np.array(r.truth, dtype=object))
    return r.left, r.right, r.truth


def run_one(seed: int, base, settings: VisionSettings, hint: bool, cache: Path | None):
    cell = random_scene.draw(seed, base)
    left, right, truth = _render(cell, cache)
    joint = truth["joint"]
    s = replace(settings, joint=joint) if hint and joint in ("lap", "tee") else settings
    dl, dr = detect_pair(left, right, s, cell.calib)
    err, ok, reasons = {}, {}, {}
    for side, det in (("left", dl), ("right", dr)):
        ok[side] = bool(det.ok)
        reasons[side] = det.reason
        err[side] = None if det.swp_px is None else float(np.hypot(*np.subtract(det.swp_px, truth["swp_px"][side])))
    err_mm = stereo_refusal = None
    if dl.ok and dr.ok:
        tri = triangulate.triangulate(cell.calib, dl.swp_px, dr.swp_px)
        err_mm = float(np.linalg.norm(tri.point_mm - np.asarray(truth["swp_camera_mm"])))
        stereo_refusal = triangulate.check(tri, StereoSettings())
    res = PairResult(seed, bool(truth["qualified"]), ok, err, reasons, err_mm, truth["cell"],
                     truth["unqualified_reasons"], stereo_refusal)
    return res, (left, right, truth, dl, dr)


def knob_labels(tags: dict) -> list[str]:
    """The drawn features of a cell as ``knob=value`` labels (the per-knob failure table's rows)."""
    out = []
    for key in ("sensor", "joint", "shape", "size", "gap", "polarity", "table", "edge", "placement"):
        out.append(f"{key}={tags.get(key)}")
    for key in ("end_x0", "end_xL"):
        out.append(f"end={tags.get(key)}")
    d = tags.get("distance_mm", 0)
    out.append("distance=" + ("400-533" if d < 533 else "533-667" if d < 667 else "667-800"))
    for key in ("defocus", "ruler", "torch", "bright_web", "laser", "dark"):
        if tags.get(key):
            out.append(key)
    for key in ("clamps", "wires"):
        if tags.get(key):
            out.append(f"{key}>0")
    out += [f"marks={m}" for m in tags.get("marks", [])]
    return sorted(set(out))


def _cross(img, uv, colour, size=7):
    if uv is None:
        return
    u, v = int(round(uv[0])), int(round(uv[1]))
    cv2.line(img, (u - size, v), (u + size, v), colour, 1, cv2.LINE_AA)
    cv2.line(img, (u, v - size), (u, v + size), colour, 1, cv2.LINE_AA)


def write_failure(out: Path, res: PairResult, left, right, truth, dl, dr) -> Path:
    panels = []
    for side, img, det in (("left", left, dl), ("right", right, dr)):
        p = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
        _cross(p, truth["swp_px"][side], (0, 200, 0), 10)
        _cross(p, det.swp_px, (0, 0, 255) if det.ok else (0, 220, 255))
        panels.append(p)
    im = np.hstack(panels)
    what = "confident wrong" if res.wrong else ("unqualified, answered" if not res.qualified else "not found")
    lines = [f"seed {res.seed}: {what}; err px " + ", ".join(
        f"{k} {'-' if v is None else f'{v:.2f}'}" for k, v in res.err_px.items())]
    lines += [f"{side}: {res.reasons[side][:150]}" for side in ("left", "right") if res.reasons[side]]
    lines += [", ".join(knob_labels(res.tags))[:180]]
    band = np.zeros((14 + 20 * len(lines), im.shape[1], 3), np.uint8)   # the text below the images
    for i, text in enumerate(lines):
        cv2.putText(band, text, (8, 18 + 20 * i), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
    im = np.vstack([im, band])
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"seed-{res.seed}.png"
    cv2.imwrite(str(path), im)
    return path


def _pct(a: int, b: int) -> str:
    return f"{a}/{b} ({100.0 * a / b:.1f} %)" if b else f"{a}/0"


def _q(values: list[float], p: float) -> float:
    return float(np.percentile(values, p)) if values else float("nan")


def report(results: list[PairResult], label: str) -> None:
    qual = [r for r in results if r.qualified]
    unq = [r for r in results if not r.qualified]
    found = [r for r in qual if r.found]
    wrong = [r for r in results if r.wrong]
    errs = [e for r in found for e in r.err_px.values()]
    mm = [r.err_mm for r in found if r.err_mm is not None]
    loose = [r for r in found if any(e > LOOSE_PX for e in r.err_px.values())]
    print(f"random cells, {label}: {len(results)} pairs, {len(qual)} qualified, {len(unq)} unqualified")
    print(f"found (both images ok, within {WRONG_PX:g} px): {_pct(len(found), len(qual))}")
    print(f"confident wrong (ok in both, an image > {WRONG_PX:g} px off): {len(wrong)}"
          + (f"  seeds {[r.seed for r in wrong]}" if wrong else ""))
    stopped = [r for r in wrong if r.stereo_refusal]
    print(f"  of them stopped by the daemon's stereo checks (epipolar, ray gap): {len(stopped)}; "
          f"would move the torch: {len(wrong) - len(stopped)}")
    print(f"found but refused by the stereo checks: {sum(1 for r in found if r.stereo_refusal)}")
    far = [r for r in results if r.answered and r.err_mm is not None and r.err_mm > WRONG_MM and not r.stereo_refusal]
    print(f"answered more than {WRONG_MM:g} mm off in 3D, past the stereo checks (the torch would go there): "
          f"{len(far)}" + (f"  ({', '.join(f'{r.seed}: {r.err_mm:.1f} mm' for r in far)})" if far else ""))
    print(f"loose (found, an image > {LOOSE_PX:g} px off): {len(loose)}")
    _image_counts(results)
    print(f"2D error over found images: median {_q(errs, 50):.3f} px, p95 {_q(errs, 95):.3f} px (n={len(errs)})")
    print(f"3D error over found pairs: median {_q(mm, 50):.3f} mm, p95 {_q(mm, 95):.3f} mm (n={len(mm)})")
    print(f"refused-unqualified: {_pct(sum(1 for r in unq if not r.answered), len(unq))}")
    _knob_table(qual)
    _refusal_reasons(qual)


def _image_counts(results: list[PairResult]) -> None:
    """One image at a time (as ``swpd detect IMG`` answers): ok images, those within LOOSE_PX
    on qualified pairs, and those more than WRONG_PX off - a confident wrong image whose pair
    the other view's refusal saves."""
    ok = [(r, side) for r in results for side in ("left", "right") if r.ok[side]]
    wrong = [f"{r.seed} {side}" for r, side in ok if r.err_px[side] is None or r.err_px[side] > WRONG_PX]
    close = sum(1 for r, side in ok if r.qualified and r.err_px[side] is not None and r.err_px[side] <= LOOSE_PX)
    print(f"images: ok {len(ok)} of {2 * len(results)}, within {LOOSE_PX:g} px on qualified pairs {close}, "
          f"ok but > {WRONG_PX:g} px off {len(wrong)}" + (f"  ({', '.join(wrong)})" if wrong else ""))


def _knob_table(qual: list[PairResult]) -> None:
    table = defaultdict(lambda: [0, 0, 0])
    for r in qual:
        for k in knob_labels(r.tags):
            row = table[k]
            row[0] += 1
            row[1] += not r.found
            row[2] += r.wrong
    print("per-knob failures over qualified pairs (knob: pairs, not found, wrong):")
    for k in sorted(table, key=lambda k: (-table[k][1] / table[k][0], k)):
        n, nf, nw = table[k]
        print(f"  {k:28s} {n:4d} {nf:4d} {nw:3d}   {100.0 * nf / n:5.1f} % not found")


def _refusal_reasons(qual: list[PairResult]) -> None:
    reasons = defaultdict(int)
    for r in qual:
        if not r.found:
            for side in ("left", "right"):
                if not r.ok[side]:
                    # the first clause, numbers generalised: one row per kind of refusal
                    reasons[re.sub(r"\d+(\.\d+)?", "N", r.reasons[side].split(";")[0])[:90]] += 1
    if reasons:
        print("refusal reasons on qualified pairs (per image):")
        for k, n in sorted(reasons.items(), key=lambda kv: -kv[1])[:12]:
            print(f"  {n:4d}  {k}")


def _seeds(ap: argparse.ArgumentParser, args) -> range:
    """The seeds to run: dev or test, never a mix (the test range is reported, not tuned on)."""
    if not 1 <= args.count <= 5000:
        ap.error("--count must be 1-5000")
    allowed = random_scene.TEST_SEEDS if args.seeds == "test" else random_scene.DEV_SEEDS
    start = args.start if args.start is not None else (
        allowed.start if args.seeds == "test" else random_scene.DEV_START)
    seeds = range(start, start + args.count)
    if seeds.start not in allowed or seeds[-1] not in allowed:
        ap.error(f"seeds {seeds.start}-{seeds[-1]} are not all {args.seeds} seeds "
                 f"({allowed.start}-{allowed.stop - 1})")
    return seeds


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", choices=("dev", "test"), default="dev")
    ap.add_argument("--count", type=int, default=60)
    ap.add_argument("--start", type=int, help="first seed (default: 1000 for dev, the test range's first for test)")
    ap.add_argument("--out", help="folder for annotated PNGs of the failures")
    ap.add_argument("--cache", help="folder to keep the renders in")
    ap.add_argument("--no-joint-hint", action="store_true", help="vision.joint auto for lap and tee pairs too")
    ap.add_argument("--calib", default=str(ROOT / "config" / "calibration.example.yaml"), help="the base rig")
    ap.add_argument("--verbose", action="store_true")
    args = ap.parse_args(argv)
    seeds = _seeds(ap, args)
    cv2.setNumThreads(1)
    base = calibration.load(args.calib)
    out = Path(args.out) if args.out else None
    if out is not None and args.seeds == "test":
        print("--seeds test: no failure PNGs (looking at the test seeds' failures is tuning on them)")
        out = None
    cache = Path(args.cache) if args.cache else None
    results, t0 = [], time.perf_counter()
    for seed in seeds:
        res, (left, right, truth, dl, dr) = run_one(seed, base, VisionSettings(), not args.no_joint_hint, cache)
        results.append(res)
        failed = (res.qualified and not res.found) or res.wrong or (not res.qualified and res.answered)
        if out is not None and failed:
            write_failure(out, res, left, right, truth, dl, dr)
        if args.verbose:
            print(json.dumps({"seed": seed, "qualified": res.qualified, "ok": res.ok,
                              "err_px": {k: None if v is None else round(v, 3) for k, v in res.err_px.items()},
                              "reasons": res.reasons}))
    label = f"{args.seeds} seeds {seeds.start}-{seeds[-1]}"
    if args.seeds == "test":
        label += " (THE test range: never tuned on)"
    report(results, label)
    print(f"time: {time.perf_counter() - t0:.0f} s for {len(results)} pairs (render + detect)")
    if out is not None:
        print(f"failure PNGs: {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
