"""The paper's guiding experiments (its Figures 13 and 14), through the daemon, in the fake cell.

Each run goes through the daemon's own code path: a PLC ``GUIDE`` line over TCP -> capture
from the virtual rig at the robot's current pose -> detection -> triangulation -> hand-eye ->
the two-speed approach on the fake controller over its wire protocol. The error of a run is
where the fake robot's TCP really ended minus the scene's true SWP in the robot base frame
(known to a hundredth of a millimetre from the scene geometry).

The two protocols of the paper (section 5.2):

- ``--vary pose``: the workpiece stays, the capture pose changes from run to run (the robot
  is sent to a jittered pose before each GUIDE);
- ``--vary workpiece``: the capture pose stays, the workpiece is moved on the table
  between runs (like production).

A run that the daemon refuses (``ERR DOUBT``, ``ERR NOTFOUND``, ...) does not move the
robot; it is counted as refused with the daemon's reason.

``--orient`` turns ``seam.orient_torch`` on (``--work-angle`` / ``--travel-angle``): GUIDE
ends in the seam frame's torch pose, and each run's orientation error is printed beside its
position error: the angle between the torch axis (tool z) where the robot ended and the
torch axis of the pose built from the scene's true seam frame (``swpd.sim.seam_truth``), and
the whole rotation's error against that pose at the roll GUIDE chooses (nearest the capture
orientation). ``--tilt DEG`` turns the workpiece about its X axis first (a tilted part).
"""

from __future__ import annotations

import argparse
import asyncio
import dataclasses
import json
import math
import re
import statistics
import sys
import time
from typing import Any

import numpy as np

from swpd import config
from swpd.geometry import Pose
from swpd.log import configure as configure_logging

#: The paper's bound on the guiding error for qualified conditions (section 5.2).
PAPER_BOUND_MM = 1.1

#: Jitter of the capture pose (--vary pose) and of the workpiece (--vary workpiece).
POSE_JITTER_MM = 25.0
POSE_JITTER_DEG = 4.0
WORKPIECE_JITTER_MM = 25.0
WORKPIECE_JITTER_DEG = 8.0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m bench guide", description=__doc__.splitlines()[0])
    p.add_argument("--scene", default="s-curve-steel", help="scene name under config/scenes/ or a file")
    p.add_argument("--repeats", type=int, default=25, help="number of runs (the paper: 25)")
    p.add_argument("--vary", choices=("pose", "workpiece"), default="workpiece")
    p.add_argument("--seed", type=int, default=1, help="seed of the jitter and of the renders")
    p.add_argument("--config", help="daemon config (default: config/swpd.yaml)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of tables")
    p.add_argument("--plot", metavar="OUT.png", help="draw the per-run errors like the paper's figures")
    p.add_argument("--orient", action="store_true",
                   help="GUIDE into the seam frame (seam.orient_torch) and print the orientation error")
    p.add_argument("--work-angle", type=float, default=0.0, help="--orient: seam.work_angle_deg (default 0)")
    p.add_argument("--travel-angle", type=float, default=10.0, help="--orient: seam.travel_angle_deg (default 10)")
    p.add_argument("--tilt", type=float, default=0.0, help="turn the workpiece about its X axis by DEG first")
    return p


@dataclasses.dataclass
class Run:
    index: int
    moved: bool
    reply: str
    reason: str
    confidence: float | None
    error_mm: list[float] | None      # reached TCP - true SWP, base frame (x, y, z)
    total_mm: float | None
    recaptures: int
    seconds: float
    axis_deg: float | None = None     # --orient: reached torch axis vs the true seam frame's
    rotation_deg: float | None = None  # --orient: the whole orientation, at GUIDE's roll

    def as_json(self) -> dict:
        return {
            "run": self.index, "moved": self.moved, "reason": self.reason,
            "confidence": self.confidence,
            "error_mm": None if self.error_mm is None else [round(v, 4) for v in self.error_mm],
            "total_mm": None if self.total_mm is None else round(self.total_mm, 4),
            "recaptures": self.recaptures, "seconds": round(self.seconds, 3), "reply": self.reply,
            "axis_deg": None if self.axis_deg is None else round(self.axis_deg, 4),
            "rotation_deg": None if self.rotation_deg is None else round(self.rotation_deg, 4),
        }


