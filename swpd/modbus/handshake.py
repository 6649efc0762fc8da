"""The PLC request handshake over the register bank (protocols/modbus.md, "Handshake").

The PLC writes the command (HR 0), the recipe (HR 2) and the argument (HR 3), then the
next request counter (HR 1). A counter different from the one taken last (HR 100) is a
new request: swpd copies it to HR 100 at once (the PLC's acknowledgement), sets the state
(HR 101) to busy and runs the request through the daemon's one job runner, the same one the
line protocol uses, so one job runs at a time across both. At its end the state becomes
done OK / done with an error, with the result code (HR 102) and the outputs.

A request refused at once (an unknown command, BUSY) is answered in HR 101/102 without
touching the running job or its outputs; that job's result, when it ends, goes to the
"last finished job" block (HR 140-142), which every job's end updates, and to HR 101/102
only while HR 100 still holds its counter.
"""

from __future__ import annotations

import asyncio
import dataclasses
import re
from collections.abc import Awaitable, Callable
from dataclasses import dataclass

from ..log import get_logger
from ..plc import JOB_COMMANDS, Peer, PlcError, Reply, Request
from . import registers as r

log = get_logger("swpd.modbus")

Runner = Callable[[Request, Peer], Awaitable[Reply]]

#: "GUIDE 133037-0004: why": a job's ERR message starts with its command and job id.
_JOB_PREFIX = re.compile(r"^[A-Z]+ \d{6}-(\d+): ")


def error_text(reply: Reply) -> str:
    """The error registers' text: the code and the reason (the job number has its own registers)."""
    return f"{reply.code} {_JOB_PREFIX.sub('', reply.message)}"


def _floats(reply: Reply, key: str, count: int) -> tuple[float, ...] | None:
    """A reply's comma-separated vector field, or None when absent, ``-`` or malformed."""
    text = reply.get(key)
    if not text or text == "-":
        return None
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        return None
    return values if len(values) == count else None


@dataclass(frozen=True)
class TorchOutputs:
    """The torch pose at the SWP and the seam frame (HR 200-214), from a reply's ``torch``,
    ``travel``, ``normal`` (DETECT, GUIDE, SEAM) and ``n``, ``poor`` (SEAM) fields."""

    rxyz: tuple[float, float, float] | None = None
    travel: tuple[float, float, float] | None = None
    normal: tuple[float, float, float] | None = None
    seam_points: int = 0
    seam_poor: int = 0

    @property
    def orientation(self) -> r.Orientation:
        if self.rxyz is None:
            return r.Orientation.NONE
        return r.Orientation.SEAM_FRAME if self.travel is not None else r.Orientation.CAPTURE

    @classmethod
    def from_reply(cls, reply: Reply) -> "TorchOutputs":
        torch = _floats(reply, "torch", 6)
        if not reply.ok or torch is None:
            return cls()
        count = reply.get("n") if reply.command == "SEAM" else None
        poor = reply.get("poor") if reply.command == "SEAM" else None
        return cls(torch[3:6], _floats(reply, "travel", 3), _floats(reply, "normal", 3),
                   int(count) if count and count.isdigit() else 0, int(poor) if poor and poor.isdigit() else 0)


@dataclass(frozen=True)
class JobOutputs:
    """What a finished job leaves in the output registers (from its reply)."""

    confidence: float = 0.0
    swp: tuple[float, float, float] | None = None
    ewp: tuple[float, float, float] | None = None
    tcp: tuple[float, float, float] | None = None
    job_number: int = 0
    torch: TorchOutputs = TorchOutputs()

    @classmethod
    def from_reply(cls, reply: Reply) -> "JobOutputs":
        conf = reply.get("conf")
        job = (reply.get("job") or "").rpartition("-")[2]
        if not reply.ok:
            m = _JOB_PREFIX.match(reply.message)
            job = m.group(1) if m else ""
        swp = _floats(reply, "swp", 3)
        torch = _floats(reply, "torch", 6)
        if swp is None and reply.ok and reply.command == "SEAM" and torch is not None:
            swp = torch[:3]      # SEAM: its torch pose stands on the SWP (the seam's first point)
        return cls(confidence=float(conf) if conf not in (None, "-") else 0.0, swp=swp,
                   ewp=_floats(reply, "ewp", 3), tcp=_floats(reply, "at", 3),
                   job_number=int(job) if job.isdigit() else 0, torch=TorchOutputs.from_reply(reply))


def reply_code(reply: Reply) -> int:
    """HR 102 for a reply: 0 OK, 1 OK without an EWP (DETECT / GUIDE), else the ERR code's number."""
    if not reply.ok:
        return r.result_code(reply.code)
    if reply.command in ("DETECT", "GUIDE") and reply.get("ewp", "-") == "-":
        return r.RESULT_CODES["OK_NO_EWP"]
    return r.RESULT_CODES["OK"]


