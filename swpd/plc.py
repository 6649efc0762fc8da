"""The PLC command socket: an ASCII line protocol over TCP (documented in protocols/plc.md).

Two layers, as for the robot protocols:

* a sans-I/O codec — :class:`LineDecoder` turns received bytes into :class:`LineReceived`
  / :class:`LineTooLong` events (``receive_data``, the dialect of swpd.codec), :func:`parse_request` turns a line into a
  :class:`Request` (or raises :class:`PlcError`), :class:`Reply` formats ``OK ...`` /
  ``ERR <CODE> <message>`` lines and :func:`parse_reply` reads them back (for
  ``swpd trigger`` and the tests);
* :class:`PlcServer`, a thin asyncio server around it: several connections, an
  allow-list of client addresses, a connection limit with one slot beyond it reserved for
  ABORT, an idle timeout, and a write timeout that drops a client that does not read. It knows nothing
  about jobs: each request goes to a handler coroutine; requests that start a job
  (DETECT, GUIDE, WATCH, LEAVE) run as their own task so the same connection can still
  send STATUS or ABORT while waiting for the job's reply.
"""

from __future__ import annotations

import asyncio
import ipaddress
import math
import re
from collections.abc import Awaitable, Callable
from dataclasses import dataclass, field

from .codec import Event
from .errors import CodedError
from .log import RateLimited, get_logger

log = get_logger("swpd.plc")

#: A client whose replies cannot be written within this long (it does not read) is dropped.
WRITE_TIMEOUT_S = 5.0
#: Connections accepted beyond plc.max_clients for an emergency ABORT (or PING) only...
RESERVED_SLOTS = 1
#: ...each closed after its one request, or after this long without one.
RESERVED_IDLE_S = 5.0
#: What the reserved slot serves.
RESERVED_COMMANDS = frozenset({"ABORT", "PING"})
#: Refused connections (DENIED / FULL) are logged at most once per this many seconds, with a
#: count: a connection flood must not fill the disk with one line per attempt.
REFUSED_LOG_INTERVAL_S = 10.0

EOL = b"\r\n"

#: Every command, and how many numeric arguments it takes (min, max).
COMMANDS: dict[str, tuple[int, int]] = {
    "PING": (0, 0),
    "STATUS": (0, 0),
    "DETECT": (0, 1),  # [recipe]
    "GUIDE": (0, 1),   # [recipe]
    "WATCH": (0, 1),   # [timeout_s]
    "LEAVE": (0, 1),   # [distance_mm]
    "ABORT": (0, 0),
    "RESET": (0, 0),
    "CHECK": (0, 0),       # calibration check from the stored poses
    "CALIBRATE": (0, 0),   # automatic calibration from the robot's current pose
    "ACCEPT": (0, 0),      # accept the calibration after a failed or due check
    "SEAM": (0, 1),        # [point index]: no index measures the seam (a job); SEAM i reads point i
}

#: Commands that run as a job (one at a time in the whole daemon; the reply comes at its end).
JOB_COMMANDS = frozenset({"DETECT", "GUIDE", "WATCH", "LEAVE", "CHECK", "CALIBRATE", "SEAM"})

#: Error codes, each with the meaning documented in protocols/plc.md.
ERROR_CODES: dict[str, str] = {
    "SYNTAX": "the line is not a well-formed request (bad characters, bad arguments)",
    "UNKNOWN": "no such command",
    "TOOLONG": "the line is longer than plc.max_line bytes; it was discarded",
    "BUSY": "another job is in progress",
    "NOJOB": "ABORT with no job in progress",
    "NOTREADY": "the daemon is starting or stopping",
    "NOTFOUND": "no SWP in one or both images",
    "DOUBT": "a result too doubtful to move on (confidence, ray gap, epipolar distance)",
    "ENVELOPE": "a target outside the allowed envelope",
    "RANGE": "the seam is outside the calibrated working range of the cameras",
    "NODATA": "WATCH or LEAVE without a stored detection / approach; CHECK without check data",
    "HELD": "the robot is held or in alarm: send RESET first",
    "ALARM": "the controller raised an alarm during the job; the robot is held",
    "ROBOT": "the controller link failed or refused a request",
    "CAMERA": "a camera delivered no frame",
    "ABORTED": "the job was cancelled by ABORT; the robot is held",
    "TIMEOUT": "the robot did not arrive (or WATCH saw no arrival) in time",
    "SHUTDOWN": "the daemon is stopping; the job was ended safely",
    "DENIED": "the client address is not in plc.allow (connection closed)",
    "FULL": "plc.max_clients connections are already open (connection closed)",
    "IDLE": "no request for plc.idle_timeout_s (connection closed)",
    "INTERNAL": "an unexpected failure inside swpd (see its log)",
    "NOTSTART": "CHECK: the robot is not at the calibration start pose (nothing moved)",
    "CALIB": "the calibration check failed or is due (DETECT/GUIDE refuse until CALIBRATE, a passing "
             "CHECK or ACCEPT), or a CHECK / CALIBRATE could not be made",
    "RECIPE": "no such recipe (or not a whole number), or the robot is not at its capture pose",
    "MISPLACED": "the SWP is farther from the recipe's nominal SWP than its tolerance; nothing moved",
}