@dataclasses.dataclass(frozen=True)
class OrientationError:
    axis_deg: float
    rotation_deg: float


def orientation_error(scene, calib, capture: Pose, truth: dict, reached: Pose, work_deg: float,
                      travel_deg: float) -> OrientationError:
    """The reached torch orientation against the torch pose of the scene's true seam frame
    (``swpd.sim.seam_truth``: from the geometry, not the images) at the true SWP."""
    from swpd.sim.render import left_camera_pose
    from swpd.sim.seam_truth import seam_truth
    from swpd.torch import SeamFrame, angle_between_deg, roll_nearest, rotation_angle_deg, torch_rotation

    swp = np.asarray(truth["swp_base_mm"], float)
    end = "x_max" if np.allclose(swp, scene.base_from_workpiece[:3, 3], atol=1e-6) else "x_min"
    t = seam_truth(scene, calib, capture, end)
    R_bc = left_camera_pose(calib, capture)[:3, :3]
    want = torch_rotation(SeamFrame.build(swp, R_bc @ t.travel_cam, R_bc @ t.reference_cam), work_deg, travel_deg)
    return OrientationError(angle_between_deg(reached.rotation[:, 2], want[:, 2]),
                            rotation_angle_deg(reached.rotation, roll_nearest(want, capture.rotation)))


def _tilted(scene, deg: float):
    if not deg:
        return scene
    p = scene.pose_base
    return dataclasses.replace(scene, pose_base=Pose(p.x, p.y, p.z, p.rx + deg, p.ry, p.rz))


def _jittered_pose(base: Pose, rng: np.random.Generator) -> Pose:
    d = rng.uniform(-POSE_JITTER_MM, POSE_JITTER_MM, 3)
    r = rng.uniform(-POSE_JITTER_DEG, POSE_JITTER_DEG, 3)
    return Pose(base.x + d[0], base.y + d[1], base.z + d[2], base.rx + r[0], base.ry + r[1], base.rz + r[2])


def _reply_fields(line: str) -> dict[str, str]:
    out = {}
    for tok in line.split()[2:]:
        if "=" in tok:
            k, v = tok.split("=", 1)
            out[k] = v
    return out


async def _plc(reader: asyncio.StreamReader, writer: asyncio.StreamWriter, line: str, timeout: float) -> str:
    writer.write(line.encode("ascii") + b"\r\n")
    await writer.drain()
    raw = await asyncio.wait_for(reader.readline(), timeout)
    return raw.decode("ascii", "replace").strip()


async def run_bench(args: argparse.Namespace) -> dict[str, Any]:
    from swpd.assembly import Assembly, capture_pose_of
    from swpd.service import Service

    settings = config.load(args.config)
    settings = config.replace(settings, sim__enabled=True, sim__scene=args.scene, sim__seed=args.seed,
                              plc__port=0, modbus__port=0, logging__level="warning")
    if args.orient:
        settings = config.replace(settings, seam__orient_torch=True, seam__work_angle_deg=args.work_angle,
                                  seam__travel_angle_deg=args.travel_angle)
    configure_logging(settings.logging.format, "warning")
    assembly = Assembly(settings)
    await assembly.build()
    service = Service(settings, assembly.controller, assembly.camera, assembly.calib)
    await service.start()
    cell, rig, calib = assembly.cell, assembly.camera, assembly.calib
    model = cell.model
    scene0 = _tilted(rig.scene, args.tilt)  # the scene the daemon's fake cell loaded from sim.scene
    capture0 = capture_pose_of(scene0, calib)
    rng = np.random.default_rng(args.seed)
    host, port = service.plc.address
    reader, writer = await asyncio.open_connection(host, port)
    runs: list[Run] = []
    try:
        for i in range(1, args.repeats + 1):
            if args.vary == "pose":
                scene, capture = scene0, _jittered_pose(capture0, rng)
            else:
                d = rng.uniform(-WORKPIECE_JITTER_MM, WORKPIECE_JITTER_MM, 2)
                yaw = rng.uniform(-WORKPIECE_JITTER_DEG, WORKPIECE_JITTER_DEG)
                p = scene0.pose_base
                scene = dataclasses.replace(
                    scene0, pose_base=Pose(p.x + d[0], p.y + d[1], p.z, p.rx, p.ry, p.rz + yaw))
                capture = capture0
            rig.scene = scene
            # The cell program brings the robot to the capture pose (as a taught point would).
            model.move_linear(capture, 2000.0)
            model.wait_until_still(timeout_s=30.0)
            t0 = time.monotonic()
            reply = await _plc(reader, writer, "GUIDE", timeout=120.0)
            seconds = time.monotonic() - t0
            run = _run_of(i, reply, seconds, rig.last_truth or {}, model.pose())
            if run.moved and args.orient:
                o = orientation_error(scene, calib, capture, rig.last_truth, model.pose(), args.work_angle,
                                      args.travel_angle)
                # after a re-capture GUIDE's roll follows that capture's pose, not this one
                run = dataclasses.replace(run, axis_deg=o.axis_deg,
                                          rotation_deg=None if run.recaptures else o.rotation_deg)
            runs.append(run)
            if run.moved:  # leave the workpiece before the next capture, as the cell would
                await _plc(reader, writer, "LEAVE", timeout=60.0)
    finally:
        writer.close()
        await service.shutdown("bench done")
        await assembly.close()
    return {"scene": args.scene, "vary": args.vary, "repeats": args.repeats, "seed": args.seed,
            "orient": args.orient, "tilt": args.tilt, "runs": [r.as_json() for r in runs], "summary": summarise(runs)}


