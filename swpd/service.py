"""The daemon: PLC requests in, stereo capture, detection, guided motion, systemd out.

One asyncio loop. Start-up: load the calibration, open the cameras, connect the
controller, listen for PLCs, then ``READY=1``. A PLC request that starts a job (DETECT,
GUIDE, WATCH, LEAVE) gets a job id (bound into every log line of the job) and runs as its
own task; one job at a time, the others get ``ERR BUSY``. ABORT holds the robot first and
then cancels the job (whose own reply becomes ``ERR ABORTED``). The watchdog is pinged at
half of ``WatchdogSec`` by a task of the same loop, so a blocked loop stops the pings and
systemd restarts the daemon. SIGTERM (and SIGINT, SIGHUP): ``STOPPING=1``, stop listening, end the job safely
(a move is aborted with the robot held; a detection is given a moment to finish), close
everything, exit 0.

Detection runs in a worker thread (pure numpy/OpenCV), so the loop keeps answering
STATUS, ABORT and the watchdog during it.
"""

from __future__ import annotations

import asyncio
import itertools
import signal
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import handoff, motion
from .assembly import Assembly, StartupError, capture_pose_of
from .camera import CameraError, StereoCamera
from .daemon_state import DaemonLifecycle, DaemonState, JobPhase, Phase, approach, recapture
from .errors import CodedError
from .geometry import Pose
from .journal import Journal
from .log import RateLimited, bind_job, get_logger
from .modbus.daemon import modbus_for
from .pipeline import Detection, Pipeline
from .plc import JOB_COMMANDS, Peer, PlcError, PlcServer, Reply, Request
from .recipes import Recipe, RecipeError, book_for
from .robot.base import Controller, ControllerError
from .robot.transaction import HoldReport, transactions_for
from . import seamguide
from .seamguide import SeamGuideRefused
from .systemd import Notifier
from .vision import stepfit
from .web import WebServer

log = get_logger("swpd.service")

#: A capture is refused when the robot moved more than this between the pose reads that
#: bracket it (the pose would not be the one the images were taken at).
CAPTURE_STILL_MM = 0.5
#: On SIGTERM a running DETECT is given this long to finish before it is cancelled.
SHUTDOWN_DETECT_GRACE_S = 5.0
#: How long ABORT / shutdown waits for a cancelled job to wind down (hold included).
JOB_END_TIMEOUT_S = 5.0
#: How long STATUS waits for the robot status before answering robot=unknown.
STATUS_WAIT_S = 2.0


# ---------------------------------------------------------------------------------------
# Jobs


@dataclass
class Job:
    id: str
    command: str
    peer: str
    started: float
    task: asyncio.Task | None = None
    phase: JobPhase = JobPhase(Phase.STARTING)   # set by Service._set_phase only
    cancel_code: str | None = None     # ABORTED / SHUTDOWN once cancelled
    cancel_note: str = ""
    holding: asyncio.Future | None = None  # the hold tried when it was cancelled (a HoldReport)
    recipe: Recipe | None = None       # DETECT / GUIDE: the part recipe selected


def _consume_exception(fut: asyncio.Future) -> None:
    """Mark a background read's failure as seen (it is counted by the link, not lost)."""
    if not fut.cancelled():
        fut.exception()


def _r(v: float) -> float:
    return round(float(v), 3)


def _rxyz(p: Pose) -> list[float]:
    """The torch orientation of a reply (Yaskawa Rx, Ry, Rz deg: R = Rz Ry Rx, fixed axes)."""
    return [p.rx, p.ry, p.rz]


