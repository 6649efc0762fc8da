"""Instructions per detection, counted by valgrind (callgrind): a speed figure that does not
depend on the machine's load or clock.

The detection time of bench_detect.py moved 3-4x between sessions on the shared machines, which
makes a 10 % speed-up impossible to show by timing. callgrind counts the instructions a process
executes; for the same binaries and inputs the count repeats to ~0.15 %, whatever else the
machine does (two runs of the same tree: 86.54 and 86.42 M instructions per image). This runs ``detect_swp`` (one OpenCV thread) on every STRIDE-th cached image (butt, V,
closed, occluded and glare scenes: lap and tee views take other paths) under callgrind, once
with the images and once without (imports, config and two warm-up detections only), and prints
the difference per image for each source tree given, and the ratio to the first. A ratio
against a commit whose time was measured on a known machine gives that machine's time, on the
assumption that both do the same kind of work (the same instructions per cycle).

    .venv/bin/python bench/bench_instructions.py [--cache DIR] [--tree PATH ...] [--stride 8]

DIR is a folder of rendered pairs written by ``bench_detect.py --cache DIR --cases-per-scene 24``
(without it, those pairs are rendered into a temporary folder first, ~1 minute); each ``--tree``
is a checkout of swpd (``git worktree add /tmp/old COMMIT``); default: this tree. About 15
minutes per tree for the default 42 images (valgrind runs Python ~50x slower, and importing
numba under it takes ~5 minutes; three runs per tree: one to fill numba's cache of kernels
compiled for valgrind's CPU, one without images, one with).
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: scenes not counted (lap and tee views take other paths): by name prefix
SKIPPED_SCENES = ("lap-", "tee-")

# The child: the same images and order for every tree; argv = cache, stride, how many to run,
# the skipped scene prefixes (comma-separated).
CHILD = r"""
import glob, sys
import numpy as np, cv2
cv2.setNumThreads(1)
from swpd import config
from swpd.vision.swp import detect_swp
cache, stride, n = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
SKIPPED = tuple(sys.argv[4].split(','))
settings = config.load().vision
images = []
for f in sorted(glob.glob(cache + '/*.npz')):
    if f.rsplit('/', 1)[1].startswith(SKIPPED):
        continue
    z = np.load(f, allow_pickle=True)
    images += [z['left'], z['right']]
images = images[::stride]
for im in images[:2]:  # first calls (lazy imports, caches) are not counted
    detect_swp(im, settings)
for im in images[:n]:
    detect_swp(im, settings)
print(len(images))
"""


def _count(tree: Path, cache: Path, stride: int, n: int) -> tuple[int, int]:
    """(instructions, images available) of one child run under callgrind."""
    with tempfile.TemporaryDirectory() as tmp:
        # a fixed hash seed: str hashes (set and dict layouts) would vary the count per process
        env = dict(os.environ, PYTHONPATH=str(tree), PYTHONHASHSEED="0")
        cmd = ["valgrind", "--tool=callgrind", f"--callgrind-out-file={tmp}/cg.out",
               sys.executable, "-c", CHILD, str(cache), str(stride), str(n), ",".join(SKIPPED_SCENES)]
        p = subprocess.run(cmd, env=env, capture_output=True, text=True, cwd=tmp)
        if p.returncode != 0:
            raise RuntimeError(f"callgrind run failed ({tree}):\n{p.stderr[-2000:]}")
        m = re.search(r"Collected\s*:\s*(\d+)", p.stderr)
        if m is None:
            raise RuntimeError(f"no instruction count in valgrind's output ({tree})")
        return int(m.group(1)), int(p.stdout.split()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cache", help="folder of rendered pairs (bench_detect.py --cache; default: render them)")
    ap.add_argument("--tree", action="append", help="swpd source tree (repeatable; default: this one)")
    ap.add_argument("--stride", type=int, default=8, help="every STRIDE-th image (default 8: 42 of 336)")
    args = ap.parse_args(argv)
    if shutil.which("valgrind") is None:
        print("valgrind is not installed (Debian: apt-get install valgrind)", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as tmp:
        if args.cache is None:
            _render_cases(Path(tmp))
        cache = Path(args.cache or tmp).resolve()
        if not any(cache.glob("*.npz")):
            print(f"no rendered pairs in {cache}: run bench/bench_detect.py --cache {cache} first", file=sys.stderr)
            return 2
        try:
            return _report(args, cache)
        except RuntimeError as exc:  # a child that failed: its stderr's tail, not a traceback
            print(exc, file=sys.stderr)
            return 1


def _render_cases(folder: Path) -> None:
    """bench_detect.py's 24 cases per scene (the scenes counted here), written as its cache."""
    sys.path.insert(0, str(ROOT))
    sys.path.insert(0, str(ROOT / "bench"))
    import bench_detect
    from swpd.sim import scene as sc
    from swpd.stereo import calibration

    calib = calibration.load(ROOT / "config" / "calibration.example.yaml")
    for name in sc.available_scenes():
        if name.startswith(SKIPPED_SCENES):
            continue
        scene = sc.load_scene(name)
        for i, pose, knobs in bench_detect._cases(scene, calib, 24):
            bench_detect._render(scene, calib, pose, i, knobs, folder)


def _report(args, cache: Path) -> int:
    trees = [Path(t).resolve() for t in (args.tree or [str(ROOT)])]
    first = None
    print(f"detect_swp under callgrind, every {args.stride}th cached image (butt / V / closed / occluded / glare)")
    for tree in trees:
        # numba compiles the fit kernels for the CPU valgrind reports (not the host's) and caches
        # them: a first run fills that cache, so that neither counted run includes compiling
        _count(tree, cache, args.stride, 0)
        base, available = _count(tree, cache, args.stride, 0)
        total, _ = _count(tree, cache, args.stride, available)
        per_image = (total - base) / max(available, 1)
        first = first or per_image
        print(f"  {str(tree):40s} {available:3d} images  {per_image / 1e6:8.2f} M instructions per image  "
              f"ratio {per_image / first:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
