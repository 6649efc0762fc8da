"""Archive benchmark: what keeping a job's record and images costs, and where.

A DETECT's journal hooks run on the daemon's event loop (they only copy references and
build the record's small dicts); the annotated images, the PNG/JPEG encoding, the disk
writes and the pruning run on the archive's worker thread. This measures both for real
DETECT results (a rendered 768x576 pair of ``line-steel`` through the daemon's pipeline),
the bytes an entry takes, and a /metrics exposition.

Run: ``.venv/bin/python bench/bench_archive.py [--jobs N] [--dir D]``.
"""

from __future__ import annotations

import argparse
import asyncio
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from swpd.config import Settings, replace  # noqa: E402
from swpd.journal import Journal  # noqa: E402
from swpd.plc import Reply, Request  # noqa: E402
from swpd.pipeline import Pipeline  # noqa: E402
from swpd.service import Job  # noqa: E402
from swpd.sim.fake import FakeController  # noqa: E402
from swpd.sim.render import render_pair  # noqa: E402
from swpd.sim.robot import RobotModel  # noqa: E402
from swpd.sim.scene import default_capture_pose, load_scene  # noqa: E402
from swpd.stereo.calibration import load as load_calibration  # noqa: E402


def ms(values) -> str:
    return f"median {statistics.median(values):.2f} ms, max {max(values):.2f} ms"


async def run(jobs: int, folder: Path) -> None:
    calib = load_calibration(ROOT / "config" / "calibration.example.yaml")
    scene = load_scene("line-steel")
    pose = default_capture_pose(scene, calib)
    pair = render_pair(scene, calib, pose, seed=0)
    settings = replace(Settings(), archive__dir=str(folder))
    controller = FakeController(RobotModel.ready(pose))
    journal = Journal(settings, calib, controller.link_info)
    await journal.open()
    det = Pipeline(settings, calib).run(pair.left, pair.right, pose)
    on_loop, written = [], []
    for k in range(jobs):
        job = Job(f"bench-{k:04d}", "DETECT", "bench", time.monotonic())
        reply = Reply.okay("DETECT", job=job.id, swp=det.swp_base, conf=det.confidence)
        t0 = time.perf_counter()
        journal.job_started(job, Request("DETECT"))
        journal.captured(pair.left, pair.right, pose, 0.05, det=det)
        journal.detection_used(det)
        journal.job_ended(job, reply, controller)
        on_loop.append((time.perf_counter() - t0) * 1e3)
        record = None
        while record is None or not (folder / "jobs" / record.entry / "record.json").exists():
            await asyncio.sleep(0.001)                  # the write happens on the worker thread
            found = journal.archive.records(1)
            record = found[0] if found and found[0].job == job.id else None
        written.append((time.time() - record.ended) * 1e3)
    t0 = time.perf_counter()
    body = journal.metrics.exposition()
    scrape_ms = (time.perf_counter() - t0) * 1e3
    await journal.close()
    entries = [p for p in (folder / "jobs").iterdir() if p.is_dir()]
    entry_bytes = sum(f.stat().st_size for p in entries for f in p.iterdir()) / len(entries)
    print(f"jobs: {jobs} DETECTs of a 768x576 pair (line-steel), archive.images: all, folder {folder}")
    print(f"on the event loop (hooks of one job): {ms(on_loop)}")
    print("job end -> record.json on disk (final TCP read, annotation, encoding, writes; worker thread): "
          f"{ms(written)}")
    print(f"entry size: {entry_bytes / 1e3:.0f} kB (2 PNG, 2 JPEG, record.json); "
          f"default max_bytes 5 GB holds ~{5e9 / entry_bytes:.0f} entries")
    print(f"/metrics exposition: {scrape_ms:.2f} ms, {len(body)} bytes")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", type=int, default=30)
    parser.add_argument("--dir", type=Path, default=None, help="archive folder (default: a temporary one)")
    args = parser.parse_args()
    if args.dir is not None:
        asyncio.run(run(args.jobs, args.dir))
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        asyncio.run(run(args.jobs, Path(tmp)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