class PlcError(CodedError):
    """A request that gets an ``ERR`` reply; ``code`` is one of :data:`ERROR_CODES`."""

    def __init__(self, code: str, message: str):
        if code not in ERROR_CODES:
            raise ValueError(f"unknown PLC error code {code!r}")
        super().__init__(code, message)

    def reply(self) -> "Reply":
        return Reply.err(self.code, self.message)


# ---------------------------------------------------------------------------------------
# Codec: bytes -> lines


@dataclass(frozen=True)
class LineReceived(Event):
    text: str  # without the line end; may still contain bad characters (checked by parse_request)


@dataclass(frozen=True)
class LineTooLong(Event):
    length: int  # bytes seen before giving up on the line (at least max_line)


class LineDecoder:
    """Splits a byte stream into lines ending in LF (a preceding CR is dropped).

    A line longer than ``max_line`` bytes (line end included) yields one
    :class:`LineTooLong` as soon as the limit is passed, and everything up to the next LF
    is then discarded, so a flood without line ends never grows the buffer.
    """

    def __init__(self, max_line: int):
        if max_line < 3:
            raise ValueError("max_line must allow at least one character and CR LF")
        self.max_line = max_line
        self._buf = bytearray()
        self._discarding = 0  # bytes of an overlong line thrown away so far (0 = not discarding)

    def receive_data(self, data: bytes) -> list[LineReceived | LineTooLong]:
        """The lines the bytes complete, in order (swpd.codec's dialect)."""
        events: list[LineReceived | LineTooLong] = []
        pos = 0
        n = len(data)
        while pos < n:
            nl = data.find(b"\n", pos)
            chunk = data[pos:] if nl < 0 else data[pos:nl]
            if self._discarding:
                self._discarding += len(chunk)
                if nl >= 0:
                    self._discarding = 0
            else:
                self._buf += chunk
                over = len(self._buf) + (1 if nl >= 0 else 0) > self.max_line
                if over:
                    events.append(LineTooLong(len(self._buf) + (1 if nl >= 0 else 0)))
                    self._buf.clear()
                    self._discarding = 0 if nl >= 0 else len(chunk) or 1
                elif nl >= 0:
                    line = bytes(self._buf)
                    self._buf.clear()
                    if line.endswith(b"\r"):
                        line = line[:-1]
                    events.append(LineReceived(line.decode("latin-1")))
            if nl < 0:
                break
            pos = nl + 1
        return events

    feed = receive_data   # the name it had before the codecs shared one dialect

    @property
    def pending(self) -> int:
        return len(self._buf)


# ---------------------------------------------------------------------------------------
# Codec: lines -> requests, replies -> lines


@dataclass(frozen=True)
class Request:
    command: str
    args: tuple[float, ...] = ()


_PRINTABLE = re.compile(r"^[\x20-\x7e\t]*$")


def parse_request(line: str) -> Request | None:
    """A request from one line (without its line end); None for an empty line (ignored).

    Commands are case-insensitive; words are separated by spaces or tabs; arguments are
    plain decimal numbers (:func:`parse_number`). Raises :class:`PlcError` (SYNTAX, UNKNOWN) with a one-line message.
    """
    if not _PRINTABLE.match(line):
        bad = next(c for c in line if not _PRINTABLE.match(c))
        raise PlcError("SYNTAX", f"byte 0x{ord(bad):02X} is not printable ASCII")
    words = line.split()
    if not words:
        return None
    cmd = words[0].upper()
    if cmd not in COMMANDS:
        shown = words[0] if len(words[0]) <= 20 else words[0][:20] + "..."
        raise PlcError("UNKNOWN", f"unknown command {shown!r} (commands: {' '.join(COMMANDS)})")
    lo, hi = COMMANDS[cmd]
    raw = words[1:]
    if not lo <= len(raw) <= hi:
        want = "no arguments" if hi == 0 else f"at most {hi} argument" + ("s" if hi > 1 else "")
        raise PlcError("SYNTAX", f"{cmd} takes {want}, got {len(raw)}")
    return Request(cmd, tuple(parse_number(cmd, w) for w in raw))


