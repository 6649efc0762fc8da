"""The fake controller's Ethernet Server function (TCP, ASCII) on the shared robot model.

Behaves towards clients as protocols/README.md ("What third-party clients rely on") records of the
real controllers: the CONNECT answer is one write containing ``OK: NX Information Server``;
``OK: <CMD>`` is one write; for a command without data the answer is a separate write a few
milliseconds after the OK line (clients discard what arrives together with it); answers end
in CR; the connection is closed after an ``NG`` line; a session without ``Keep-Alive``
carries one command, with ``Keep-Alive:n`` n commands (-1: any number).

Two modes make it answer as other controllers do (``sim.eserver_dialect``,
``sim.eserver_keep_alive``; protocols/eserver.md, "Controller dialects"):

* ``dialect="dx200"``: the banner names a DX Information Server, OK lines come as the DX200
  manual prints them (``OK:RSTATS``) and a refused command is answered
  ``ERROR:<CMD> is not successful(xxxx).`` instead of the bare code;
* ``keep_alive=False``: a controller without Keep-Alive sessions: ``CONNECT ... Keep-Alive:n``
  is answered ``NG: HTTP Error Response`` and closed; a plain CONNECT works.
"""

from __future__ import annotations

import asyncio
import contextlib

from ..log import get_logger
from ..robot import eserver as es
from ..robot import hostctrl as hc
from .hostctrl import execute
from .robot import RobotModel

log = get_logger("swpd.sim.eserver")

#: Pause between the OK line and the answer of a command without data.
ANSWER_GAP_S = 0.01
#: A client that sends nothing for this long is disconnected.
IDLE_TIMEOUT_S = 300.0
DIALECTS = ("nx100", "dx200")
DX_SERVER_NAME = "DX Information Server(Ver. swpd-sim)"


class EserverServer:
    def __init__(self, model: RobotModel, idle_timeout_s: float = IDLE_TIMEOUT_S,
                 dialect: str = "nx100", keep_alive: bool = True):
        if dialect not in DIALECTS:
            raise ValueError(f"dialect must be one of {DIALECTS}, got {dialect!r}")
        self.model = model
        self.idle_timeout_s = idle_timeout_s
        self.dialect = dialect
        self.keep_alive = keep_alive
        self._server: asyncio.AbstractServer | None = None
        self._writers: set[asyncio.StreamWriter] = set()
        self._tasks: set[asyncio.Task] = set()
        self.address: tuple[str, int] = ("", 0)
        self.commands_served = 0

    async def start(self, host: str, port: int) -> None:
        self._server = await asyncio.start_server(self._handle, host, port)
        sock = self._server.sockets[0]
        self.address = tuple(sock.getsockname()[:2])

    async def close(self) -> None:
        """Stop listening and drop every open session (as a pulled cable would)."""
        if self._server is not None:
            self._server.close()
        for w in list(self._writers):
            w.close()
        for t in list(self._tasks):
            t.cancel()
        for t in list(self._tasks):
            with contextlib.suppress(BaseException):
                await asyncio.wait_for(t, 1.0)
        if self._server is not None:
            with contextlib.suppress(Exception):
                await asyncio.wait_for(self._server.wait_closed(), 1.0)
            self._server = None

    async def _handle(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        task = asyncio.current_task()
        self._tasks.add(task)
        self._writers.add(writer)
        peer = writer.get_extra_info("peername")
        try:
            await self._session(reader, writer)
        except (ConnectionError, asyncio.IncompleteReadError, asyncio.TimeoutError):
            pass
        except asyncio.CancelledError:
            pass
        except Exception as exc:  # never let one client take the server down
            log.warning("eserver session failed", peer=str(peer), error=str(exc))
        finally:
            self._writers.discard(writer)
            self._tasks.discard(task)
            writer.close()

    async def _session(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        proto = es.ServerProtocol()
        remaining: int | None = 1
        pending_cmd: str | None = None
        while proto.state != "closed":
            data = await asyncio.wait_for(reader.read(4096), self.idle_timeout_s)
            if not data:
                return
            for ev in proto.receive_data(data):
                if isinstance(ev, es.Malformed):
                    writer.write(es.ng_line(ev.reason))
                    await writer.drain()
                    return
                if isinstance(ev, es.ConnectRequest):
                    if ev.keep_alive is not None and not self.keep_alive:
                        writer.write(es.ng_line("HTTP Error Response"))
                        await writer.drain()
                        return
                    remaining = 1 if ev.keep_alive is None else (None if ev.keep_alive == -1 else ev.keep_alive)
                    writer.write(self._banner(ev.keep_alive))
                    await writer.drain()
                elif isinstance(ev, es.CommandRequest):
                    writer.write(es.ok_line(ev.command, space=self.dialect == "nx100"))
                    await writer.drain()
                    if ev.size == 0:
                        await asyncio.sleep(ANSWER_GAP_S)
                        await self._answer(writer, ev.command, "")
                        remaining = None if remaining is None else remaining - 1
                    else:
                        pending_cmd = ev.command
                elif isinstance(ev, es.CommandData):
                    assert ev.command == pending_cmd
                    await self._answer(writer, ev.command, ev.text)
                    pending_cmd = None
                    remaining = None if remaining is None else remaining - 1
                if remaining is not None and remaining <= 0:
                    return  # the session's commands are used up: the controller closes

    def _banner(self, keep_alive: int | None) -> bytes:
        if self.dialect == "nx100":
            return es.banner(keep_alive)
        tail = "" if keep_alive is None else f" Keep-Alive:{keep_alive}"
        return f"OK: {DX_SERVER_NAME}{tail}\r\n".encode("ascii")

    async def _answer(self, writer: asyncio.StreamWriter, command: str, data: str) -> None:
        reply = execute(self.model, command, data)
        self.commands_served += 1
        refused = not reply.is_data and reply.text != hc.OK_CODE
        if refused and self.dialect == "dx200":
            writer.write(es.error_answer_bytes(command, reply.text))
        else:
            writer.write(es.answer_bytes(reply.text))
        await writer.drain()


async def serve_eserver(model: RobotModel, host: str = "127.0.0.1", port: int = 0,
                        dialect: str = "nx100", keep_alive: bool = True) -> EserverServer:
    """Start the fake Ethernet Server; ``.address`` is (host, port), ``await .close()`` stops it."""
    server = EserverServer(model, dialect=dialect, keep_alive=keep_alive)
    await server.start(host, port)
    return server
