"""Daemon figures in fake mode: DETECT latency split (capture, detection, triangulation) and
the GUIDE cycle time, through the daemon's own code path and PLC socket.

The fake cell runs in-process with the default config's link (HSES over loopback UDP to
the fake controller) and the virtual rig renders 768x576 pairs of the configured scene.
"Capture" includes the two pose reads that bracket the grab and the rendering of the pair,
so it measures the simulator more than a real camera; "detection" is detect_pair on both
images; "triangulation" is the midpoint triangulation, its checks and the hand-eye
transform. The GUIDE cycle is measured from the GUIDE line sent to its OK reply at the
configured speeds (motion.fast_speed_mm_s / slow_speed_mm_s), the robot being sent back
to the capture pose between cycles.

    .venv/bin/python bench/bench_daemon.py [--detects N] [--guides N] [--scene NAME] [--fake-link]
"""

from __future__ import annotations

import argparse
import asyncio
import statistics
import sys
import time

import numpy as np


def _stats(values):
    v = list(values)
    return (statistics.median(v), min(v), max(v)) if v else (float("nan"),) * 3


async def _bench(args) -> int:
    from swpd import config, log

    log.configure("json", "warning")   # before the daemon modules bind their loggers
    from swpd.plc import parse_reply
    from swpd.assembly import Assembly, StartupError
    from swpd.service import Service
    from swpd.sim.render import render_pair

    settings = config.replace(config.load(args.config), plc__port=0, modbus__port=0, http__port=0, sim__enabled=True)
    if args.scene:
        settings = config.replace(settings, sim__scene=args.scene)
    if args.fake_link:
        settings = config.replace(settings, controller__transport="fake")
    assembly = Assembly(settings)
    try:
        await assembly.build()
        service = Service(settings, assembly.controller, assembly.camera, assembly.calib)
        await service.start()
    except StartupError as exc:
        print(f"bench_daemon: {exc}", file=sys.stderr)
        await assembly.close()
        return 2
    model = assembly.cell.model
    capture_pose = model.pose()
    truth = render_pair(assembly.cell.scene, assembly.calib, capture_pose).truth
    swp_true = np.asarray(truth["swp_base_mm"], float)
    try:
        reader, writer = await asyncio.open_connection(*service.plc.address)

        async def ask(line):
            t0 = time.perf_counter()
            writer.write(line.encode() + b"\r\n")
            await writer.drain()
            rep = parse_reply((await asyncio.wait_for(reader.readline(), 300)).decode())
            return rep, time.perf_counter() - t0

        rows = {"capture": [], "detection": [], "triangulation": [], "round trip": []}
        errors = []
        failures: list[str] = []
        for _ in range(args.detects):
            rep, rt = await ask("DETECT")
            if not rep.ok:
                failures.append(rep.line())
                continue
            det = service.stored  # the detection this DETECT stored
            for k in ("capture", "detection", "triangulation"):
                rows[k].append(det.timings_ms[k])
            rows["round trip"].append(rt * 1e3)
            errors.append(float(np.linalg.norm(det.swp_base - swp_true)))

        cycles, fast, slow, guide_err = [], [], [], []
        for _ in range(args.guides):
            rep, rt = await ask("GUIDE")
            if not rep.ok:
                failures.append(rep.line())
                continue
            cycles.append(rt)
            fast.append(service.last_guide.fast.duration_s)
            slow.append(service.last_guide.slow.duration_s)
            guide_err.append(float(np.linalg.norm(model.pose().xyz - swp_true)))
            # back to the capture pose for the next cycle (outside the daemon, like the PLC would)
            model.move_linear(capture_pose, settings.motion.max_speed_mm_s)
            while model.is_moving:
                await asyncio.sleep(0.02)
        writer.close()
    finally:
        await service.shutdown("bench end")
        await assembly.close()

    link = assembly.controller.link_info().transport if assembly.controller else "?"
    print(f"swpd daemon benchmark: scene {settings.sim.scene}, link {link}, "
          f"{settings.cameras.left.width}x{settings.cameras.left.height} virtual rig")
    print()
    print(f"DETECT latency over {len(errors)} of {args.detects} jobs that found the SWP (ms)")
    print(f"{'part':<16}{'median':>10}{'min':>10}{'max':>10}")
    for k, v in rows.items():
        med, lo, hi = _stats(v)
        print(f"{k:<16}{med:>10.1f}{lo:>10.1f}{hi:>10.1f}")
    med_det = _stats(rows["detection"])[0]
    print(f"detection part {'<' if med_det < 100 else '>='} 100 ms (median {med_det:.1f} ms)")
    if errors:
        print(f"SWP error vs truth: median {statistics.median(errors):.3f} mm, max {max(errors):.3f} mm")
    print()
    m = settings.motion
    print(f"GUIDE cycle over {len(cycles)} of {args.guides} jobs (s), fast {m.fast_speed_mm_s:g} mm/s, slow {m.slow_speed_mm_s:g} mm/s, "
          f"standoff {m.approach_standoff_mm:g} mm")
    print(f"{'part':<16}{'median':>10}{'min':>10}{'max':>10}")
    for name, v in (("cycle", cycles), ("fast move", fast), ("slow move", slow)):
        med, lo, hi = _stats(v)
        print(f"{name:<16}{med:>10.3f}{lo:>10.3f}{hi:>10.3f}")
    if guide_err:
        print(f"torch error vs true SWP: median {statistics.median(guide_err):.3f} mm, max {max(guide_err):.3f} mm")
    if failures:
        print()
        print(f"{len(failures)} job(s) failed:")
        for f in failures:
            print(f"  {f}")
    return 0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description="DETECT latency split and GUIDE cycle time in fake mode")
    p.add_argument("--config", help="config file (default: config/swpd.yaml)")
    p.add_argument("--detects", type=int, default=10)
    p.add_argument("--guides", type=int, default=3)
    p.add_argument("--scene", help="scene name (default: sim.scene of the config)")
    p.add_argument("--fake-link", action="store_true", help="in-process controller instead of HSES")
    args = p.parse_args(sys.argv[1:] if argv is None else argv)
    return asyncio.run(_bench(args))


if __name__ == "__main__":
    sys.exit(main())
