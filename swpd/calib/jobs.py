"""The daemon's CHECK and CALIBRATE jobs (PLC line protocol; the Modbus map calls the same).

Both run as ordinary jobs of :class:`swpd.service.Service` (one at a time, ABORT holds the
robot and cancels them). CALIBRATE writes the new calibration to ``calibration.path`` (the
old file kept as ``.bak``) and the daemon uses it from the next job on; CHECK compares the
board with the stored prediction and opens or closes the DETECT/GUIDE gate
(:mod:`swpd.calib.gate`).
"""

from __future__ import annotations

import time

import numpy as np

from ..daemon_state import Phase
from ..log import get_logger
from ..plc import PlcError, Reply
from ..stereo.calibration import CalibrationError, StereoCalibration
from . import record
from .autocal import AutoCalError, run_auto
from .check import CheckError, run_check

log = get_logger("swpd.calib")


def _same_calibration(a: StereoCalibration, b: StereoCalibration) -> bool:
    return bool(np.allclose(a.K1, b.K1, atol=1e-6) and np.allclose(a.K2, b.K2, atol=1e-6)
                and a.has_handeye and b.has_handeye and np.allclose(a.t_cam2tool, b.t_cam2tool, atol=1e-6)
                and np.allclose(a.R_cam2tool, b.R_cam2tool, atol=1e-9))


def _check_data(service) -> record.CalibrationRecord:
    from ..stereo.calibration import load

    path = service.settings.calibration_path
    rec = record.load(path)
    if rec is None:
        raise PlcError("NODATA", f"{path} has no check data (board place, check poses): send CALIBRATE "
                       "(or run `swpd calibrate auto`) first")
    try:
        on_disk = load(path)
    except CalibrationError as exc:
        raise PlcError("NODATA", str(exc)) from None
    if not _same_calibration(on_disk, service.calib):
        raise PlcError("NODATA", f"{path} changed since the daemon loaded it: restart the daemon to use it, "
                       "then CHECK")
    return rec


async def check_job(service, job) -> Reply:
    rec = _check_data(service)
    service._set_phase(Phase.CALIBRATION_CHECK)
    try:
        result = await run_check(service.controller, service.camera, service.calib, rec, service.settings,
                                 return_on_cancel=False, poll_s=service.poll_s)
    except CheckError as exc:
        raise PlcError(exc.code, exc.message) from None
    service.last_check = result
    log.info("calibration check", passed=result.passed, error_mm=round(result.error_mm, 3),
             max_mm=round(result.max_mm, 3), limit_mm=result.limit_mm,
             views=[{"name": v.name, "mean_mm": round(v.mean_mm, 3), "why": v.why} for v in result.views])
    if not result.passed:
        service.calib_gate.check_failed(result.error_mm, result.limit_mm, result.at)
        raise PlcError("CALIB", f"check failed: corners {result.error_mm:.2f} mm from where the calibration "
                       f"puts them (limit {result.limit_mm:g} mm, max {result.max_mm:.2f} mm); DETECT and GUIDE "
                       "refuse until CALIBRATE, a passing CHECK or ACCEPT")
    service.calib_gate.check_passed()
    return Reply.okay("CHECK", job=job.id, result="pass", err=result.error_mm, max=result.max_mm,
                      limit=result.limit_mm, views=len(result.used))


async def calibrate_job(service, job) -> Reply:
    service._set_phase(Phase.AUTO_CALIBRATION)
    t0 = time.monotonic()
    try:
        result = await run_auto(service.controller, service.camera, service.calib, service.settings,
                                return_on_cancel=False, poll_s=service.poll_s)
    except AutoCalError as exc:
        raise PlcError(exc.code, exc.message) from None
    path = service.settings.calibration_path
    try:
        backup = record.save(result.calib, result.record, path)
    except CalibrationError as exc:
        raise PlcError("CALIB", f"calibration made but not written: {exc}") from None
    service.calib = result.calib
    service.pipeline.calib = result.calib
    service.calib_gate.recalibrated()
    log.info("calibrated", path=str(path), backup=str(backup) if backup else None, report=result.report_lines())
    s = result.solution
    return Reply.okay("CALIBRATE", job=job.id, views=len(s.used), rms=s.stereo.rms_stereo_px,
                      he_mm=s.residual_mm, he_deg=s.residual_deg, swp_err=result.implied.swp_mm,
                      s=time.monotonic() - t0)


def accept(service, peer) -> Reply:
    was = service.calib_gate.accept()
    log.warning("calibration accepted by the operator", peer=str(peer), overridden=was)
    return Reply.okay("ACCEPT", cal=service.calib_gate.state)


__all__ = ["accept", "calibrate_job", "check_job"]