class Handshake:
    """Takes PLC requests from the bank, runs them, publishes the results."""

    def __init__(self, bank: r.Bank, runner: Runner, *, job_in_progress: Callable[[], str | None],
                 recipe_name: Callable[[int], str | None] = lambda n: None,
                 read_tcp: Callable[[], Awaitable[tuple[float, float, float] | None]] | None = None):
        self.bank = bank
        self.runner = runner
        self.job_in_progress = job_in_progress
        self.recipe_name = recipe_name
        self.read_tcp = read_tcp
        self.tasks: set[asyncio.Task] = set()
        self.taken = 0  # requests taken since start (tests, log)

    # -- taking a request --------------------------------------------------------------

    def counter_written(self, peer: Peer) -> None:
        """Called after the PLC wrote HR 1: a new counter value is a new request."""
        req = self.bank.request()
        if req.counter == self.bank.get(r.HR_TAKEN)[0]:
            return  # the same counter written again: nothing new
        self.taken += 1
        self.bank.put(r.HR_TAKEN, req.counter)
        self.bank.put(r.HR_REQUEST_RECIPE, req.recipe)
        self.bank.set(r.HR_RECIPE_NAME, r.text_words(self.recipe_name(req.recipe) or "", r.RECIPE_NAME_REGS))
        log.info("modbus request", peer=str(peer), counter=req.counter, command=req.command,
                 recipe=req.recipe, argument=req.argument)
        try:
            request = self._request_of(req)
        except PlcError as exc:
            self._refuse(req.counter, exc)
            return
        running = self.job_in_progress() if request.command in JOB_COMMANDS else None
        if running:
            self._refuse(req.counter, PlcError("BUSY", f"{running} in progress"))
            return
        self.bank.set(r.HR_STATE, [r.State.BUSY, 0])
        self.bank.set(r.HR_ERROR_TEXT, [0] * r.ERROR_TEXT_REGS)
        if request.command in JOB_COMMANDS:
            self.bank.set(r.HR_CONFIDENCE, [0])
            for address, count in r.OUTPUT_BLOCKS:
                self.bank.set(address, [0] * count)
        task = asyncio.create_task(self._run(req.counter, request, peer))
        self.tasks.add(task)
        task.add_done_callback(self.tasks.discard)

    @staticmethod
    def _request_of(req: r.TakenRequest) -> Request:
        try:
            command = r.Command(req.command)
        except ValueError:
            raise PlcError("UNKNOWN", f"command {req.command} is not one of "
                           + ", ".join(f"{c.value} {c.name}" for c in r.Command)) from None
        if command in (r.Command.DETECT, r.Command.GUIDE):
            return Request(command.name, (float(req.recipe),) if req.recipe else ())
        if command in (r.Command.WATCH, r.Command.LEAVE):
            return Request(command.name, (float(req.argument),) if req.argument else ())
        return Request(command.name)

    def _refuse(self, counter: int, exc: PlcError) -> None:
        log.info("modbus request refused", counter=counter, code=exc.code, error=exc.message)
        self.bank.set(r.HR_STATE, [r.State.DONE_ERROR, r.result_code(exc.code)])
        self.bank.set(r.HR_ERROR_TEXT, r.text_words(f"{exc.code} {exc.message}", r.ERROR_TEXT_REGS))

    # -- running it and publishing the result ------------------------------------------

    async def _run(self, counter: int, request: Request, peer: Peer) -> None:
        try:
            reply = await self.runner(request, peer)
        except PlcError as exc:
            reply = exc.reply()
        except asyncio.CancelledError:
            raise
        except Exception as exc:  # noqa: BLE001 - a request must never take the server down
            log.exception("modbus request failed", command=request.command)
            reply = Reply.err("INTERNAL", f"{request.command}: {type(exc).__name__}: {exc}")
        await self.publish(counter, request, reply)

    async def publish(self, counter: int, request: Request, reply: Reply) -> None:
        code = reply_code(reply)
        state = r.State.DONE_OK if reply.ok else r.State.DONE_ERROR
        ran = request.command in JOB_COMMANDS and not (not reply.ok and reply.code == "BUSY")
        if ran:
            out = JobOutputs.from_reply(reply)
            if out.tcp is None and self.read_tcp is not None:
                out = dataclasses.replace(out, tcp=await self._tcp())
            self._write_outputs(out)
            self.bank.set(r.HR_LAST_COUNTER, [counter, state, code])
        if self.bank.get(r.HR_TAKEN)[0] == counter:
            text = "" if reply.ok else error_text(reply)
            self.bank.set(r.HR_ERROR_TEXT, r.text_words(text, r.ERROR_TEXT_REGS))
            self.bank.set(r.HR_STATE, [state, code])
        log.info("modbus result", counter=counter, state=int(state), result=code, reply=reply.line()[:120])

    async def _tcp(self):
        try:
            return await asyncio.wait_for(self.read_tcp(), 2.0)
        except Exception:  # noqa: BLE001 - the TCP registers stay 0; the result is what matters
            return None

    def _write_outputs(self, out: JobOutputs) -> None:
        self.bank.put(r.HR_CONFIDENCE, round(max(0.0, min(1.0, out.confidence)) * 1000))
        self.bank.set(r.HR_SWP, r.mm_words(out.swp or (0.0, 0.0, 0.0)))
        self.bank.set(r.HR_EWP, r.mm_words(out.ewp or (0.0, 0.0, 0.0)))
        self.bank.set(r.HR_TCP, r.mm_words(out.tcp or (0.0, 0.0, 0.0)))
        self.bank.set(r.HR_JOB_NUMBER, r.int32_words(out.job_number))
        t = out.torch
        zero = (0.0, 0.0, 0.0)
        self.bank.set(r.HR_TORCH_RXYZ, r.deg_words(t.rxyz or zero) + r.unit_words(t.travel or zero)
                      + r.unit_words(t.normal or zero))
        self.bank.set(r.HR_ORIENTATION, [t.orientation, min(t.seam_points, 0xFFFF), min(t.seam_poor, 0xFFFF)])

    async def close(self) -> None:
        """Wait briefly for results still being published (the jobs are the service's)."""
        if self.tasks:
            await asyncio.wait(set(self.tasks), timeout=2.0)