def _run_of(i: int, reply: str, seconds: float, truth: dict, reached: Pose) -> Run:
    """One run's position error (where the robot ended against the scene's true SWP), or its refusal."""
    fields = _reply_fields(reply)
    true_swp = np.asarray(truth.get("swp_base_mm", [math.nan] * 3), float)
    moved = reply.startswith("OK ")
    conf = float(fields["conf"]) if "conf" in fields else None
    tries = re.search(r"\(from (\d+) capture poses\)", reply)
    recaptures = int(fields.get("recaptures", 0)) if moved else (int(tries.group(1)) - 1 if tries else 0)
    if not moved:
        reason = reply.split(" ", 2)[2] if reply.count(" ") >= 2 else reply
        return Run(i, False, reply, reason, conf, None, None, recaptures, seconds)
    err = reached.xyz - true_swp
    return Run(i, True, reply, "", conf, [float(v) for v in err], float(np.linalg.norm(err)), recaptures, seconds)


def summarise(runs: list[Run]) -> dict[str, Any]:
    moved = [r for r in runs if r.moved]
    summary: dict[str, Any] = {
        "runs": len(runs), "moved": len(moved), "refused": len(runs) - len(moved),
        "over_bound": sum(1 for r in moved if r.total_mm > PAPER_BOUND_MM),
        "bound_mm": PAPER_BOUND_MM,
        "recaptured": sum(1 for r in runs if r.recaptures),
    }
    if moved:
        errs = np.abs(np.array([r.error_mm for r in moved]))
        totals = np.array([r.total_mm for r in moved])
        for k, axis in enumerate("xyz"):
            summary[f"median_abs_{axis}_mm"] = round(float(np.median(errs[:, k])), 4)
            summary[f"max_abs_{axis}_mm"] = round(float(errs[:, k].max()), 4)
        summary["median_total_mm"] = round(float(np.median(totals)), 4)
        summary["max_total_mm"] = round(float(totals.max()), 4)
        summary["median_cycle_s"] = round(statistics.median(r.seconds for r in moved), 3)
        for key in ("axis_deg", "rotation_deg"):
            v = np.array([getattr(r, key) for r in moved if getattr(r, key) is not None])
            if len(v):
                summary[f"median_{key}"] = round(float(np.median(v)), 4)
                summary[f"max_{key}"] = round(float(v.max()), 4)
    reasons: dict[str, int] = {}
    for r in runs:
        if not r.moved:
            code = r.reply.split()[1] if len(r.reply.split()) > 1 else "?"
            reasons[code] = reasons.get(code, 0) + 1
    summary["refusals_by_code"] = reasons
    return summary


