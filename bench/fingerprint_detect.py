"""Fingerprint of the detector's results, to check that a speed-up changes nothing.

Runs swpd.vision.swp.analyse (one OpenCV thread) on both images (keys ``left`` / ``right``) of
every ``*.npz`` in a folder of rendered pairs (bench_detect.py --cache writes them) and dumps
every field of each ImageDetection, floats as repr(), to a JSON file; with --compare, reports
the images whose fields differ from an earlier dump (exit status 1 if any).

    .venv/bin/python bench/fingerprint_detect.py --cache /tmp/bcache out.json [--compare base.json] [--joint lap]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from swpd.config import VisionSettings
from swpd.vision import swp as vswp

FIELDS = ["swp_px", "initial_px", "corners_px", "ewp_px", "ewp_initial_px", "pixel_swp_px", "confidence",
          "factors", "ok", "reason", "source", "window", "closed"]


def _enc(v):
    if v is None or isinstance(v, (bool, str)):
        return v
    if isinstance(v, (float, np.floating)):
        return repr(float(v))
    if isinstance(v, (int, np.integer)):
        return int(v)
    if isinstance(v, np.ndarray):
        return [_enc(x) for x in v.tolist()]
    if isinstance(v, (tuple, list)):
        return [_enc(x) for x in v]
    if isinstance(v, dict):
        return {str(k): _enc(x) for k, x in v.items()}
    return repr(v)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", help="JSON file to write")
    ap.add_argument("--cache", required=True, help="folder of rendered pairs (*.npz with left / right)")
    ap.add_argument("--compare", help="an earlier dump to compare with")
    ap.add_argument("--joint", default="auto", help="vision.joint for every image (default auto)")
    args = ap.parse_args(argv)
    cv2.setNumThreads(1)
    settings = VisionSettings(joint=args.joint)
    res = {}
    for f in sorted(Path(args.cache).glob("*.npz")):
        z = np.load(f, allow_pickle=True)
        for side in ("left", "right"):
            det = vswp.analyse(z[side], settings).detection
            res[f"{f.name}:{side}"] = {k: _enc(getattr(det, k)) for k in FIELDS}
    Path(args.out).write_text(json.dumps(res, indent=1, sort_keys=True))
    print(f"{len(res)} images -> {args.out}")
    if not args.compare:
        return 0
    base = json.loads(Path(args.compare).read_text())
    differ = sorted(k for k in set(base) | set(res) if base.get(k) != res.get(k))
    print(f"{len(differ)} of {len(set(base) | set(res))} images differ from {args.compare}")
    for k in differ[:20]:
        a, b = base.get(k) or {}, res.get(k) or {}
        for field in FIELDS:
            if a.get(field) != b.get(field):
                print(f"  {k} {field}: {a.get(field)} -> {b.get(field)}")
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