class Service:
    """The daemon's state and request handling; see the module docstring."""

    def __init__(
        self,
        settings,
        controller: Controller,
        camera: StereoCamera,
        calib,
        *,
        notifier: Notifier | None = None,
        pipeline: Pipeline | None = None,
        poll_s: float = 0.01,
    ):
        self.settings = settings
        self.journal = Journal(settings, calib, lambda: self.controller.link_info())
        self.controller = self.journal.metrics.timed(controller)   # round trips by link, for /metrics
        self.camera = camera
        self.calib = calib
        self.notifier = notifier or Notifier({})
        self.pipeline = pipeline or Pipeline(settings, calib)
        self.poll_s = poll_s
        self.plc = PlcServer(settings.plc, self.handle)
        self.web = WebServer(settings.http, self)
        self.recipes = book_for(settings)
        self.modbus = modbus_for(self)   # the same handler: one job at a time across both
        self.lifecycle = DaemonLifecycle()   # the only place the state changes (swpd.daemon_state)
        self.job: Job | None = None
        self._ids = itertools.count(1)
        self._id_prefix = time.strftime("%H%M%S")
        self.last: str = "-"            # the last job's outcome, for STATUS
        self.stored: Detection | None = None   # the last sure detection (WATCH uses its EWP)
        self.approach_dir: np.ndarray | None = None  # from the last GUIDE (LEAVE follows it)
        self.seam_path = None                   # the last SEAM's swpd.seampath.SeamPath (SEAM i reads it)
        self._watchdog_task: asyncio.Task | None = None
        self.watchdog_pings = 0
        self.last_guide: motion.GuideResult | None = None
        self.results: list[dict] = []   # every job's outcome, most recent last (read by tests)
        self._status_read: asyncio.Future | None = None
        self._status_bug_log = RateLimited(log, "STATUS: robot status read raised an unexpected error",
                                           10.0, level="error")
        from .calib.gate import CalibrationGate

        self.calib_gate = CalibrationGate.from_settings(settings.calibration.check)
        self.last_check = None          # the last CHECK's result (swpd.calib.check.CheckResult)

    # -- life cycle --------------------------------------------------------------------

    async def start(self) -> None:
        """Vision kernels, cameras, controller, PLC socket, then READY=1. StartupError with one line."""
        self.notifier.status("starting: vision")
        # the compiled fit kernels load (or compile) now, not in the first job's time
        t0 = time.monotonic()
        await asyncio.to_thread(stepfit.warm_up)
        log.info("vision kernels loaded", seconds=round(time.monotonic() - t0, 2))
        if stepfit.CACHE_MISSING:
            log.warning("vision kernels are compiled at every start: no writable numba cache folder "
                        "(set NUMBA_CACHE_DIR; the systemd unit uses /var/cache/swpd)")
        self.notifier.status("starting: cameras")
        try:
            await self.camera.open()
        except CameraError as exc:
            raise StartupError(f"cameras: {exc}") from None
        self.notifier.status("starting: controller")
        try:
            await self.controller.connect()
            st = await self.controller.read_status()
            pos = await self.controller.read_position()
        except (ControllerError, OSError, asyncio.TimeoutError) as exc:
            await self.camera.close()
            raise StartupError(f"controller ({self.controller.name}): {exc or type(exc).__name__}") from None
        try:
            await self.plc.start()
        except OSError as exc:
            await self.camera.close()
            await self.controller.close()
            raise StartupError(
                f"PLC socket {self.settings.plc.host}:{self.settings.plc.port}: {exc.strerror or exc}"
            ) from None
        await self._start_modbus()
        await self.journal.open()
        await self.web.start()
        self.lifecycle.to(DaemonState.IDLE)
        self.journal.changed()
        host, port = self.plc.address
        info = self.controller.link_info()
        log.info("ready", plc=f"{host}:{port}", link=info.transport, servo_on=st.servo_on,
                 tcp=[_r(v) for v in pos.as_list()])
        self.notifier.ready(self._status_line())
        interval = self.notifier.watchdog_interval_s
        if interval:
            self._watchdog_task = asyncio.create_task(self._watchdog(interval))

    async def _start_modbus(self) -> None:
        if self.modbus is None:
            return
        try:
            await self.modbus.start()
        except (OSError, RuntimeError):   # pymodbus says RuntimeError when it cannot listen
            await self.plc.close()
            await self.camera.close()
            await self.controller.close()
            m = self.settings.modbus
            raise StartupError(f"Modbus socket {m.host}:{m.port}: cannot listen (port in use, "
                               "or not an address of this machine)") from None
        log.info("modbus listening", modbus="%s:%d" % self.modbus.address)

    async def serve(self, stop: asyncio.Event, why=lambda: "stop requested") -> None:
        """Run until ``stop`` is set, then shut down safely."""
        await stop.wait()
        await self.shutdown(why())

    async def shutdown(self, why: str = "SIGTERM") -> None:
        if self.state is DaemonState.STOPPED:
            return
        log.info("stopping", why=why)
        self.lifecycle.to(DaemonState.STOPPING)
        self.notifier.stopping(f"stopping ({why})")
        await self.plc.stop_listening()
        job = self.job
        if job is not None and job.task is not None and not job.task.done():
            if job.command == "DETECT":
                # No motion: let it finish so its PLC gets the answer.
                await asyncio.wait({job.task}, timeout=SHUTDOWN_DETECT_GRACE_S)
            if not job.task.done():
                await self._cancel_job(job, "SHUTDOWN", f"daemon stopping on {why}",
                                       hold=job.command in ("GUIDE", "LEAVE"))
        if self._watchdog_task is not None:
            self._watchdog_task.cancel()
        await self.plc.close()
        if self.modbus is not None:
            await self.modbus.close()
        await self.web.close()
        await self.camera.close()
        await self.journal.close()
        await self.controller.close()
        self.notifier.close()
        self.lifecycle.to(DaemonState.STOPPED)
        log.info("stopped")

    async def _watchdog(self, interval: float) -> None:
        """WATCHDOG=1 every ``interval`` while the loop turns on time and the PLC socket serves."""
        loop = asyncio.get_running_loop()
        while True:
            t0 = loop.time()
            await asyncio.sleep(interval)
            lag = loop.time() - t0 - interval
            if lag > interval:
                log.warning("event loop was blocked; watchdog ping skipped", lag_s=round(lag, 2))
                continue
            if not self.plc.is_serving():
                log.error("PLC socket not serving; watchdog ping skipped")
                continue
            if self.notifier.watchdog():
                self.watchdog_pings += 1

    def _status_line(self) -> str:
        host, port = self.plc.address if self.plc.is_serving() else (self.settings.plc.host, self.settings.plc.port)
        if self.job is not None:
            return f"job {self.job.id} {self.job.command}: {self.job.phase}; PLC {host}:{port}"
        return f"{self.state}; PLC {host}:{port}; link {self.controller.link_info().transport}; last {self.last}"

    @property
    def state(self) -> DaemonState:
        """The daemon's state; it changes only through ``self.lifecycle`` (swpd.daemon_state)."""
        return self.lifecycle.state

    def _set_phase(self, phase: Phase | JobPhase) -> None:
        """The running job's phase: a :class:`Phase` member (with its number or leg, a JobPhase)."""
        phase = JobPhase.of(phase)
        if self.job is not None:
            self.job.phase = phase
            self.journal.changed()
            log.info("phase", phase=str(phase))
            self.notifier.status(self._status_line())

    # -- requests ----------------------------------------------------------------------

    async def handle(self, request: Request, peer: Peer) -> Reply:
        if request.command == "SEAM" and request.args:  # SEAM i: a point of the stored seam, no job
            try:
                return Reply.okay("SEAM", **seamguide.point_fields(self.seam_path, request.args[0]))
            except SeamGuideRefused as exc:
                raise PlcError(exc.code, exc.message) from None
        if request.command in JOB_COMMANDS:
            return await self._run_job(request, peer)
        if request.command == "PING":
            return Reply.okay("PING", state=self.state)
        if request.command == "STATUS":
            return await self._status()
        if request.command == "ABORT":
            return await self._abort(peer)
        if request.command == "RESET":
            return await self._reset()
        if request.command == "ACCEPT":
            from .calib.jobs import accept

            return accept(self, peer)
        raise PlcError("UNKNOWN", f"{request.command} is not handled")  # pragma: no cover

    async def _status(self) -> Reply:
        robot = "unknown"
        # The read goes on after STATUS has answered "unknown" (shielded), so that a failing
        # link's failure is counted towards failover; one such read at a time.
        if self._status_read is None or self._status_read.done():
            self._status_read = asyncio.ensure_future(self.controller.read_status())
            self._status_read.add_done_callback(_consume_exception)
        try:
            st = await asyncio.wait_for(asyncio.shield(self._status_read), STATUS_WAIT_S)
            robot = ("alarm" if st.alarm or st.error else "held" if st.held
                     else "servo_off" if not st.servo_on else "moving" if st.running else "ready")
        except (ControllerError, asyncio.TimeoutError):
            pass
        except Exception as exc:  # noqa: BLE001 - a backend bug must not turn STATUS into ERR INTERNAL
            self._status_bug_log.note(error=f"{type(exc).__name__}: {exc}")
        info = self.controller.link_info()
        s = self.stored
        return Reply.okay(
            "STATUS", state=self.state, job=self.job.id if self.job else None,
            cmd=self.job.command if self.job else None, phase=self.job.phase if self.job else None,
            recipe=self.job.recipe.label if self.job and self.job.recipe else None,
            link=info.transport, failovers=info.failovers, robot=robot, last=self.last,
            swp=s.swp_base if s else None, ewp=s.ewp_base if s is not None and s.ewp_base is not None else None,
            cal=self.calib_gate.state,
        )

    async def _abort(self, peer: Peer) -> Reply:
        """Hold on every link, then cancel the job; OK only when a link confirmed the hold."""
        job = self.job
        if job is None:
            report = await motion.hold_robot(self.controller, f"ABORT from {peer}")
            log.info("abort with no job", peer=str(peer), held=report.confirmed)
        else:
            report = await self._cancel_job(job, "ABORTED", f"ABORT from {peer}", hold=True)
        if not report.confirmed:
            what = "no job" if job is None else f"job {job.id} ({job.command}) cancelled"
            raise PlcError("ROBOT", f"ABORT: {what}, but the hold was not confirmed: {report.text()}")
        if job is None:
            return Reply.okay("ABORT", job=None, held=True)
        return Reply.okay("ABORT", job=job.id, cmd=job.command, held=True)

    async def _cancel_job(self, job: Job, code: str, note: str, hold: bool) -> HoldReport:
        """Hold first (the robot stops now, whatever the job is doing), then cancel the job."""
        job.cancel_code, job.cancel_note = code, note
        report = HoldReport(held_on=(), failures=(("-", "no hold asked"),))
        with bind_job(job.id, command=job.command):
            log.warning("cancelling job", code=code, why=note)
            if hold:
                job.holding = asyncio.ensure_future(motion.hold_robot(self.controller, note))
                report = await asyncio.shield(job.holding)
            if job.task is not None and not job.task.done():
                job.task.cancel()
                await asyncio.wait({job.task}, timeout=JOB_END_TIMEOUT_S)
        if self.job is job and job.task is not None and job.task.done():
            self.job = None
            self.lifecycle.job_ended()
        return report

    async def _reset(self) -> Reply:
        if self.job is not None:
            raise PlcError("BUSY", f"job {self.job.id} ({self.job.command}) in progress; ABORT it first")
        not_yet = await transactions_for(self.controller).release_check()
        if not_yet:
            raise PlcError("HELD", f"RESET: {not_yet}")
        try:
            await self.controller.reset_alarm()
            await self.controller.hold(False)
            st = await self.controller.read_status()
            if not st.servo_on:
                await self.controller.servo(True)
                st = await self.controller.read_status()
        except ControllerError as exc:
            raise PlcError("ROBOT", f"RESET: {exc}") from None
        log.info("reset", servo_on=st.servo_on, held=st.held, alarm=st.alarm)
        self.notifier.status(self._status_line())
        return Reply.okay("RESET", servo=st.servo_on, held=st.held, alarm=st.alarm or st.error)

    async def _run_job(self, request: Request, peer: Peer) -> Reply:
        if self.state is not DaemonState.IDLE or self.job is not None:
            if self.job is not None:
                raise PlcError("BUSY", f"job {self.job.id} ({self.job.command}) in progress")
            raise PlcError("NOTREADY", f"daemon is {self.state}")
        recipe = self._recipe_for(request)
        job = Job(f"{self._id_prefix}-{next(self._ids):04d}", request.command, str(peer), time.monotonic(),
                  recipe=recipe)
        self.job = job
        self.lifecycle.to(DaemonState.BUSY)
        job.task = asyncio.create_task(self._job_body(job, request))
        try:
            await asyncio.wait({job.task})
        except asyncio.CancelledError:
            # Our request task is being torn down (server closing): the job must not outlive it.
            await self._cancel_job(job, "SHUTDOWN", "request cancelled", hold=job.command in ("GUIDE", "LEAVE"))
            raise
        finally:
            if self.job is job:
                self.job = None
                self.lifecycle.job_ended()
        if job.holding is not None:  # the reply says whether the cancelling hold was confirmed
            await asyncio.wait({job.holding})
        reply = self._job_reply(job)
        self.last = f"{job.id}:{job.command}:" + ("OK" if reply.ok else reply.code)
        elapsed = time.monotonic() - job.started
        with bind_job(job.id, command=job.command):
            (log.info if reply.ok else log.warning)("job done", reply=reply.line(), elapsed_s=round(elapsed, 3))
        self.results.append({"job": job.id, "command": job.command, "reply": reply.line(), "elapsed_s": elapsed})
        self.journal.job_ended(job, reply, self.controller)
        del self.results[:-50]
        self.notifier.status(self._status_line())
        return reply

    def _recipe_for(self, request: Request) -> Recipe | None:
        """DETECT / GUIDE: the recipe named by the argument (0 or none: the default)."""
        if request.command not in ("DETECT", "GUIDE"):
            return None
        number = request.args[0] if request.args else 0
        if number != int(number):
            raise PlcError("RECIPE", f"recipe {number:g} is not a whole number")
        try:
            return self.recipes.get(int(number))
        except RecipeError as exc:
            raise PlcError("RECIPE", str(exc)) from None

    def _job_reply(self, job: Job) -> Reply:
        task = job.task
        assert task is not None
        # A job that failed on its own while being cancelled (it saw the hold ABORT sent
        # before the cancellation reached it) is reported as cancelled: that is what held it.
        if task.cancelled() or (job.cancel_code is not None and task.exception() is not None):
            code = job.cancel_code or "ABORTED"
            hold = ""
            if job.holding is not None and job.holding.done() and not job.holding.cancelled():
                hold = f"; {job.holding.result().text()}"
            return Reply.err(code, f"{job.command} {job.id} cancelled ({job.cancel_note or 'aborted'}){hold}")
        exc = task.exception()
        if exc is None:
            return task.result()
        if isinstance(exc, CodedError):   # PlcError, MotionError, the calibration's (swpd.errors)
            return Reply.err(exc.code, f"{job.command} {job.id}: {exc.message}")
        if isinstance(exc, CameraError):
            return Reply.err("CAMERA", f"{job.command} {job.id}: {exc}")
        if isinstance(exc, ControllerError):
            return Reply.err("ROBOT", f"{job.command} {job.id}: {exc}")
        with bind_job(job.id, command=job.command):
            log.error("job failed unexpectedly", error=f"{type(exc).__name__}: {exc}",
                      exc_info=(type(exc), exc, exc.__traceback__))
        return Reply.err("INTERNAL", f"{job.command} {job.id}: {type(exc).__name__}: {exc}")

    async def _job_body(self, job: Job, request: Request) -> Reply:
        with bind_job(job.id, command=job.command):
            log.info("job start", peer=job.peer, args=list(request.args))
            self.journal.job_started(job, request)
            self.notifier.status(self._status_line())
            if job.command in ("DETECT", "GUIDE"):
                self._refuse_if_calibration_doubtful()
            if job.command == "DETECT":
                return await self._do_detect(job)
            if job.command == "GUIDE":
                return await self._do_guide(job)
            if job.command in ("CHECK", "CALIBRATE"):
                from .calib import jobs

                return await (jobs.check_job if job.command == "CHECK" else jobs.calibrate_job)(self, job)
            if job.command == "WATCH":
                return await self._do_watch(job, request.args[0] if request.args
                                        else self.settings.motion.watch_timeout_s)
            if job.command == "LEAVE":
                return await self._do_leave(job, request.args[0] if request.args else None)
            if job.command == "SEAM":
                return await self._do_seam(job)
            raise PlcError("UNKNOWN", job.command)  # pragma: no cover

    # -- the jobs ----------------------------------------------------------------------

    def _refuse_if_calibration_doubtful(self) -> None:
        """A failed or due calibration check refuses DETECT/GUIDE (swpd.calib.gate)."""
        why = self.calib_gate.refusal()
        if why is not None:
            raise PlcError("CALIB", why)
        self.calib_gate.count_job()

    async def check(self, peer: Peer | str = "modbus") -> Reply:
        """CHECK as a job (one at a time, like a PLC line); for other front ends (Modbus)."""
        return await self._run_job(Request("CHECK"), peer)

    async def calibrate(self, peer: Peer | str = "modbus") -> Reply:
        """CALIBRATE as a job (one at a time, like a PLC line); for other front ends (Modbus)."""
        return await self._run_job(Request("CALIBRATE"), peer)

    async def capture_and_detect(self) -> Detection:
        """Read the pose, grab the pair, re-read the pose (robot must be still), detect."""
        from .stereo.uncertainty import too_uncertain

        self._set_phase(Phase.CAPTURE)
        t0 = time.perf_counter()
        try:
            st = await self.controller.read_status()
            # In handoff mode "write" the robot's own job is running (waiting for the result
            # variable), so its running bit is expected: the two pose reads around the grab
            # still refuse a robot that moves.
            job_waits = self.job is not None and self.job.recipe is not None and self.job.recipe.handoff.mode == "write"
            if st.running and not job_waits:
                raise PlcError("BUSY", "the robot is moving; a capture needs it still")
            pose = await self.controller.read_position()
        except ControllerError as exc:
            raise PlcError("ROBOT", f"cannot read the capture pose: {exc}") from None
        frame = await self.camera.grab()
        try:
            pose_after = await self.controller.read_position()
        except ControllerError as exc:
            raise PlcError("ROBOT", f"cannot read the capture pose: {exc}") from None
        moved = float(np.linalg.norm(pose_after.xyz - pose.xyz))
        if moved > CAPTURE_STILL_MM:
            raise PlcError("ROBOT", f"the robot moved {moved:.2f} mm during the capture")
        t1 = time.perf_counter()
        self._set_phase(Phase.DETECTION)
        recipe = self.job.recipe if self.job is not None else None
        # only a recipe naming a joint passes vision settings (other pipelines keep 3 arguments)
        extra = {"vision": recipe.vision_settings(self.settings.vision)} if recipe and recipe.joint else {}
        try:
            det = await asyncio.to_thread(self.pipeline.run, frame.left, frame.right, pose, **extra)
        except PlcError as exc:
            self.journal.captured(frame.left, frame.right, pose, t1 - t0, refused=exc)
            raise
        det.timings_ms["capture"] = (t1 - t0) * 1e3
        # The refusal rules are applied here, whatever pipeline produced the result.
        det.doubt = det.doubt or motion.check_detection(
            det.confidence, det.ray_gap_mm, det.epipolar_px, self.settings.motion, self.settings.stereo
        ) or too_uncertain(det.uncertainty_mm, self.settings.stereo)
        self.journal.captured(frame.left, frame.right, pose, t1 - t0, det=det)
        log.info("detected", swp=[_r(v) for v in det.swp_base], conf=round(det.confidence, 3),
                 ray_gap_mm=round(det.ray_gap_mm, 3), epipolar_px=round(det.epipolar_px, 3),
                 uncertainty_mm=round(det.uncertainty_mm, 3),
                 ewp=None if det.ewp_base is None else [_r(v) for v in det.ewp_base],
                 doubt=det.doubt, capture_pose=[_r(v) for v in pose.as_list()],
                 timings_ms={k: round(v, 1) for k, v in det.timings_ms.items()})
        return det

    def _detection_fields(self, det: Detection) -> dict[str, Any]:
        return dict(swp=det.swp_base, ewp=det.ewp_base, conf=det.confidence,
                    gap=det.ray_gap_mm, epi=det.epipolar_px, unc=det.uncertainty_mm)

    async def _do_detect(self, job: Job) -> Reply:
        recipe = job.recipe or self.recipes.get(0)
        self.stored = None
        return await self._with_handoff(recipe, lambda: self._detect_body(job, recipe))

    async def _detect_body(self, job: Job, recipe: Recipe) -> Reply:
        await self._check_at_capture_pose(recipe)
        det = await self.capture_and_detect()
        if det.doubt:
            raise PlcError("DOUBT", det.doubt)
        self._refuse_misplaced(recipe, det)
        self.stored = det
        self.journal.detection_used(det)
        torch = await self._torch_at_swp(recipe, det)
        handed = await self._hand_off(recipe, det, torch)
        return Reply.okay("DETECT", job=job.id, recipe=recipe.label, **self._detection_fields(det),
                          ms=sum(det.timings_ms.values()), **torch.fields(), **handed)

    async def _do_guide(self, job: Job) -> Reply:
        recipe = job.recipe or self.recipes.get(0)
        self.stored = None
        self.approach_dir = None
        body = self._guide_write_only if recipe.handoff.mode == "write" else self._guide_body
        return await self._with_handoff(recipe, lambda: body(job, recipe))

    async def _guide_body(self, job: Job, recipe: Recipe) -> Reply:
        m = recipe.motion_settings(self.settings.motion)
        await motion.ensure_can_move(self.controller)   # a held robot: say so before capturing
        await self._go_to_capture_pose(recipe, m)
        det, recaptures, cp = await self._sure_detection_for_guide()
        self._refuse_misplaced(recipe, det)              # before any move towards the part
        self.stored = det
        self.journal.detection_used(det)
        # The torch keeps the orientation it had when GUIDE came (the first capture pose), or,
        # with seam.orient_torch, ends in the seam frame's torch pose (swpd.seamguide).
        torch = await self._torch_at_swp(recipe, det, keep=cp)
        target = torch.pose
        handed = await self._hand_off(recipe, det, torch, m)
        self.journal.move_target(target)
        result = await motion.guide(self.controller, target, m, poll_s=self.poll_s,
                                    on_phase=lambda leg: self._set_phase(approach(leg)),
                                    orient=torch.oriented)
        self.approach_dir = result.plan.direction
        self.last_guide = result
        self.journal.guided(result)
        return Reply.okay("GUIDE", job=job.id, recipe=recipe.label, **self._detection_fields(det),
                          at=result.reached.xyz, rxyz=_rxyz(result.reached), err=result.error_mm,
                          s=time.monotonic() - job.started, recaptures=recaptures, **torch.fields(), **handed)

    async def _guide_write_only(self, job: Job, recipe: Recipe) -> Reply:
        """Handoff mode ``write``: the robot's own job moves, so swpd never does (no re-capture)."""
        m = recipe.motion_settings(self.settings.motion)
        det = await self.capture_and_detect()
        if det.doubt:
            raise PlcError("DOUBT", f"not handing over: {det.doubt}")
        self._refuse_misplaced(recipe, det)
        self.stored = det
        self.journal.detection_used(det)
        torch = await self._torch_at_swp(recipe, det)
        handed = await self._hand_off(recipe, det, torch, m)
        self.approach_dir = motion.plan_approach(torch.pose, m.approach_standoff_mm).direction
        try:
            at = await self.controller.read_position()
        except ControllerError as exc:
            raise PlcError("ROBOT", f"cannot read the robot position: {exc}") from None
        return Reply.okay("GUIDE", job=job.id, recipe=recipe.label, **self._detection_fields(det),
                          at=at.xyz, s=time.monotonic() - job.started, recaptures=0, **torch.fields(), **handed)

    # -- recipes and the handoff to the robot job ---------------------------------------

    @staticmethod
    def _refuse_misplaced(recipe: Recipe, det: Detection) -> None:
        why = recipe.misplaced(det.swp_base)
        if why:
            raise PlcError("MISPLACED", why)

    async def _check_at_capture_pose(self, recipe: Recipe) -> None:
        """DETECT never moves: with a fixed capture pose the robot must already be there."""
        if recipe.capture_pose == "current":
            return
        from .recipes import AT_CAPTURE_POSE_DEG, AT_CAPTURE_POSE_MM

        want = Pose(*recipe.capture_pose)
        try:
            pos = await self.controller.read_position()
        except ControllerError as exc:
            raise PlcError("ROBOT", f"cannot read the robot position: {exc}") from None
        off = float(np.linalg.norm(pos.xyz - want.xyz))
        turn = motion.rotation_deg(pos, want)
        if off > AT_CAPTURE_POSE_MM or turn > AT_CAPTURE_POSE_DEG:
            raise PlcError("RECIPE", f"the robot is {off:.1f} mm / {turn:.1f} deg from recipe {recipe.label}'s "
                           "capture pose; DETECT does not move (GUIDE does)")

    async def _go_to_capture_pose(self, recipe: Recipe, m) -> None:
        if recipe.capture_pose == "current":
            return
        self._set_phase(Phase.TO_CAPTURE_POSE)
        await motion.move_to(self.controller, Pose(*recipe.capture_pose), m, m.fast_speed_mm_s,
                             f"recipe {recipe.label} capture pose", absolute=True, poll_s=self.poll_s)

    async def _with_handoff(self, recipe: Recipe, body):
        return await handoff.around_job(self.controller, recipe, body)

    async def _hand_off(self, recipe: Recipe, det: Detection, torch: seamguide.TorchAtSwp, m=None) -> dict[str, Any]:
        """Write the result for the robot job (write / both); the reply's ``vars`` fields."""
        if not recipe.writes_variables:
            return {}
        self._set_phase(Phase.WRITING_VARIABLES)
        return await handoff.hand_off(self.controller, recipe, torch.pose, det.ewp_base,
                                      m or recipe.motion_settings(self.settings.motion),
                                      seam=torch.path, oriented=torch.oriented)

    async def _do_seam(self, job: Job) -> Reply:
        self.seam_path = None
        det = await self.capture_and_detect()
        if det.doubt:
            raise PlcError("DOUBT", det.doubt)
        self._set_phase(Phase.SEAM)
        try:
            path = await asyncio.to_thread(seamguide.measure_path, det.views, self.calib, det.capture_pose,
                                           self.settings)
        except SeamGuideRefused as exc:
            raise PlcError(exc.code, exc.message) from None
        self.seam_path = path
        return Reply.okay("SEAM", job=job.id, **seamguide.seam_fields(path))

    async def _torch_at_swp(self, recipe: Recipe, det: Detection, keep: Pose | None = None) -> seamguide.TorchAtSwp:
        """The torch pose at the SWP (the recipe's seam settings); the seam too for its handoff."""
        settings = seamguide.settings_for(self.settings, recipe)
        try:
            return await asyncio.to_thread(seamguide.torch_at_swp, det, self.calib, settings, keep=keep,
                                           measure=recipe.writes_seam)
        except SeamGuideRefused as exc:
            raise PlcError(exc.code, exc.message) from None

    async def _sure_detection_for_guide(self) -> tuple[Detection, int, Pose]:
        """A detection sure enough to move on, re-capturing from other poses when needed.

        Returns (detection, re-captures, the capture pose GUIDE started from). The paper
        advises choosing a better capture pose when the torch or the wire feeder hides the
        SWP or a reflection washes it out; GUIDE does it itself. When the first capture
        finds no SWP or a doubtful one, it tries the poses of
        :func:`swpd.motion.recapture_poses` (sideways shifts against occluders, orbits about
        the working point against reflections), up to ``motion.recapture_attempts``.

        A scene that fooled the first capture can fool one more, so after a failed first
        capture one sure result is not enough: two sure results from different poses must
        agree within ``motion.recapture_confirm_mm`` (in the robot base frame, where the
        SWP does not depend on the pose); the more confident of the two is guided to. Every
        move is an ordinary checked absolute move (envelope, arrival and orientation read
        back, alarms hold the robot). Afterwards, success or not, the robot goes back to
        the first capture pose, so the torch approaches with the orientation it was given;
        when no two results agree the job is refused with every distinct reason.
        """
        m = self.settings.motion
        reasons: list[str] = []
        code = "NOTFOUND"

        async def attempt() -> Detection | None:
            nonlocal code
            try:
                det = await self.capture_and_detect()
            except PlcError as exc:
                # Out of range at the first capture: no sideways re-capture brings the cameras
                # nearer; from a re-capture pose it is one more refusal (the robot goes back).
                if exc.code not in ("NOTFOUND", "DOUBT", "RANGE") or (exc.code == "RANGE" and not reasons):
                    raise
                code = exc.code
                reasons.append(exc.message)
                return None
            if det.doubt:
                code = "DOUBT"
                reasons.append(det.doubt)
                return None
            return det

        det = await attempt()
        if det is not None:
            return det, 0, det.capture_pose
        try:
            origin = await self.controller.read_position()
        except ControllerError as exc:
            raise PlcError("ROBOT", f"cannot read the robot position: {exc}") from None
        candidates: list[tuple[str, Pose]] = []
        if m.recapture_attempts and self.calib.has_handeye:
            from .stereo.triangulate import triangulate

            # Where the optical axes cross: the rays through the two principal points.
            axes = triangulate(self.calib, (self.calib.left.cx, self.calib.left.cy),
                               (self.calib.right.cx, self.calib.right.cy))
            candidates = motion.recapture_poses(origin, self.calib.tool_from_camera, axes.point_mm,
                                                m.recapture_shift_mm, m.recapture_orbit_deg)
        sure: list[Detection] = []
        found: Detection | None = None
        captures = 0  # extra captures made (a pose outside the envelope is skipped, not captured)
        for k, (label, pose) in enumerate(candidates[: m.recapture_attempts]):
            log.info("re-capture", attempt=k + 1, pose=label, why=reasons[-1] if reasons else None)
            self._set_phase(recapture(k + 1))
            try:
                await motion.move_to(self.controller, pose, m, m.fast_speed_mm_s,
                                     f"re-capture move {k + 1} ({label})", absolute=True, poll_s=self.poll_s)
            except motion.MotionError as exc:
                if exc.code != "ENVELOPE":
                    raise
                reasons.append(exc.message)
                continue
            captures += 1
            det = await attempt()
            if det is None:
                continue
            for other in sure:
                apart = float(np.linalg.norm(det.swp_base - other.swp_base))
                if apart <= m.recapture_confirm_mm:
                    found = max((det, other), key=lambda d: d.confidence)
                    log.info("re-capture confirmed", attempt=k + 1, pose=label, apart_mm=round(apart, 3))
                    break
                reasons.append(f"re-captured results {apart:.2f} mm apart (max {m.recapture_confirm_mm:g} mm)")
                code = "DOUBT"
            if found is not None:
                break
            sure.append(det)
        if captures:
            await motion.move_to(self.controller, origin, m, m.fast_speed_mm_s, "back to the capture pose",
                                 absolute=True, poll_s=self.poll_s)
        if found is not None:
            return found, captures, origin
        summary = "; ".join(dict.fromkeys(reasons))  # distinct reasons, in order
        if len(sure) == 1:
            summary += "; a single re-captured result is not trusted without a second to confirm it"
            code = "DOUBT"
        prefix = "not moving: " if code == "DOUBT" else ""
        raise PlcError(code, f"{prefix}{summary}" + (f" (from {captures + 1} capture poses)" if captures else ""))

    async def _do_watch(self, job: Job, timeout_s: float) -> Reply:
        if self.stored is None or self.stored.ewp_base is None:
            why = "no stored detection" if self.stored is None else f"the stored detection has no EWP ({self.stored.ewp_note})"
            raise PlcError("NODATA", f"{why}; send DETECT or GUIDE first")
        self._set_phase(Phase.WATCHING)
        pos, dist, elapsed = await motion.watch_end(
            self.controller, self.stored.ewp_base, self.settings.motion, timeout_s=timeout_s,
            poll_s=max(self.poll_s, 0.02))
        log.info("at EWP", dist_mm=round(dist, 3), elapsed_s=round(elapsed, 2))
        return Reply.okay("WATCH", job=job.id, ewp=self.stored.ewp_base, at=pos.xyz, dist=dist, s=elapsed)

    async def _do_leave(self, job: Job, distance: float | None) -> Reply:
        self._set_phase(Phase.LEAVING)
        start, reached = await motion.leave(self.controller, self.settings.motion, direction=self.approach_dir,
                                            distance_mm=distance, poll_s=self.poll_s)
        return Reply.okay("LEAVE", job=job.id, at=reached.xyz,
                          dist=float(np.linalg.norm(reached.xyz - start.xyz)))


