"""Virtual cameras for a fake controller running in its own process (``sim.external``).

The cell as it is deployed has two processes: the controller (here ``swpd sim``, the fake
one) and the daemon (``swpd run``) talking to it over HSES / Ethernet Server / serial. With
``sim.external: true`` the daemon starts no fake of its own; its virtual stereo rig renders
the scene from the TCP pose the daemon *reads over its own controller link* — the pose the
detection converts with — so a fault between the two processes (a lost datagram, a killed
link) shows up in the images as it would with real cameras on a real robot.

Only for the fake controller: the config check keeps ``controller.host`` on loopback with
``sim.external`` (rendered images must never guide a real robot).
"""

from __future__ import annotations

from ..camera import CameraError, SimContext


def remote_rig_context(settings, calib, controller) -> SimContext:
    """The rig's context: ``settings.sim.scene`` (the one ``swpd sim --scene`` was started with),
    the calibration, and the pose read over ``controller`` at each grab."""
    from .scene import SceneError, load_configured_scene

    try:
        scene = load_configured_scene(settings)
    except SceneError as exc:
        raise CameraError(f"sim.scene: {exc}") from None
    from ..stereo.calibration import CalibrationError
    from .board_station import sim_rig

    try:
        rig = sim_rig(settings, calib)  # sim.calibration, sim.knock, sim.board: the rig's truth
    except CalibrationError as exc:
        raise CameraError(f"sim.calibration: {exc}") from None
    return SimContext(scene, rig.true_calib, controller.read_position, settings.sim.seed, board=rig.board)


__all__ = ["remote_rig_context"]
