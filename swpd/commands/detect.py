"""``swpd detect``: find the start/end welding position in one image or a stereo pair.

stdout carries the JSON of the detection contract (docs/cli.md): ``{"left": {...}, "right": {...} | null,
"camera_mm", "ray_gap_mm", "epipolar_px", "robot_mm", "elapsed_ms"}`` (the 3D keys are null
without a right image and ``--calib``; ``robot_mm`` needs ``--pose`` and a hand-eye in the
calibration). ``--seam`` adds ``"seam"``: the seam resampled with the torch pose at each
point and at the SWP (``swpd.seampath``; protocols/plc.md "Seam frame"); a refused seam is
exit 3 with ``"error"``.

Exit codes: 0 a SWP was found; 3 it was not (the JSON has ``"error"``): a readable image with
no seam, a blank table, a saturated frame, a seam with no end in view, a doubtful result;
2 bad input (an unreadable or non-image file, a wrong image size for the calibration, a bad
--pose / --config / --calib), with one line on stderr and nothing on stdout.

``--batch LIST`` runs many items in one process (the start-up - numba's import and kernel
load, ~1.5 s - is paid once): LIST is a text file with one item a line, ``LEFT [RIGHT]``
(paths relative to the list file's folder; ``#`` starts a comment), or ``-`` for stdin, or a
folder: each image in it is a single item, each sub-folder holding ``left.*`` and
``right.*`` a pair. One compact JSON line per item, in order, each with ``"item"`` (the paths)
and ``"exit"`` (that item's code: a bad item is a line with ``"error"`` and exit 2, and the
batch goes on). The batch's exit code is the worst item's (2 over 3 over 0).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path

HELP = "Find the start/end welding position in an image or a stereo pair."

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".pgm", ".ppm")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("left", nargs="?", help="left image (PNG, any format OpenCV reads)")
    parser.add_argument("right", nargs="?", help="right image of the stereo pair")
    parser.add_argument("--calib", help="stereo calibration file (OpenCV FileStorage YAML)")
    parser.add_argument("--pose", help="capture TCP pose x,y,z,rx,ry,rz (mm, deg) for robot_mm")
    parser.add_argument("--json", action="store_true", help="compact one-line JSON (default: indented)")
    parser.add_argument("--annotate", metavar="OUT.png", help="write the paper's Figure 5/6 drawing here")
    parser.add_argument("--config", help="swpd config file (vision and stereo sections are used)")
    parser.add_argument("--seam", action="store_true",
                        help="also the seam in 3D and the torch pose at the SWP (needs the right image and "
                             "--calib; base frame with --pose, else the left camera frame): key \"seam\"")
    parser.add_argument("--batch", metavar="LIST",
                        help="many items in one run: a list file ('LEFT [RIGHT]' a line), '-' (stdin) or a folder;"
                             " one JSON line per item")


class BadInput(Exception):
    """The input itself is unusable (exit 2): unreadable file, wrong size, bad calibration."""


@dataclass
class DetectOutcome:
    """One item's result: the contract's JSON object, its exit code and the detections."""

    out: dict
    code: int
    left: object = None  # vision.swp.ImageDetection
    right: object = None


def read_image(path: str | Path, which: str):
    """A grey uint8 image from a file, or BadInput saying why not."""
    import cv2
    import numpy as np

    p = Path(path)
    if p.is_dir():
        raise BadInput(f"{which} image {path}: a folder, not an image file")
    if not p.is_file():
        raise BadInput(f"{which} image {path}: file not found")
    try:
        data = np.fromfile(str(p), dtype=np.uint8)
    except OSError as exc:
        raise BadInput(f"{which} image {path}: cannot read ({exc.strerror or exc})") from None
    img = cv2.imdecode(data, cv2.IMREAD_GRAYSCALE) if data.size else None
    if img is None:
        raise BadInput(f"{which} image {path}: not an image file OpenCV can decode")
    return img


def _parse_pose(text: str):
    from ..geometry import Pose

    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        raise BadInput(f"--pose: expected six numbers x,y,z,rx,ry,rz, got {text!r}") from None
    if len(vals) != 6 or not all(v == v and abs(v) != float("inf") for v in vals):
        raise BadInput(f"--pose: expected six finite numbers x,y,z,rx,ry,rz, got {text!r}")
    return Pose(*vals)


def _bad(msg: str) -> int:
    print(f"swpd detect: {msg}", file=sys.stderr)
    return 2


def main(args: argparse.Namespace) -> int:
    try:
        settings, calib, pose = _setup(args)
        if args.batch:
            if args.left or args.right or args.annotate:
                raise BadInput("--batch takes its items from LIST: no image arguments, no --annotate")
            from .detect_batch import run_batch

            return run_batch(args.batch, settings, calib, pose)
        if not args.left:
            raise BadInput("an image (or --batch LIST) is required")
        return _run_one(args, settings, calib, pose)
    except BadInput as exc:
        return _bad(str(exc))


def _setup(args: argparse.Namespace):
    from .. import config as cfg
    from ..stereo import calibration as calmod

    try:
        settings = cfg.load(args.config) if args.config else cfg.load()
    except cfg.ConfigError as exc:
        raise BadInput(str(exc)) from None
    calib = None
    if args.calib:
        try:
            calib = calmod.load(args.calib)
        except calmod.CalibrationError as exc:
            raise BadInput(str(exc)) from None
    pose = _parse_pose(args.pose) if args.pose else None
    return settings, calib, pose


def _run_one(args: argparse.Namespace, settings, calib, pose) -> int:
    t0 = time.perf_counter()
    left = read_image(args.left, "left")
    right = read_image(args.right, "right") if args.right else None
    res = detect_images(left, right, settings, calib, pose, t0=t0)
    code = res.code
    seam_errors = _seam(res.out, args, calib, left, right, res.left, res.right, settings, pose, code != 0)
    if seam_errors:
        res.out["error"] = "; ".join([e for e in (res.out.get("error"),) if e] + seam_errors)
        code = 3
    if args.annotate:
        _annotate(args.annotate, left, res.left, right, res.right)
    res.out["elapsed_ms"] = round((time.perf_counter() - t0) * 1e3, 2)
    out = res.out
    print(json.dumps(out, separators=(",", ":")) if args.json else json.dumps(out, indent=2))
    if code == 3:
        print(f"swpd detect: no SWP: {out['error']}", file=sys.stderr)
    return code


def _check_sizes(calib, left, right) -> None:
    from ..stereo import calibration as calmod

    for img, which in ((left, "left"), (right, "right")):
        if img is not None:
            try:
                calib.check_image(img, f"{which} image")
            except calmod.CalibrationError as exc:
                raise BadInput(str(exc)) from None


def detect_images(left, right, settings, calib=None, pose=None, t0: float | None = None) -> DetectOutcome:
    """Detect in one image or a pair (grey arrays) and build the contract's JSON object.

    Raises BadInput for a wrong image size or a hand-eye that cannot be applied; everything
    about the images' content (blank, no seam, no end, doubtful) is exit 3 with ``"error"``.
    """
    t0 = time.perf_counter() if t0 is None else t0
    if calib is not None:
        _check_sizes(calib, left, right)
    from ..vision import swp as vswp

    if right is not None:
        dl, dr = vswp.detect_pair(left, right, settings.vision, calib)
    else:
        dl, dr = vswp.detect_swp(left, settings.vision), None
    out: dict = {"left": dl.to_json(), "right": dr.to_json() if dr is not None else None,
                 "camera_mm": None, "ray_gap_mm": None, "epipolar_px": None,
                 "uncertainty_mm": None}
    if pose is not None:
        out["robot_mm"] = None
    errors = [f"{which}: {det.reason or 'no SWP'}" for det, which in ((dl, "left"), (dr, "right"))
              if det is not None and not det.ok]
    if not errors and dr is not None and calib is not None:
        stereo_err = _stereo(out, calib, dl, dr, settings, pose)
        if stereo_err:
            errors.append(stereo_err)
    out["elapsed_ms"] = round((time.perf_counter() - t0) * 1e3, 2)
    if errors:
        out["error"] = "; ".join(errors)
    return DetectOutcome(out, 3 if errors else 0, dl, dr)


def _stereo(out, calib, dl, dr, settings, pose) -> str | None:
    from ..stereo import triangulate as tri_mod

    tri = tri_mod.triangulate(calib, dl.swp_px, dr.swp_px)
    out["camera_mm"] = [round(float(v), 3) for v in tri.point_mm]
    out["ray_gap_mm"] = round(float(tri.ray_gap_mm), 4)
    out["epipolar_px"] = round(float(tri.epipolar_px), 4)
    from ..stereo.uncertainty import propagate

    # the daemon's `unc`: what the 2D result is worth in mm at this range
    unc = propagate(calib, dl.swp_px, dr.swp_px, settings.stereo.pixel_sigma_px)
    out["uncertainty_mm"] = round(unc.worst_mm, 4)
    why = tri_mod.check(tri, settings.stereo)
    if pose is not None and why is None:
        from ..stereo import handeye
        from ..stereo.calibration import CalibrationError

        try:
            out["robot_mm"] = [round(float(v), 3) for v in handeye.camera_to_base(calib, pose, tri.point_mm)]
        except CalibrationError as exc:
            raise BadInput(str(exc)) from None
    return f"stereo: {why}" if why else None


def _seam(out, args, calib, left, right, dl, dr, settings, pose, failed: bool) -> list[str]:
    """With ``--seam``, ``out["seam"]``: the SEAM output (swpd.seampath), or null and the reason."""
    from .. import seampath
    from ..stereo import seam_measure

    if not args.seam:
        return []
    out["seam"] = None
    if right is None or calib is None:
        raise BadInput("--seam needs the right image and --calib")
    if failed:
        return []
    joint = settings.vision.joint if settings.vision.joint in seam_measure.JOINTS else ""
    m = seam_measure.measure_seam(calib, left, right, dl, dr, settings.seam.min_crossing_deg, joint=joint)
    base_from_camera = None
    if pose is not None:
        if not calib.has_handeye:
            raise BadInput("--seam --pose: the calibration has no hand-eye (R_cam2tool, t_cam2tool)")
        base_from_camera = pose.matrix() @ calib.tool_from_camera
    try:
        out["seam"] = seampath.build(m, settings.seam, base_from_camera).to_json()
    except seampath.SeamPathError as exc:
        return [f"seam: {exc}"]
    return []


def _annotate(path, left, dl, right, dr) -> None:
    import cv2

    from ..vision.annotate import annotate_pair

    img = annotate_pair(left, dl, right, dr)
    try:
        ok = cv2.imwrite(str(path), img)
    except cv2.error:
        ok = False
    if not ok:
        raise BadInput(f"--annotate {path}: cannot write the image")
