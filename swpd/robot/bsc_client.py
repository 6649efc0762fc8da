"""``SerialController``: the Controller backend over RS-232C data transmission.

The port is opened with pyserial's ``serial_for_url`` (a device such as ``/dev/ttyS0``, a
pseudo-terminal path, or any pyserial URL). One command is one transaction, run in a worker
thread with blocking reads of a few milliseconds each (so it works on every pyserial port):

    host: ENQ .. SOH 01,000 STX "<CMD> <data>" CR ETX BCC .. EOT      (host sends)
    ctrl: ENQ .. SOH 90,000|90,001 STX "<answer>" CR ETX BCC .. EOT   (host receives)

Link timers and retry counts are :class:`swpd.robot.bsc.BscTimers` (the manual's values by
default); ``timeout_s`` bounds the wait for the controller to begin its answer after our
EOT. A read whose transaction failed is run again up to ``retries`` times; a move whose
command block went out and whose answer did not come back raises ``MoveOutcomeUnknown``.
"""

from __future__ import annotations

import asyncio
import os
import threading
import time

from ..log import get_logger
from . import bsc
from . import hostctrl as hc
from .base import (
    ControllerError,
    ControllerRefused,
    ControllerTimeout,
    LinkDown,
    LinkInfo,
    MoveOutcomeUnknown,
)

log = get_logger("swpd.robot.serial")

_READ_SLICE_S = 0.005


class _Failed(Exception):
    def __init__(self, reason: str, maybe_delivered: bool):
        super().__init__(reason)
        self.maybe_delivered = maybe_delivered


