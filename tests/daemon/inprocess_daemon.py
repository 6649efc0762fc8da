"""The daemon in-process on the fake cell as `swpd run` assembles it (virtual rig, detector,
triangulation, hand-eye): an async context manager the end-to-end tests share."""

from __future__ import annotations

from swpd.assembly import Assembly
from swpd.service import Service


class InProcessDaemon:
    def __init__(self, settings):
        self.settings = settings
        self.assembly = Assembly(settings)

    async def __aenter__(self):
        await self.assembly.build()
        self.service = Service(self.settings, self.assembly.controller, self.assembly.camera,
                               self.assembly.calib)
        await self.service.start()
        self.model = self.assembly.cell.model
        self.capture_pose = self.model.pose()     # where the robot stood when the daemon started
        return self

    async def __aexit__(self, *exc):
        await self.service.shutdown("test end")
        await self.assembly.close()