def print_tables(result: dict[str, Any], out=sys.stdout) -> None:
    w = out.write
    orient = result.get("orient", False)
    extra = (" --orient" if orient else "") + (f" --tilt {result['tilt']:g}" if result.get("tilt") else "")
    w(f"python -m bench guide --scene {result['scene']} --vary {result['vary']} --repeats {result['repeats']}"
      f" --seed {result['seed']}{extra}\n")
    w(f"{'run':>3} {'moved':>5} {'dx mm':>8} {'dy mm':>8} {'dz mm':>8} {'total':>7}"
      + (f" {'axis':>6} {'rot':>6}" if orient else "") + f" {'conf':>5} {'recap':>5}  reason\n")
    for r in result["runs"]:
        e = r["error_mm"]
        cells = [f"{v:8.3f}" for v in e] if e else [f"{'-':>8}"] * 3
        total = f"{r['total_mm']:7.3f}" if r["total_mm"] is not None else f"{'-':>7}"
        if orient:
            total += "".join(f" {r[k]:6.2f}" if r[k] is not None else f" {'-':>6}"
                             for k in ("axis_deg", "rotation_deg"))
        conf = f"{r['confidence']:5.2f}" if r["confidence"] is not None else f"{'-':>5}"
        w(f"{r['run']:>3} {'yes' if r['moved'] else 'no':>5} {' '.join(cells)} {total} {conf} "
          f"{r['recaptures']:>5}  {r['reason'][:90]}\n")
    s = result["summary"]
    w(f"\nsummary: {s['runs']} runs, {s['moved']} moved, {s['refused']} refused "
      f"{s['refusals_by_code'] or ''}, {s['recaptured']} re-captured, "
      f"{s['over_bound']} moved runs over {s['bound_mm']} mm\n")
    if s["moved"]:
        w(f"{'':9}{'median |e|':>10} {'max |e|':>9}\n")
        for axis in "xyz":
            w(f"{axis + ' mm':9}{s[f'median_abs_{axis}_mm']:10.3f} {s[f'max_abs_{axis}_mm']:9.3f}\n")
        w(f"{'total mm':9}{s['median_total_mm']:10.3f} {s['max_total_mm']:9.3f}\n")
        for key, label in (("axis_deg", "axis deg"), ("rotation_deg", "rot deg")):
            if f"median_{key}" in s:
                w(f"{label:9}{s[f'median_{key}']:10.3f} {s[f'max_{key}']:9.3f}\n")
        w(f"median GUIDE cycle {s['median_cycle_s']:.2f} s (capture, detection, two-speed approach)\n")


def plot(result: dict[str, Any], path: str) -> None:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise SystemExit("bench guide: --plot needs matplotlib: .venv/bin/pip install -e '.[bench]'") from None
    runs = result["runs"]
    idx = [r["run"] for r in runs if r["moved"]]
    fig, ax = plt.subplots(figsize=(7, 3.6), dpi=110)
    for k, (axis, marker) in enumerate(zip("XYZ", "os^", strict=True)):
        ax.plot(idx, [r["error_mm"][k] for r in runs if r["moved"]], marker=marker, lw=1, label=f"{axis} error")
    refused = [r["run"] for r in runs if not r["moved"]]
    if refused:
        ax.plot(refused, [0] * len(refused), "kx", ms=8, label="refused (no move)")
    ax.axhline(PAPER_BOUND_MM, color="r", ls="--", lw=0.8)
    ax.axhline(-PAPER_BOUND_MM, color="r", ls="--", lw=0.8, label=f"paper's bound ±{PAPER_BOUND_MM} mm")
    ax.set_xlabel("experiment")
    ax.set_ylabel("guiding error (mm)")
    ax.set_title(f"{result['scene']}, vary {result['vary']} ({len(runs)} runs)")
    ax.set_xlim(0, len(runs) + 1)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2, loc="lower right")
    fig.tight_layout()
    fig.savefig(path)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.repeats < 1:
        print("bench guide: --repeats must be >= 1", file=sys.stderr)
        return 2
    result = asyncio.run(run_bench(args))
    if args.json:
        print(json.dumps(result))
    else:
        print_tables(result)
    if args.plot:
        plot(result, args.plot)
    return 0


if __name__ == "__main__":
    sys.exit(main())