#: A PLC number: plain decimal digits with at most one point, an optional leading '+'.
#: Python's float() also reads '1_000', '1e3', 'inf', 'nan' and non-ASCII digits; a PLC
#: never means those, and a typo read as 1000 mm moves the robot, so they are refused.
_DECIMAL = re.compile(r"^\+?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)$")
MAX_NUMBER_CHARS = 16


def parse_number(cmd: str, word: str) -> float:
    """One positive decimal argument of ``cmd``; :class:`PlcError` SYNTAX saying what is wrong."""
    shown = word[:20] + ("..." if len(word) > 20 else "")
    if len(word) > MAX_NUMBER_CHARS:
        raise PlcError("SYNTAX", f"{cmd}: argument {shown!r} is longer than {MAX_NUMBER_CHARS} characters")
    if word.startswith("-") and _DECIMAL.match(word[1:]):
        raise PlcError("SYNTAX", f"{cmd}: argument {shown!r} must be a positive number")
    if not _DECIMAL.match(word):
        raise PlcError(
            "SYNTAX",
            f"{cmd}: argument {shown!r} is not a plain decimal number "
            "(digits and one '.', no sign other than '+', no exponent, no '_')",
        )
    value = float(word)
    if not math.isfinite(value) or value <= 0:
        raise PlcError("SYNTAX", f"{cmd}: argument {shown!r} must be a positive number")
    return value


def format_value(v) -> str:
    """A reply field value: numbers with 3 decimals, vectors comma-separated, no spaces."""
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "1" if v else "0"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return f"{v:.3f}"
    if isinstance(v, (list, tuple)) or hasattr(v, "tolist"):
        seq = v.tolist() if hasattr(v, "tolist") else v
        return ",".join(format_value(float(x)) for x in seq)
    text = str(v)
    return "_".join(text.split()) or "-"


@dataclass(frozen=True)
class Reply:
    ok: bool
    command: str = ""           # OK replies: the command answered
    fields: tuple[tuple[str, str], ...] = ()
    code: str = ""              # ERR replies
    message: str = ""

    @classmethod
    def okay(cls, command: str, **fields) -> "Reply":
        return cls(True, command, tuple((k, format_value(v)) for k, v in fields.items()))

    @classmethod
    def err(cls, code: str, message: str) -> "Reply":
        if code not in ERROR_CODES:
            raise ValueError(f"unknown PLC error code {code!r}")
        return cls(False, code=code, message=" ".join(str(message).split()))

    def line(self) -> str:
        if self.ok:
            return " ".join(["OK", self.command, *(f"{k}={v}" for k, v in self.fields)])
        return f"ERR {self.code} {self.message}".rstrip()

    def encode(self) -> bytes:
        return self.line().encode("ascii", "replace") + EOL

    def get(self, key: str, default: str | None = None) -> str | None:
        return dict(self.fields).get(key, default)


def parse_reply(line: str) -> Reply:
    """Read back a reply line (``swpd trigger``, tests); ValueError when it is neither OK nor ERR."""
    line = line.rstrip("\r\n")
    words = line.split(" ")
    if words[0] == "OK" and len(words) >= 2:
        fields = []
        for w in words[2:]:
            k, sep, v = w.partition("=")
            if not sep:
                raise ValueError(f"reply field without '=': {w!r}")
            fields.append((k, v))
        return Reply(True, words[1], tuple(fields))
    if words[0] == "ERR" and len(words) >= 2:
        return Reply(False, code=words[1], message=" ".join(words[2:]))
    raise ValueError(f"not a PLC reply: {line[:60]!r}")


# ---------------------------------------------------------------------------------------
# The asyncio server


@dataclass(frozen=True)
class Peer:
    host: str
    port: int
    conn_id: int

    def __str__(self) -> str:
        return f"{self.host}:{self.port}"


Handler = Callable[[Request, Peer], Awaitable[Reply]]


class AllowList:
    def __init__(self, networks: tuple[str, ...] | list[str]):
        self.networks = [ipaddress.ip_network(n, strict=False) for n in networks]

    def allows(self, host: str) -> bool:
        try:
            ip = ipaddress.ip_address(host.split("%", 1)[0])
        except ValueError:
            return False
        if isinstance(ip, ipaddress.IPv6Address) and ip.ipv4_mapped is not None:
            ip = ip.ipv4_mapped
        return any(ip.version == n.version and ip in n for n in self.networks)


