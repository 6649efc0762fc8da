"""Seam benchmark (issue 20): the seam in 3D and the seam frame at the SWP on rendered scenes.

For each case a stereo pair is rendered (paper rig, the scene's default capture pose), both
SWPs detected (``swpd.vision.swp.detect_pair``), the seam measured
(``swpd.stereo.seam_measure.measure_seam``) and compared with the scene's own geometry
(``swpd.sim.seam_truth``):

* ``dir``: angle between the measured and true seam tangent at the SWP (deg);
* ``normal``: angle between the measured and true work surface normal at the SWP (deg);
* ``ref``: the torch reference direction's error (the normal, or a lap / tee's bisector);
* ``pts``: median distance of the seam points to the true centre line, away from the ends
  (more than ``END_MM`` from either), mm; ``pts_epi``: the same for the epipolar
  triangulation alone; ``poor``: the share of points marked poorly determined;
  ``cross``: median angle between the seam and the epipolar lines (deg). A curved plate's frame
  comes from the plates' end edge (``swpd.stereo.seam_edge``), its points are the SWP alone
  (``pts`` nan: no point away from the ends), marked in the row.

Run: ``.venv/bin/python bench/bench_seam.py [--seeds N] [--only line,tee]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from swpd.config import VisionSettings  # noqa: E402
from swpd.geometry import Pose  # noqa: E402
from swpd.sim import render, scene as scenes, seam_truth  # noqa: E402
from swpd.stereo import calibration, seam_measure  # noqa: E402
from swpd.torch import angle_between_deg  # noqa: E402
from swpd.vision import swp  # noqa: E402

EXAMPLE = ROOT / "config" / "calibration.example.yaml"
END_MM = 10.0


def _tilted(name: str, deg: float) -> scenes.Scene:
    sc = scenes.load_scene(name)
    p = sc.pose_base
    return dataclasses.replace(sc, name=f"{name}-tilt{deg:g}", pose_base=Pose(p.x, p.y, p.z, deg, 0.0, p.rz))


def _arc() -> scenes.Scene:
    sc = scenes.load_scene("line-steel")
    wp = dataclasses.replace(sc.workpiece, shape="arc", seam=scenes.SeamCurve("arc", radius_mm=600.0))
    return dataclasses.replace(sc, name="arc-steel", workpiece=wp)


CASES = {
    "line": lambda: scenes.load_scene("line-steel"),
    "s-curve": lambda: scenes.load_scene("s-curve-steel"),
    "arc": _arc,
    "spatial-arc": lambda: scenes.load_scene("spatial-arc-aluminium"),
    "tilt10": lambda: _tilted("line-steel", 10.0),
    "tilt20": lambda: _tilted("line-steel", 20.0),
    "tilt30": lambda: _tilted("line-steel", 30.0),
    "v-groove": lambda: scenes.load_scene("v-groove-steel"),
    "lap": lambda: scenes.load_scene("lap-steel"),
    "tee": lambda: scenes.load_scene("tee-steel"),
}


def run_case(sc: scenes.Scene, calib, seed: int) -> dict:
    pose = sc.default_capture_pose(calib)
    r = render.render_pair(sc, calib, pose, seed=seed)
    # an integrator names a lap or tee joint (vision.joint, or the recipe's joint), as
    # bench_detect and bench_random do for those scenes; butt-like scenes run on auto
    joint = sc.workpiece.joint if sc.workpiece.joint in ("lap", "tee") else "auto"
    dl, dr = swp.detect_pair(r.left, r.right, VisionSettings(joint=joint), calib)
    if not (dl.ok and dr.ok):
        return {"status": f"not detected: {dl.reason or dr.reason}"}
    t0 = time.perf_counter()
    m = seam_measure.measure_seam(calib, r.left, r.right, dl, dr, joint=sc.workpiece.joint)
    ms = (time.perf_counter() - t0) * 1e3
    if not m.ok:
        return {"status": f"refused: {m.reason}", "ms": ms}
    end = "x_max" if np.allclose(r.truth["swp_base_mm"], sc.base_from_workpiece[:3, 3], atol=1e-6) else "x_min"
    truth = seam_truth.seam_truth(sc, calib, pose, end)
    dist = seam_truth.distance_to_line(m.points_mm, truth.points_cam)
    matched = m.triangulated_mm[np.all(np.isfinite(m.triangulated_mm), 1)]
    dist_epi = seam_truth.distance_to_line(matched, truth.points_cam)
    s_swp = np.linalg.norm(m.points_mm - truth.points_cam[0], axis=1)
    s_ewp = np.linalg.norm(m.points_mm - truth.points_cam[-1], axis=1)
    inner = (s_swp > END_MM) & (s_ewp > END_MM)
    return {
        "status": "ok", "ms": ms,
        "dir": angle_between_deg(m.travel, truth.travel_cam),
        "normal": angle_between_deg(m.normal, truth.normal_cam),
        "ref": angle_between_deg(m.reference, truth.reference_cam),
        "pts": float(np.median(dist[inner])) if inner.any() else float("nan"),
        "pts_epi": float(np.median(dist_epi)) if len(dist_epi) else float("nan"),
        "poor": float(np.mean(m.poorly_determined)),
        "cross": float(np.median(m.crossing_deg)),
        "stepped": m.stepped, "frame_from": m.frame_from,
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--only", default="", help="comma-separated case names: " + ", ".join(CASES))
    args = ap.parse_args(argv)
    calib = calibration.load(EXAMPLE)
    names = [n for n in CASES if not args.only or n in args.only.split(",")]
    rows = []
    print(f"{'case':12s} {'seed':>4s} {'dir':>6s} {'normal':>6s} {'ref':>6s} {'pts':>6s} {'pts_epi':>7s} "
          f"{'poor':>5s} {'cross':>5s} {'ms':>6s}")
    for name in names:
        sc = CASES[name]()
        for seed in range(args.seeds):
            row = run_case(sc, calib, seed)
            row["case"] = name
            rows.append(row)
            if row["status"] != "ok":
                print(f"{name:12s} {seed:4d} {row['status']}")
                continue
            print(f"{name:12s} {seed:4d} {row['dir']:6.2f} {row['normal']:6.2f} {row['ref']:6.2f} {row['pts']:6.2f} "
                  f"{row['pts_epi']:7.2f} {row['poor']:5.2f} {row['cross']:5.1f} {row['ms']:6.0f}"
                  f"{'  (frame from the end edge; the SWP only)' if row['frame_from'] == 'end edge' else ''}",
                  flush=True)
    ok = [r for r in rows if r["status"] == "ok"]
    print(f"\n{len(ok)} / {len(rows)} cases measured")
    if ok:
        for key, unit in (("dir", "deg"), ("normal", "deg"), ("ref", "deg"), ("pts", "mm"), ("pts_epi", "mm")):
            v = np.array([r[key] for r in ok])
            v = v[np.isfinite(v)]
            if not len(v):
                continue
            print(f"{key:8s} median {np.median(v):6.2f} {unit}  p95 {np.percentile(v, 95):6.2f} {unit}  "
                  f"max {v.max():6.2f} {unit}")
        edge = sum(r["frame_from"] == "end edge" for r in ok)
        print(f"frame from the plates' end edge (a curved plate; the SWP only, no seam points): {edge}")
        print(f"poorly determined share: median {np.median([r['poor'] for r in ok]):.2f}; "
              f"epipolar crossing angle median {np.nanmedian([r['cross'] for r in ok]):.1f} deg")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
