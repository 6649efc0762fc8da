"""``swpd calibrate``: Stereo (Zhang) and hand-eye calibration; automatic calibration and its check.

``swpd calibrate stereo --board 9x6 --square 30 --left L1.png ... --right R1.png ... --out FILE``
``swpd calibrate handeye --poses poses.csv --images DIR --board 9x6 --square 30 [--calib FILE]
[--method tsai|park|horaud|andreff|daniilidis] --out FILE``

``swpd calibrate auto [--config FILE] [--fake] [--start X,Y,Z,RX,RY,RZ] [--out FILE]``
``swpd calibrate check [--config FILE] [--fake] [--start]``

They print what they found (RMS errors, the result, every image not used and why) on
stdout; errors are one line on stderr with exit 2. ``auto`` and ``check`` drive the robot
of the config's cell (or the fake cell): not while the daemon drives the same robot (send it
CALIBRATE / CHECK instead). ``check`` exits 1 when the check fails.
See docs/calibration.md.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import cv2
import numpy as np

from .. import config
from ..assembly import StartupError
from ..camera import CameraError
from ..robot.base import ControllerError
from ..stereo import calibration, handeye, zhang

HELP = "Stereo (Zhang) and hand-eye calibration; automatic calibration and its check."


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="what", metavar="stereo|handeye|auto|check")
    sub.required = True
    _add_auto_and_check(sub)

    st = sub.add_parser("stereo", help="Zhang stereo calibration from chessboard image pairs",
                        description="Zhang stereo calibration from chessboard image pairs "
                        "(the i-th --left image goes with the i-th --right image).")
    st.add_argument("--board", required=True, help="inner corners COLSxROWS, e.g. 9x6")
    st.add_argument("--square", required=True, type=float, help="square size, mm")
    st.add_argument("--left", required=True, nargs="+", metavar="L.png", help="left images")
    st.add_argument("--right", required=True, nargs="+", metavar="R.png", help="right images")
    st.add_argument("--out", help="write the calibration file here (OpenCV FileStorage YAML)")
    st.add_argument("--min-views", type=int, default=zhang.MIN_VIEWS,
                    help=f"refuse with fewer usable pairs (default {zhang.MIN_VIEWS})")
    st.add_argument("--k3", action="store_true", help="also estimate the k3 distortion term")

    he = sub.add_parser("handeye", help="eye-in-hand calibration (camera -> tool) from robot poses and board views",
                        description="Eye-in-hand calibration: left-camera images of a fixed chessboard "
                        "and the TCP pose the controller reported for each (see docs/calibration.md).")
    he.add_argument("--poses", required=True, help="poses file (CSV or YAML), one row per image")
    he.add_argument("--images", required=True, help="folder with the left-camera images the poses file names")
    he.add_argument("--board", required=True, help="inner corners COLSxROWS, e.g. 9x6 (cols+rows odd)")
    he.add_argument("--square", required=True, type=float, help="square size, mm")
    he.add_argument("--calib", help="stereo calibration to extend (default: the config's calibration.path)")
    he.add_argument("--config", help="config file, for the default --calib (default: config/swpd.yaml)")
    he.add_argument("--method", default="tsai", choices=sorted(handeye.METHODS), help="OpenCV hand-eye method")
    he.add_argument("--out", help="write the stereo calibration plus R_cam2tool, t_cam2tool here")


def _fail(what: str, message: str) -> int:
    print(f"swpd calibrate {what}: {message}", file=sys.stderr)
    return 2


def _read_grey(path: str) -> np.ndarray | None:
    if not Path(path).is_file():
        return None
    return cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)


def _board(args: argparse.Namespace) -> tuple[int, int]:
    """--board COLSxROWS and --square MM, checked; ValueError with the operator's message."""
    cols, rows = zhang.parse_board(args.board)
    if not np.isfinite(args.square) or args.square <= 0:
        raise ValueError("--square must be a positive number of mm")
    return cols, rows


def _stereo(args: argparse.Namespace) -> int:
    try:
        cols, rows = _board(args)
    except ValueError as exc:
        return _fail("stereo", str(exc))
    if len(args.left) != len(args.right):
        return _fail("stereo", f"{len(args.left)} left images but {len(args.right)} right images (give them in pairs)")
    if args.min_views < 3:
        return _fail("stereo", "--min-views must be at least 3")
    pairs = []
    for lp, rp in zip(args.left, args.right):
        name = f"{Path(lp).name}+{Path(rp).name}"
        pairs.append((name, _read_grey(lp), _read_grey(rp)))
    try:
        result = zhang.calibrate_stereo(pairs, cols, rows, args.square, min_views=args.min_views,
                                        fix_k3=not args.k3)
    except zhang.ZhangError as exc:
        return _fail("stereo", str(exc))
    print("\n".join(result.summary_lines()))
    return _write("stereo", result.calib, args.out)


def _handeye(args: argparse.Namespace) -> int:
    try:
        cols, rows = _board(args)
    except ValueError as exc:
        return _fail("handeye", str(exc))
    calib_path = args.calib or config.load(args.config).calibration_path
    calib = calibration.load(calib_path)  # CalibrationError -> one line, exit 2 (cli.run)
    images_dir = Path(args.images)
    if not images_dir.is_dir():
        return _fail("handeye", f"{images_dir}: not a folder")
    try:
        entries = handeye.load_poses(args.poses)
        images = {name: _read_grey(str(images_dir / name)) for name, _ in entries}
        session = handeye.calibrate_handeye_images(calib, entries, images, cols, rows, args.square, args.method)
    except handeye.HandEyeError as exc:
        return _fail("handeye", str(exc))
    print(f"calibration {calib_path}")
    print("\n".join(session.summary_lines()))
    out = dataclasses.replace(calib, R_cam2tool=session.result.R_cam2tool, t_cam2tool=session.result.t_cam2tool)
    return _write("handeye", out, args.out)


