"""A fake cell for the automatic-calibration tests: the robot model in-process, the virtual
rig with a board station, the paper's rig as the truth and a deliberately rough start."""

from __future__ import annotations

from pathlib import Path

from swpd.config import Settings, replace
from swpd.sim.board_station import Knock, knocked, station, viewing_pose
from swpd.sim.fake import FakeController
from swpd.sim.rig import VirtualStereoRig
from swpd.sim.robot import RobotModel
from swpd.sim.scene import load_scene
from swpd.geometry import Pose
from swpd.stereo.calibration import load as load_calibration

ROOT = Path(__file__).resolve().parents[2]
TRUTH = load_calibration(ROOT / "config" / "calibration.example.yaml")
#: The rough start: the hand-eye 7 mm and ~2 deg off, the focal lengths 2 % off.
ROUGH_KNOCK = Knock(shift_mm=(4.0, -3.0, 5.0), turn_deg=(1.0, -0.8, 1.5), focal_pct=2.0)
ROUGH = knocked(TRUTH, ROUGH_KNOCK)


def fast_settings(**kw) -> Settings:
    """Fast moves (the tests' wall time), the calibration itself as configured."""
    return replace(Settings(), plc__port=0, modbus__port=0, http__port=0, motion__fast_speed_mm_s=800.0,
                   motion__slow_speed_mm_s=200.0, motion__max_speed_mm_s=1000.0,
                   calibration__auto=replace_auto(speed_mm_s=1000.0), **kw)


def replace_auto(**kw):
    import dataclasses

    return dataclasses.replace(Settings().calibration.auto, **kw)


def board_station(settings: Settings):
    b = settings.calibration.board
    return station(b.cols, b.rows, b.square_mm, Pose(*settings.sim.board.pose))


class Cell:
    """Robot model + in-process controller + virtual rig whose truth is ``truth``."""

    def __init__(self, settings: Settings, truth=TRUTH, start_calib=TRUTH, home: Pose | None = None):
        self.settings = settings
        self.board = board_station(settings)
        self.start = viewing_pose(self.board, start_calib, 600.0)
        self.model = RobotModel.ready(home or self.start, max_accel_mm_s2=20000.0)
        self.controller = FakeController(self.model)
        self.camera = VirtualStereoRig(load_scene("line-steel"), truth, self.model.pose, board=self.board)