@dataclass
class _Conn:
    peer: Peer
    writer: asyncio.StreamWriter
    jobs: set = field(default_factory=set)


class PlcServer:
    """Serves the line protocol; ``handler(request, peer)`` produces each reply."""

    def __init__(self, settings, handler: Handler):
        self.settings = settings
        self.handler = handler
        self.allow = AllowList(settings.allow)
        self._server: asyncio.base_events.Server | None = None
        self._conns: dict[int, _Conn] = {}
        self._tasks: set[asyncio.Task] = set()
        self._next_id = 0
        self.refused = 0  # connections turned away (DENIED / FULL), for tests and STATUS
        self.reserved = 0  # connections on the reserved ABORT slot now (tests)
        self._refused_log = RateLimited(log, "plc connection refused", REFUSED_LOG_INTERVAL_S)
        # the same for garbage on open connections (each line gets its ERR reply all the same)
        self._bad_line_log = RateLimited(log, "plc bad request", REFUSED_LOG_INTERVAL_S, level="info")
        self._reserved_log = RateLimited(log, "plc connection on the reserved ABORT slot",
                                         REFUSED_LOG_INTERVAL_S)

    async def start(self) -> None:
        self._server = await asyncio.start_server(
            self._serve, self.settings.host, self.settings.port, limit=max(4096, self.settings.max_line * 2)
        )

    @property
    def address(self) -> tuple[str, int]:
        assert self._server is not None, "server not started"
        host, port = self._server.sockets[0].getsockname()[:2]
        return host, port

    def is_serving(self) -> bool:
        return self._server is not None and self._server.is_serving()

    @property
    def connections(self) -> int:
        return len(self._conns)

    async def stop_listening(self) -> None:
        if self._server is not None:
            self._server.close()

    async def close(self) -> None:
        """Stop listening and close every connection (pending job replies are the caller's business)."""
        await self.stop_listening()
        # Replies of jobs that just ended are still on their way out: let them be written.
        pending = [t for conn in self._conns.values() for t in conn.jobs]
        if pending:
            await asyncio.wait(pending, timeout=2)
        for conn in list(self._conns.values()):
            conn.writer.close()
        for t in list(self._tasks):
            t.cancel()
        if self._tasks:
            await asyncio.wait(self._tasks, timeout=2)
        if self._server is not None:
            try:
                await asyncio.wait_for(self._server.wait_closed(), 2)
            except (asyncio.TimeoutError, Exception):  # noqa: BLE001 - shutting down anyway
                pass

    # -- one connection ---------------------------------------------------------------

    async def _serve(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        task = asyncio.current_task()
        if task is not None:
            self._tasks.add(task)
        try:
            await self._serve_inner(reader, writer)
        except asyncio.CancelledError:
            # close() cancels connection tasks; end quietly (asyncio's stream callback would
            # otherwise log a cancelled connection task as an error).
            writer.close()
        finally:
            if task is not None:
                self._tasks.discard(task)

    async def _serve_inner(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        peername = writer.get_extra_info("peername") or ("?", 0)
        self._next_id += 1
        peer = Peer(str(peername[0]), int(peername[1]), self._next_id)
        if not self.allow.allows(peer.host):
            self.refused += 1
            self._refused_log.note(peer=str(peer), reason="address not allowed")
            await self._refuse(writer, Reply.err("DENIED", f"address {peer.host} is not allowed"))
            return
        if len(self._conns) >= self.settings.max_clients:
            await self._serve_reserved(reader, writer, peer)
            return
        conn = _Conn(peer, writer)
        self._conns[peer.conn_id] = conn
        log.info("plc connected", peer=str(peer))
        try:
            await self._read_loop(reader, conn)
        finally:
            self._conns.pop(peer.conn_id, None)
            if conn.jobs:
                log.info("plc disconnected with a job pending; the job goes on", peer=str(peer))
            else:
                log.info("plc disconnected", peer=str(peer))
            writer.close()

    async def _read_loop(self, reader: asyncio.StreamReader, conn: _Conn) -> None:
        decoder = LineDecoder(self.settings.max_line)
        while True:
            try:
                data = await asyncio.wait_for(reader.read(4096), self.settings.idle_timeout_s)
            except asyncio.TimeoutError:
                if conn.jobs:
                    continue  # the PLC is waiting for a job's reply: not idle
                self._write(conn, Reply.err("IDLE", f"no request for {self.settings.idle_timeout_s:g} s"))
                log.info("plc idle timeout", peer=str(conn.peer))
                return
            except (ConnectionError, OSError):
                return
            if not data:
                return
            for event in decoder.receive_data(data):
                if isinstance(event, LineTooLong):
                    self._bad_line_log.note(peer=str(conn.peer), code="TOOLONG", length=event.length)
                    self._write(conn, Reply.err("TOOLONG", f"line longer than {self.settings.max_line} bytes"))
                    continue
                await self._dispatch(conn, event.text)
            if not await self._drained(conn):
                return

    async def _drained(self, conn: _Conn) -> bool:
        """Wait until the replies are written; a client that does not read is dropped."""
        try:
            await asyncio.wait_for(conn.writer.drain(), WRITE_TIMEOUT_S)
            return True
        except asyncio.TimeoutError:
            log.warning("plc client does not read its replies; dropped", peer=str(conn.peer),
                        write_timeout_s=WRITE_TIMEOUT_S)
            conn.writer.transport.abort()
            return False
        except (ConnectionError, OSError):
            return False

    async def _serve_reserved(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter,
                              peer: Peer) -> None:
        """Every slot taken: one more connection may still send ABORT (or PING), once."""
        if self.reserved >= RESERVED_SLOTS:
            self.refused += 1
            self._refused_log.note(peer=str(peer), reason="too many connections")
            await self._refuse(writer, Reply.err(
                "FULL", f"{self.settings.max_clients} connections already open"))
            return
        self.reserved += 1
        conn = _Conn(peer, writer)
        self._reserved_log.note(peer=str(peer))
        try:
            line = await asyncio.wait_for(reader.readuntil(b"\n"), RESERVED_IDLE_S)
            text = line.decode("ascii", "replace").strip()
            command = text.split(" ", 1)[0].upper()
            if command in RESERVED_COMMANDS:
                await self._dispatch(conn, text)
            else:
                self._write(conn, Reply.err("FULL", f"{self.settings.max_clients} connections already "
                                            "open; this reserved slot serves ABORT and PING only"))
            await self._drained(conn)
        except (asyncio.TimeoutError, asyncio.IncompleteReadError, asyncio.LimitOverrunError,
                ConnectionError, OSError):
            pass
        finally:
            self.reserved -= 1
            writer.close()

    async def _dispatch(self, conn: _Conn, text: str) -> None:
        try:
            request = parse_request(text)
        except PlcError as exc:
            self._bad_line_log.note(peer=str(conn.peer), code=exc.code, error=exc.message)
            self._write(conn, exc.reply())
            return
        if request is None:
            return  # empty line: a keep-alive, no reply
        log.debug("plc request", peer=str(conn.peer), command=request.command)
        if request.command in JOB_COMMANDS:
            task = asyncio.create_task(self._answer(conn, request))
            conn.jobs.add(task)
            self._tasks.add(task)
            task.add_done_callback(conn.jobs.discard)
            task.add_done_callback(self._tasks.discard)
            # Let the handler claim the job slot before the next line is read, so that two
            # job requests in one packet see each other (the second gets BUSY).
            await asyncio.sleep(0)
        else:
            await self._answer(conn, request)

    async def _answer(self, conn: _Conn, request: Request) -> None:
        try:
            reply = await self.handler(request, conn.peer)
        except PlcError as exc:
            reply = exc.reply()
        except asyncio.CancelledError:
            raise
        except Exception as exc:  # noqa: BLE001 - nothing a request does may take the server down
            log.exception("plc handler failed", command=request.command)
            reply = Reply.err("INTERNAL", f"{request.command}: {type(exc).__name__}: {exc}")
        self._write(conn, reply)

    def _write(self, conn: _Conn, reply: Reply) -> None:
        if conn.writer.is_closing():
            log.info("plc reply not delivered (connection closed)", peer=str(conn.peer), reply=reply.line())
            return
        try:
            conn.writer.write(reply.encode())
        except (ConnectionError, OSError):
            pass

    async def _refuse(self, writer: asyncio.StreamWriter, reply: Reply) -> None:
        try:
            writer.write(reply.encode())
            await asyncio.wait_for(writer.drain(), 1.0)
        except (ConnectionError, OSError, asyncio.TimeoutError):
            pass
        finally:
            writer.close()


__all__ = [
    "COMMANDS",
    "JOB_COMMANDS",
    "ERROR_CODES",
    "PlcError",
    "LineDecoder",
    "LineReceived",
    "LineTooLong",
    "Request",
    "Reply",
    "parse_request",
    "parse_number",
    "parse_reply",
    "format_value",
    "Peer",
    "PlcServer",
    "AllowList",
]