class SerialController(hc.HostControlCommands):
    name = "serial"

    def __init__(self, device: str, baudrate: int = 9600, parity: str = "E", stopbits: int = 1,
                 timeout_s: float = 0.5, retries: int = 3, timers: bsc.BscTimers | None = None,
                 bytesize: int = 8):
        self.device = device
        self.baudrate = int(baudrate)
        self.parity = parity
        self.stopbits = stopbits
        self.bytesize = bytesize
        self.timeout_s = float(timeout_s)
        self.retries = int(retries)
        self.timers = timers or bsc.BscTimers()
        self._port = None
        self._link = bsc.Link(self.timers, name="host", priority=True)
        self._alock = asyncio.Lock()
        self._tlock = threading.Lock()   # a cancelled caller's thread may still be running
        self.transactions = 0
        self.link_failures: list[bsc.LinkFailed] = []

    def __repr__(self) -> str:
        return f"SerialController({self.device})"

    # ------------------------------------------------------------------ port
    def _open_sync(self) -> None:
        if self._port is not None:
            return
        import termios

        import serial  # pyserial

        def open_port(parity: str):
            return serial.serial_for_url(
                self.device, baudrate=self.baudrate, parity=parity, stopbits=self.stopbits,
                bytesize=self.bytesize, timeout=_READ_SLICE_S, write_timeout=max(1.0, self.timeout_s))

        try:
            try:
                self._port = open_port(self.parity)
            except termios.error:
                # A pseudo-terminal has no parity bit: Linux ignores PARENB the first time and
                # refuses a tcsetattr that changes nothing else (EINVAL) once a client set it.
                if self.parity == "N" or not os.path.realpath(self.device).startswith("/dev/pts/"):
                    raise
                self._port = open_port("N")
                log.info("serial device is a pseudo-terminal: opened without parity", device=self.device)
        except (serial.SerialException, ValueError, OSError, termios.error) as exc:
            self._port = None
            raise LinkDown(f"serial port {self.device}: cannot open ({exc})") from None

    def _close_sync(self) -> None:
        port, self._port = self._port, None
        if port is not None:
            try:
                port.close()
            except Exception:  # noqa: BLE001 - close never raises to the caller
                pass

    async def connect(self) -> None:
        await asyncio.to_thread(self._locked, self._open_sync)

    async def close(self) -> None:
        await asyncio.to_thread(self._locked, self._close_sync)

    def _locked(self, fn, *args):
        with self._tlock:
            return fn(*args)

    # ------------------------------------------------------------------ one transaction
    def _transact_sync(self, text: str) -> tuple[str, str]:
        """Send one command message, receive the answer message: (header, answer text)."""
        import serial

        self._open_sync()
        port = self._port
        t = self.timers
        link = self._link
        link.reset()  # an unfinished earlier exchange is over; its leftovers are not our answer
        try:
            port.reset_input_buffer()
        except (serial.SerialException, OSError):
            pass
        now = time.monotonic
        hard_deadline = now() + t.worst_case_send_s() * 2 + self.timeout_s
        timer_deadline: float | None = None
        reply_deadline: float | None = None
        delivered_maybe = False
        answer: tuple[str, str] | None = None
        eot_deadline = 0.0
        actions = link.send_message(bsc.HEADER_COMMAND, text)
        while True:
            for a in actions:
                if isinstance(a, bsc.Send):
                    if a.data[:1] in (bytes([bsc.SOH]), bytes([bsc.STX])):
                        delivered_maybe = True
                    try:
                        port.write(a.data)
                    except (serial.SerialException, OSError) as exc:
                        self._close_sync()
                        raise _Failed(f"write failed ({exc})", delivered_maybe) from None
                elif isinstance(a, bsc.StartTimer):
                    timer_deadline = now() + a.seconds
                elif isinstance(a, bsc.StopTimer):
                    timer_deadline = None
                elif isinstance(a, bsc.MessageSent):
                    reply_deadline = now() + self.timeout_s + t.timer_a
                elif isinstance(a, bsc.MessageReceived):
                    # keep the link going until the controller's EOT (briefly), so that a
                    # lost ACK is answered when the controller asks again with ENQ
                    answer = (a.header, a.text)
                    eot_deadline = now() + t.timer_a
                elif isinstance(a, bsc.LinkFailed):
                    self.link_failures.append(a)
                    raise _Failed(str(a), delivered_maybe)
            actions = []
            if answer is not None and (link.state == "idle" or now() >= eot_deadline):
                return answer
            if now() > hard_deadline:
                raise _Failed("transaction took longer than the link timers allow", delivered_maybe)
            try:
                data = port.read(max(1, port.in_waiting or 1))
            except (serial.SerialException, OSError) as exc:
                self._close_sync()
                raise _Failed(f"read failed ({exc})", delivered_maybe) from None
            if data:
                actions = link.receive_data(data)
                if link.state != "idle":
                    reply_deadline = None  # the answer has begun: the link timers rule now
                continue
            if timer_deadline is not None and now() >= timer_deadline:
                timer_deadline = None
                actions = link.timeout()
            elif reply_deadline is not None and link.state == "idle" and now() >= reply_deadline:
                raise _Failed(f"no answer within {self.timeout_s + t.timer_a:.2f} s after the command",
                              True)

    async def _command(self, command: str, data: str = "", *, move: bool = False) -> tuple[str, str]:
        text = f"{command} {data}\r" if data else f"{command}\r"
        attempts = 1 if move else 1 + max(0, self.retries)
        last = ""
        async with self._alock:
            for attempt in range(attempts):
                try:
                    header, answer = await asyncio.to_thread(self._locked, self._transact_sync, text)
                    self.transactions += 1
                    return header, answer.rstrip("\r\n")
                except _Failed as exc:
                    last = str(exc)
                    if move and exc.maybe_delivered:
                        raise MoveOutcomeUnknown(f"serial {command}: {exc}") from None
                    log.debug("serial retry", command=command, attempt=attempt + 1, reason=last)
                except ControllerError:
                    raise
                except Exception as exc:  # noqa: BLE001 - a codec or port fault fails the request, never the daemon
                    why = f"{type(exc).__name__}: {exc}"
                    if move:
                        raise MoveOutcomeUnknown(f"serial {command}: {why}") from None
                    raise ControllerError(f"serial {self.device} {command}: {why}") from None
        raise ControllerTimeout(f"serial {self.device} {command}: {last} (after {attempts} attempts)")

    link_label = "serial"

    async def _answer(self, command: str, data: str = "", *, move: bool = False) -> str:
        return (await self._command(command, data, move=move))[1]

    async def _data_command(self, command: str, parse, data: str = ""):
        header, text = await self._command(command, data)
        if header == bsc.HEADER_STATUS:
            code = 0
            try:
                code = hc.parse_code(text, command)
            except hc.HostCtrlError:
                raise ControllerError(f"serial: {command} answered status {text[:40]!r}") from None
            raise ControllerRefused(f"serial {command} refused: error {text.strip()}",
                                    status=0x1F, added_status=code)
        if header != bsc.HEADER_DATA:
            raise ControllerError(f"serial: {command} answered with header {header!r}")
        try:
            return parse(text)
        except hc.HostCtrlError as exc:
            raise ControllerError(f"serial: malformed {command} answer: {exc}") from None


    def link_info(self) -> LinkInfo:
        return LinkInfo(transport="serial", primary=f"serial {self.device}")
