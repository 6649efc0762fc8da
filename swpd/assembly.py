"""What `swpd run` starts before the service: the fake cell (sim.enabled) or the real backends.

:class:`Assembly` loads the calibration, starts the fake cell when configured (its
controller servers on ephemeral ports, its virtual rig rendering from the robot model's
pose), makes the controller (swpd.robot.factory) and opens the cameras. A step that cannot
complete raises :class:`StartupError` with one line for the operator.
"""

from __future__ import annotations

from typing import Any

from .camera import CameraError, SimContext, StereoCamera, open_cameras
from .geometry import Pose
from .log import get_logger
from .robot.base import Controller, ControllerError

log = get_logger("swpd.assembly")


class StartupError(Exception):
    """Start-up could not complete; ``str()`` is one line for the operator."""


def capture_pose_of(scene, calib) -> Pose:
    """The scene's default capture pose (the robot starts there in fake mode)."""
    return scene.default_capture_pose(calib)


class Assembly:
    """Everything `swpd run` starts: the fake cell (when sim.enabled), controller, cameras."""

    def __init__(self, settings):
        self.settings = settings
        self.cell = None
        self.calib = None
        self.controller: Controller | None = None
        self.camera: StereoCamera | None = None

    async def build(self) -> None:
        from .stereo.calibration import CalibrationError
        from .stereo.calibration import load as load_calibration

        s = self.settings
        try:
            self.calib = load_calibration(s.calibration_path)
        except CalibrationError as exc:
            raise StartupError(f"calibration: {exc}") from None
        if not self.calib.has_handeye:
            raise StartupError(f"calibration {s.calibration_path}: no hand-eye (R_cam2tool, t_cam2tool); "
                               "the daemon needs it to guide the robot")
        sim_context = None
        overrides = None
        if s.sim.enabled:
            sim_context, overrides = await self._start_cell()
        self.controller = self._make_controller(overrides)
        try:
            if s.sim.external:  # the fake controller is another process: render from the pose read over the link
                from .sim.remote import remote_rig_context

                sim_context = remote_rig_context(s, self.calib, self.controller)
            self.camera = open_cameras(s, sim_context)
        except CameraError as exc:
            raise StartupError(f"cameras: {exc}") from None

    async def _start_cell(self):
        from .sim.fake import FakeCell
        from .sim.scene import SceneError, load_configured_scene

        s = self.settings
        try:
            scene = load_configured_scene(s)
        except SceneError as exc:
            raise StartupError(f"sim.scene: {exc}") from None
        home = capture_pose_of(scene, self.calib)
        self.cell = FakeCell(scene=scene, calib=self.calib, host="127.0.0.1", hses_port=0, es_port=0,
                             serial=s.sim.serial, ready=True, home=home,
                             eserver_dialect=s.sim.eserver_dialect, eserver_keep_alive=s.sim.eserver_keep_alive)
        try:
            await self.cell.start()
        except OSError as exc:
            raise StartupError(f"sim: cannot start the fake controller: {exc}") from None
        addrs = self.cell.addresses
        log.info("fake cell started", scene=s.sim.scene, **{k: v for k, v in addrs.items()})
        # The controller links go to the cell's servers (ephemeral ports, pty), or straight
        # to its model for transport "fake".
        overrides: dict[str, Any] = {"addresses": addrs, "model": self.cell.model}
        if not addrs.get("serial"):
            overrides["serial_device"] = None
        model = self.cell.model
        from .sim.board_station import sim_rig
        from .stereo.calibration import CalibrationError

        try:
            rig = sim_rig(s, self.calib)  # the rig's truth: a knocked bracket differs from the file
        except CalibrationError as exc:
            raise StartupError(f"sim.calibration: {exc}") from None
        return SimContext(scene, rig.true_calib, model.pose, s.sim.seed, board=rig.board), overrides

    def _make_controller(self, overrides) -> Controller:
        s = self.settings
        if s.controller.transport == "fake" and self.cell is None:
            raise StartupError("controller.transport is 'fake' but sim.enabled is false")
        from .robot.factory import make_controller

        try:
            return make_controller(s.controller, overrides=overrides)
        except (ValueError, ControllerError) as exc:
            raise StartupError(f"controller: {exc}") from None

    async def close(self) -> None:
        if self.cell is not None:
            try:
                await self.cell.close()
            except Exception as exc:  # noqa: BLE001 - shutting down; say it and go on
                log.warning("fake cell close failed", error=str(exc))


__all__ = ["Assembly", "StartupError", "capture_pose_of"]
