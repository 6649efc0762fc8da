"""``EserverController``: the Controller backend over the TCP Ethernet Server function.

One keep-alive session (``CONNECT Robot_access Keep-Alive:-1``) carries every command; when
the controller closes it (its command count used up, an ``NG``, a restart) the next request
opens a new one. Every wait is bounded by ``timeout_s``. Reads are retried up to
``retries`` times on a new connection; a move is re-sent only when its data line was
certainly not written (the controller cannot have acted on it) — once the data line went
out, a lost answer raises ``MoveOutcomeUnknown``. A request cancelled part-way (ABORT, a
caller's time limit) resets the session, so the next request starts on a fresh one; every
failure leaves as a ``ControllerError``.
"""

from __future__ import annotations

import asyncio
import contextlib
import socket
import struct

from ..log import get_logger
from . import eserver as es
from . import hostctrl as hc
from .base import (
    ControllerError,
    ControllerRefused,
    ControllerTimeout,
    LinkDown,
    LinkInfo,
    MoveOutcomeUnknown,
)

log = get_logger("swpd.robot.eserver")


class _Lost(Exception):
    """The exchange broke; ``data_sent`` tells whether the command's data line went out."""

    def __init__(self, reason: str, data_sent: bool, refused: bool = False):
        super().__init__(reason)
        self.data_sent = data_sent
        self.refused = refused