def _write(what: str, calib, path: str | None) -> int:
    """Save the result when --out was given (nothing is written without it)."""
    if not path:
        print("not written (give --out FILE)")
        return 0
    try:
        calibration.save(calib, path)
    except (OSError, cv2.error) as exc:
        return _fail(what, f"cannot write {path}: {exc}")
    print(f"written {path}")
    return 0


def _add_auto_and_check(sub) -> None:
    au = sub.add_parser("auto", help="automatic stereo + hand-eye calibration on a board fixed in the cell",
                        description="Plan poses around the board the robot sees now, move there at "
                        "calibration.auto.speed_mm_s, capture, calibrate, write (docs/calibration.md).")
    au.add_argument("--config", help="config file (default: config/swpd.yaml)")
    au.add_argument("--fake", action="store_true", help="force the fake cell (simulated robot and rig)")
    au.add_argument("--start", metavar="X,Y,Z,RX,RY,RZ",
                    help="move here first at the calibration speed (default: start where the robot is)")
    au.add_argument("--out", help="write here (default: the config's calibration.path; the old file is kept as .bak)")
    ch = sub.add_parser("check", help="check the calibration on the board from the stored poses",
                        description="Board corners predicted through the calibration and the robot pose vs "
                        "found, mm at the board; exit 1 when above calibration.check.limit_mm.")
    ch.add_argument("--config", help="config file (default: config/swpd.yaml)")
    ch.add_argument("--fake", action="store_true", help="force the fake cell (simulated robot and rig)")
    ch.add_argument("--start", action="store_true",
                    help="move to the calibration start pose first (the file's first check pose), at the "
                    "calibration speed, in a straight line: only from where that is safe")


def _cell_settings(args: argparse.Namespace):
    from .. import log

    settings = config.load(args.config)
    if args.fake:
        from .run import fake_settings

        settings = fake_settings(settings)
    log.configure(settings.logging.format, settings.logging.level)
    return settings


async def _with_cell(settings, body):
    """Build the cell the config describes (controller, cameras), connect, run ``body``, close.

    SIGINT (Ctrl-C) and SIGTERM cancel ``body``, which then brings the robot back."""
    import asyncio
    import signal

    from ..assembly import Assembly

    loop, task = asyncio.get_running_loop(), asyncio.current_task()
    for sig in (signal.SIGINT, signal.SIGTERM):
        try:
            loop.add_signal_handler(sig, task.cancel)
        except (NotImplementedError, RuntimeError, ValueError):  # not the main thread
            pass
    assembly = Assembly(settings)
    try:
        await assembly.build()
        await assembly.camera.open()
        await assembly.controller.connect()
        return await body(assembly)
    finally:
        for part in (assembly.controller, assembly.camera):
            if part is not None:
                await part.close()
        await assembly.close()


def _auto(args: argparse.Namespace) -> int:
    import asyncio

    from ..calib import autocal, record
    from ..geometry import Pose
    from ..motion import MotionError

    settings = _cell_settings(args)
    try:
        start = Pose.parse(args.start) if args.start else None
    except ValueError as exc:
        return _fail("auto", f"--start: {exc}")
    out = args.out or str(settings.calibration_path)

    async def body(cell):
        return await autocal.run_auto(cell.controller, cell.camera, cell.calib, settings, start=start)

    try:
        result = asyncio.run(_with_cell(settings, body))
    except asyncio.CancelledError:
        _fail("auto", "interrupted: the robot went back to the start pose; nothing written")
        return 130
    except (autocal.AutoCalError, MotionError) as exc:
        return _fail("auto", exc.message)
    except (StartupError, CameraError, ControllerError) as exc:
        return _fail("auto", str(exc))
    print("\n".join(result.report_lines()))
    backup = record.save(result.calib, result.record, out)  # CalibrationError -> one line, exit 2
    print(f"written {out}" + (f" (the previous file kept as {backup})" if backup else ""))
    return 0


def _check(args: argparse.Namespace) -> int:
    import asyncio

    from ..calib import check, record
    from ..motion import MotionError

    settings = _cell_settings(args)
    rec = record.load(settings.calibration_path)

    async def body(cell):
        from ..motion import move_to

        if args.start and rec is not None:
            await move_to(cell.controller, rec.check_poses[0], settings.motion, settings.calibration.auto.speed_mm_s,
                          "to the calibration start pose", absolute=True)
        return await check.run_check(cell.controller, cell.camera, cell.calib, rec, settings)

    try:
        result = asyncio.run(_with_cell(settings, body))
    except asyncio.CancelledError:
        _fail("check", "interrupted: the robot went back to where it started")
        return 130
    except (check.CheckError, MotionError) as exc:
        return _fail("check", exc.message)
    except (StartupError, CameraError, ControllerError) as exc:
        return _fail("check", str(exc))
    print(f"calibration {settings.calibration_path}" + (f" (made {rec.calibrated_at})" if rec else ""))
    print("\n".join(result.summary_lines()))
    return 0 if result.passed else 1


def main(args: argparse.Namespace) -> int:
    if args.what == "stereo":
        return _stereo(args)
    if args.what == "auto":
        return _auto(args)
    if args.what == "check":
        return _check(args)
    return _handeye(args)