# ---------------------------------------------------------------------------------------
# `swpd run`


async def run_daemon(settings, *, env=None, stop: asyncio.Event | None = None,
                     on_ready=None) -> int:
    """`swpd run`: assemble, serve until SIGTERM/SIGINT/SIGHUP, shut down. Returns the exit code."""
    notifier = Notifier(env)
    stop = stop or asyncio.Event()
    loop = asyncio.get_running_loop()
    received: list[str] = []

    def on_signal(sig: signal.Signals) -> None:
        received.append(sig.name)
        stop.set()

    # SIGHUP (a closed terminal, a careless `kill -HUP`) would kill the daemon mid-move with
    # the robot running: it stops the daemon like SIGTERM, the robot held.
    for sig in (signal.SIGTERM, signal.SIGINT, signal.SIGHUP):
        try:
            loop.add_signal_handler(sig, on_signal, sig)
        except (NotImplementedError, RuntimeError, ValueError):  # not the main thread (tests)
            pass
    assembly = Assembly(settings)
    service = None
    try:
        try:
            await assembly.build()
            service = Service(settings, assembly.controller, assembly.camera, assembly.calib, notifier=notifier)
            await service.start()
        except StartupError as exc:
            log.error("start-up failed", error=str(exc))
            notifier.status(f"start-up failed: {exc}")
            return 1
        if on_ready is not None:
            on_ready(service, assembly)
        await service.serve(stop, lambda: received[0] if received else "stop requested")
        return 0
    finally:
        if service is not None and service.state not in (DaemonState.STARTING, DaemonState.STOPPED):
            await service.shutdown("error")
        await assembly.close()


# Pipeline, Detection (swpd.pipeline) and Assembly, StartupError, capture_pose_of (swpd.assembly)
# are re-exported for the callers that still import them from here (bench/bench_guide.py).
__all__ = ["Service", "Job", "run_daemon", "Pipeline", "Detection", "Assembly", "StartupError", "capture_pose_of"]
