"""A cheap daemon for the archive, web and metrics tests: the real service, the real
detection pipeline and calibration, the in-process fake controller, and a camera that
returns one stereo pair rendered (once per scene) by the virtual rig from the scene's
default capture pose, where the robot starts. The renderer's truth is the ground truth.

Not a test module (no test_ prefix); imported by tests/daemon/test_archive*.py,
test_web*.py and test_metrics*.py.
"""

from __future__ import annotations

import asyncio
import functools
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from swpd.camera import StereoCamera, StereoFrame
from swpd.config import Settings, replace
from swpd.plc import parse_reply
from swpd.service import Service
from swpd.sim.fake import FakeController
from swpd.sim.robot import RobotModel
from swpd.stereo.calibration import load as load_calibration

T = 60.0
ROOT = Path(__file__).resolve().parents[2]
CALIB = load_calibration(ROOT / "config" / "calibration.example.yaml")


@dataclass(frozen=True)
class RenderedView:
    pose: object
    left: np.ndarray
    right: np.ndarray
    truth: dict


@functools.cache
def rendered(scene_name: str) -> RenderedView:
    from swpd.sim.render import render_pair
    from swpd.sim.scene import default_capture_pose, load_scene

    scene = load_scene(scene_name)
    pose = default_capture_pose(scene, CALIB)
    r = render_pair(scene, CALIB, pose, seed=0)
    return RenderedView(pose, r.left, r.right, r.truth)


class PairCamera(StereoCamera):
    def __init__(self, view: RenderedView):
        self.view = view
        self.grabs = 0

    async def grab(self) -> StereoFrame:
        self.grabs += 1
        return StereoFrame(self.view.left.copy(), self.view.right.copy(), 0.0, 0.0)


def cell_settings(archive_dir, **kw) -> Settings:
    values = dict(plc__port=0, modbus__port=0, http__port=0,
                  archive__dir=str(archive_dir), motion__fast_speed_mm_s=800.0,
                  motion__slow_speed_mm_s=200.0, motion__max_speed_mm_s=1000.0, motion__recapture_attempts=0)
    return replace(Settings(), **{**values, **kw})


class ObservedCell:
    def __init__(self, settings: Settings, scene: str = "line-steel"):
        self.settings = settings
        self.view = rendered(scene)
        self.model = RobotModel.ready(self.view.pose, max_accel_mm_s2=20000.0)
        self.service = Service(settings, FakeController(self.model), PairCamera(self.view), calib=CALIB)

    async def __aenter__(self):
        await self.service.start()
        return self

    async def __aexit__(self, *exc):
        await self.service.shutdown("test end")

    @property
    def url(self) -> str:
        return self.service.web.url

    async def ask(self, line: str, timeout: float = T):
        reader, writer = await asyncio.wait_for(asyncio.open_connection(*self.service.plc.address), T)
        try:
            writer.write(line.encode() + b"\r\n")
            await writer.drain()
            return parse_reply((await asyncio.wait_for(reader.readline(), timeout)).decode())
        finally:
            writer.close()

    async def archived(self, count: int, timeout: float = 10.0) -> list:
        """The archive's records (newest first) once ``count`` are written to disk."""
        archive = self.service.journal.archive
        loop = asyncio.get_running_loop()
        end = loop.time() + timeout
        while loop.time() < end:
            records = archive.records()
            if len(records) >= count and all(r.stored for r in records[:count]):
                return records
            await asyncio.sleep(0.02)
        raise AssertionError(f"{count} archived jobs expected, got {archive.records()}")


def xyz(text: str) -> np.ndarray:
    return np.array([float(v) for v in text.split(",")])