class EserverController(hc.HostControlCommands):
    name = "eserver"

    def __init__(self, host: str, port: int = 80, timeout_s: float = 0.5, retries: int = 3,
                 keep_alive: int = -1):
        self.host = host
        self.port = int(port)
        self.timeout_s = float(timeout_s)
        self.retries = int(retries)
        self.keep_alive = keep_alive
        self._reader: asyncio.StreamReader | None = None
        self._writer: asyncio.StreamWriter | None = None
        self._proto: es.ClientProtocol | None = None
        self._session_left: int | None = None  # commands the session still carries (None: any)
        self._lock = asyncio.Lock()
        self.reconnects = 0

    def __repr__(self) -> str:
        return f"EserverController({self.host}:{self.port})"

    # ------------------------------------------------------------------ connection
    async def connect(self) -> None:
        async with self._lock:
            try:
                await self._ensure()
            except _Lost as exc:
                raise (LinkDown if exc.refused else ControllerTimeout)(str(exc)) from None

    async def close(self) -> None:
        self._drop()

    def _drop(self, abort: bool = False) -> None:
        """Close the session; ``abort`` resets it (RST) so that a command still in our send
        buffer is discarded instead of reaching the controller late."""
        if abort and self._writer is not None:
            sock = self._writer.get_extra_info("socket")
            if sock is not None:
                with contextlib.suppress(OSError):
                    sock.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
        if self._writer is not None:
            with contextlib.suppress(Exception):
                self._writer.close()
        self._reader = self._writer = self._proto = None

    async def _events(self, want: type, data_sent: bool) -> object:
        """Read until an event of type ``want`` (or a refusal) arrives, within timeout_s."""
        loop = asyncio.get_running_loop()
        deadline = loop.time() + self.timeout_s
        while True:
            remaining = deadline - loop.time()
            if remaining <= 0:
                raise _Lost(f"no answer from {self.host}:{self.port} within {self.timeout_s} s", data_sent)
            try:
                chunk = await asyncio.wait_for(self._reader.read(4096), remaining)
            except asyncio.TimeoutError:
                raise _Lost(f"no answer from {self.host}:{self.port} within {self.timeout_s} s",
                            data_sent) from None
            except OSError as exc:
                raise _Lost(f"connection to {self.host}:{self.port} broke ({exc})", data_sent) from None
            if not chunk:
                raise _Lost(f"{self.host}:{self.port} closed the connection", data_sent)
            try:
                events = self._proto.receive_data(chunk)
            except es.EserverProtocolError as exc:
                raise _Lost(f"malformed reply from {self.host}:{self.port}: {exc}", data_sent) from None
            for ev in events:
                if isinstance(ev, es.Refused):
                    raise ControllerRefused(f"Ethernet Server refused: NG: {ev.text}", status=0x1F)
                if isinstance(ev, want):
                    return ev

    async def _ensure(self) -> None:
        if self._writer is not None and not self._writer.is_closing() and not self._reader.at_eof():
            return  # (a session the controller already closed is replaced before use)
        self._drop()
        try:
            self._reader, self._writer = await asyncio.wait_for(
                asyncio.open_connection(self.host, self.port), self.timeout_s)
        except asyncio.TimeoutError:
            raise _Lost(f"no TCP connection to {self.host}:{self.port} within {self.timeout_s} s",
                        False) from None
        except OSError as exc:
            raise _Lost(f"cannot connect to {self.host}:{self.port} ({exc.strerror or exc})",
                        False, refused=True) from None
        self._proto = es.ClientProtocol()
        ka = self.keep_alive
        self._session_left = 1 if ka is None else (None if ka == -1 else ka)
        try:
            self._writer.write(self._proto.connect(self.keep_alive))
            await self._events(es.Connected, False)
        except ControllerRefused as exc:
            self._drop()
            if self.keep_alive is not None:
                # A controller without Keep-Alive sessions answers NG to it: go on with one
                # command per session (plain CONNECT), as its manual allows.
                log.warning("eserver Keep-Alive refused; one command per session from now on",
                            controller=f"{self.host}:{self.port}", answer=str(exc))
                self.keep_alive = None
                return await self._ensure()
            raise _Lost(f"CONNECT refused by {self.host}:{self.port}: {exc}", False, refused=True) from None
        except BaseException:
            # a lost banner, or a cancelled wait for it (STATUS's time limit, ABORT): a session
            # that never became ready is never reused
            self._drop(abort=True)
            raise
        self.reconnects += 1

    # ------------------------------------------------------------------ one command
    async def _exchange(self, command: str, data: str) -> str:
        await self._ensure()
        head, body = self._proto.command(command, data)
        try:
            self._writer.write(head)
            await self._writer.drain()
        except OSError as exc:
            raise _Lost(f"write to {self.host}:{self.port} failed ({exc})", False) from None
        # A command without data is executed once its header is accepted.
        sent = not body
        await self._events(es.CommandAccepted, False)
        if body:
            try:
                self._writer.write(body)
                await self._writer.drain()
            except OSError as exc:
                raise _Lost(f"write to {self.host}:{self.port} failed ({exc})", True) from None
            sent = True
        answer = await self._events(es.Answer, sent)
        if self._session_left is not None:
            self._session_left -= 1
            if self._session_left <= 0:
                self._drop()  # the controller closes the session after its last command
        return answer.text

    async def _command(self, command: str, data: str = "", *, move: bool = False) -> str:
        attempts = 1 + max(0, self.retries)
        last = "no attempt"
        refused_link = False
        async with self._lock:
            for attempt in range(attempts):
                try:
                    return await self._exchange(command, data)
                except ControllerRefused:
                    self._drop()  # the controller closes after NG
                    raise
                except _Lost as exc:
                    self._drop(abort=True)
                    last, refused_link = str(exc), exc.refused
                    if move and exc.data_sent:
                        raise MoveOutcomeUnknown(f"{command} sent but its answer was lost: {exc}") from None
                    if exc.refused:
                        break  # nothing listens: the link is down, retrying now will not help
                    log.debug("eserver retry", command=command, attempt=attempt + 1, reason=last)
                except es.EserverProtocolError as exc:
                    # the session is in no state for a command (raised before anything of the
                    # command was written): start a new one
                    self._drop(abort=True)
                    last = f"session out of step ({exc})"
                except BaseException:
                    # cancelled mid-exchange: the session's state is unknown; reset it (a
                    # command still in the send buffer is discarded, not sent late)
                    self._drop(abort=True)
                    raise
        if refused_link:
            raise LinkDown(f"Ethernet Server {self.host}:{self.port}: {last}")
        raise ControllerTimeout(f"Ethernet Server {command}: {last} (after {attempts} attempts)")

    link_label = "Ethernet Server"

    async def _answer(self, command: str, data: str = "", *, move: bool = False) -> str:
        return await self._command(command, data, move=move)

    async def _data_command(self, command: str, parse, data: str = ""):
        text = await self._command(command, data)
        if hc.is_code(text) and text.strip() != hc.OK_CODE:
            code = hc.parse_code(text, command)
            raise ControllerRefused(f"Ethernet Server {command} refused: error {text.strip()}",
                                    status=0x1F, added_status=code)
        try:
            return parse(text)
        except hc.HostCtrlError as exc:
            raise ControllerError(f"Ethernet Server: malformed {command} answer: {exc}") from None


    async def read_variable(self, kind: str, index: int):
        return await self._data_command(
            "SAVEV", lambda t: hc.var_value(kind, hc.split_fields(t), "SAVEV"), hc.var_request(kind, index))

    async def write_variable(self, kind: str, index: int, value) -> None:
        await self._status_command("LOADV", hc.var_write(kind, index, value))

    def link_info(self) -> LinkInfo:
        return LinkInfo(transport="eserver", primary=f"eserver {self.host}:{self.port}")
