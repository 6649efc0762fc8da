"""Why the end stage found no workpiece boundary: the random cells' refusals sorted by cause.

For every qualified random cell image (``swpd.sim.random_scene``, exact truth) the detector
refuses with "no workpiece boundary found at the seam end", this places the seam line the
detector followed against the truth at the SWP end the end stage looked at:

- *another line*: the line's end lies more than ACROSS_PX across from the true SWP, or the line
  heads more than ANGLE_DEG off the true seam's direction (a table slot, a plate's outline or end
  face, a tee's web face was taken for the seam: the seam finder's);
- *runs past the end*: the true line, its ridge running on more than ALONG_PX beyond the SWP
  (onto a tab, the table, another plate's gap): the boundary search looks at the wrong place;
- *stops short*: the true line, its ridge ending more than ALONG_PX before the SWP (a tack
  fills the seam there, or the band fades): the boundary lies beyond the search's corridor;
- *at the end*: the ridge ends at the SWP, but no edge there crosses the corridor as one
  straight boundary (a tab butting the plate, a plate's end face between its top and the
  table, a soft or low-contrast edge).

Printed per contrast polarity, with the end features the cells drew (tack, tab, stagger) and
the along / across offsets of each image. Dev seeds only (the test range is never looked at).

    .venv/bin/python bench/end_refusals.py --start 1000 --count 60 [--cache DIR] [--polarity dark-on-bright]
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter
from dataclasses import dataclass, replace
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.bench_random import _render  # noqa: E402
from swpd.config import VisionSettings  # noqa: E402
from swpd.sim import random_scene  # noqa: E402
from swpd.stereo import calibration  # noqa: E402
from swpd.vision import swp as _swp  # noqa: E402
from swpd.vision.end import _end_curve  # noqa: E402

#: A seam line whose end lies farther than this (px) across from the true SWP is another line
ACROSS_PX = 4.0
#: A line heading more than this (deg) off the true seam's direction (SWP to EWP) is another line
ANGLE_DEG = 20.0
#: A ridge ending farther than this (px) along the seam from the true SWP runs past it or stops short
ALONG_PX = 6.0
NO_BOUNDARY = "no workpiece boundary found"


@dataclass(frozen=True)
class EndOffset:
    """The true SWP relative to the end of the seam line the end stage looked at (px):
    ``along`` the line's direction outwards (positive: the SWP lies beyond the ridge's end),
    ``across`` it, and the angle (deg) between the line and the true seam."""

    along: float
    across: float
    angle_deg: float = 0.0


@dataclass(frozen=True)
class Refusal:
    seed: int
    side: str
    polarity: str
    ends: str  # the end features drawn at the cell's two seam ends
    offset: EndOffset | None  # None: no seam line was followed
    cause: str


def end_offset(truth_px, end_px, outward, truth_ewp_px=None) -> EndOffset:
    """``truth_px`` in the frame of a seam line ending at ``end_px`` heading ``outward``; with
    ``truth_ewp_px``, the angle between the line and the true seam (SWP to EWP, as a line)."""
    u = np.asarray(outward, np.float64) / np.linalg.norm(outward)
    d = np.asarray(truth_px, np.float64) - np.asarray(end_px, np.float64)
    angle = 0.0
    if truth_ewp_px is not None:
        seam = np.asarray(truth_px, np.float64) - np.asarray(truth_ewp_px, np.float64)
        cos = abs(float(seam @ u)) / max(float(np.linalg.norm(seam)), 1e-9)
        angle = float(np.degrees(np.arccos(min(cos, 1.0))))
    return EndOffset(float(d @ u), float(d @ np.array([-u[1], u[0]])), angle)


def cause_of(offset: EndOffset | None) -> str:
    """The cause class of the module docstring for an image whose ridge ends at ``offset``."""
    if offset is None:
        return "no line"
    if abs(offset.across) > ACROSS_PX or offset.angle_deg > ANGLE_DEG:
        return "another line"
    if offset.along < -ALONG_PX:
        return "runs past the end"
    if offset.along > ALONG_PX:
        return "stops short"
    return "at the end"


def _seam_end_offset(an: _swp.Analysis, settings: VisionSettings, truth_px, truth_ewp_px) -> EndOffset | None:
    """Where the seam the detector followed (its analysis ``an``) ends, relative to the truth
    (None: none followed)."""
    seam = an.seam
    if seam is None or seam.closed:
        return None
    at_hi, _ = _swp._swp_end_side(seam, an.grey.shape, settings)
    cv, s_end, _ = _end_curve(seam, at_hi)
    return end_offset(truth_px, cv.point_at(np.array([s_end]))[0], cv.tangent_at(s_end), truth_ewp_px)


def refusals_of(seed: int, base, cache: Path | None, reason: str) -> list[Refusal]:
    """The qualified images of cell ``seed`` the detector refuses with ``reason``, each placed."""
    cell = random_scene.draw(seed, base)
    left, right, truth = _render(cell, cache)
    if not truth["qualified"]:
        return []
    settings = VisionSettings()
    if truth["joint"] in ("lap", "tee"):  # as bench_random configures the cell
        settings = replace(settings, joint=truth["joint"])
    out = []
    for side, image in (("left", left), ("right", right)):
        an = _swp.analyse(image, settings)  # (detect_swp's detection, with the seam it followed)
        if an.detection.ok or reason not in an.detection.reason:
            continue
        offset = _seam_end_offset(an, settings, truth["swp_px"][side], truth["ewp_px"][side])
        ends = f"{cell.tags.get('end_x0')}/{cell.tags.get('end_xL')}"
        out.append(Refusal(seed, side, str(cell.tags.get("polarity")), ends, offset, cause_of(offset)))
    return out


def report(refusals: list[Refusal]) -> None:
    for r in refusals:
        where = "-" if r.offset is None else (f"along {r.offset.along:7.1f} across {r.offset.across:7.1f} "
                                              f"angle {r.offset.angle_deg:5.1f}")
        print(f"  {r.seed} {r.side:5s} {r.polarity:15s} ends {r.ends:14s} {where}  {r.cause}")
    print(f"{len(refusals)} qualified images refused with no boundary; by polarity and cause:")
    table = Counter((r.polarity, r.cause) for r in refusals)
    for (polarity, cause), n in sorted(table.items()):
        print(f"  {polarity:15s} {cause:18s} {n:4d}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--start", type=int, default=random_scene.DEV_START)
    ap.add_argument("--count", type=int, default=60)
    ap.add_argument("--cache", help="folder of bench_random's renders")
    ap.add_argument("--polarity", help="only cells of this contrast polarity (dark-on-bright, bright-on-dark, classic)")
    ap.add_argument("--calib", default=str(ROOT / "config" / "calibration.example.yaml"))
    args = ap.parse_args(argv)
    seeds = range(args.start, args.start + args.count)
    dev = random_scene.DEV_SEEDS
    if not 1 <= args.count <= 5000 or seeds.start not in dev or seeds[-1] not in dev:
        ap.error("dev seeds only (the test range is never looked at)")
    cv2.setNumThreads(1)
    base = calibration.load(args.calib)
    cache = Path(args.cache) if args.cache else None
    found = [r for seed in seeds for r in refusals_of(seed, base, cache, NO_BOUNDARY)
             if args.polarity is None or r.polarity == args.polarity]
    report(found)
    return 0


if __name__ == "__main__":
    sys.exit(main())
