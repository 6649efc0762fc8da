"""Ethernet Server function (TCP, ASCII): sans-I/O codec for both ends of the connection.

No sockets here: bytes in, events out (``receive_data``, the dialect of swpd.codec, after
h11). ``ClientProtocol`` is what swpd's ``EserverController`` drives; ``ServerProtocol`` is
what the fake controller drives. The wire
format (protocols/eserver.md, from the NX100 "Ethernet Server Function" manual HW0483202,
the DX200 "Advanced Ethernet Function" manual 165984-1CD 3.1, and protocols/README.md):

    host:       CONNECT Robot_access[ Keep-Alive:n]\\r\\n
    controller: OK: NX Information Server(Ver...)[ Keep-Alive:n]\\r\\n   (or NG: ...\\r\\n, close)
    host:       HOSTCTRL_REQUEST <CMD> <size>\\r\\n      size = bytes of the data line, CR included
    controller: OK: <CMD>\\r\\n                          (or NG: ...\\r\\n, close)
    host:       <data>\\r                                (only when size > 0)
    controller: <answer>\\r   (a 4-digit status answer is sent as "0000\\r\\n")

Keep-Alive n = number of commands before the controller closes (2..32767, -1 unlimited);
without it the session carries one command.

Newer controllers (DX200, YRC1000) print two things differently, and both are read here:
the command's OK line may come without the space (``OK:RSTATS``, as the DX200 manual prints
it), and a refused command is answered ``ERROR:<CMD> is not successful(xxxx).`` (CR LF)
instead of the bare 4-digit code, xxxx being the same interpreter code. Such a line becomes
an :class:`ErrorAnswer` whose ``text`` is that code, so every caller sees a refusal exactly
as from an NX100, never an unreadable answer.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from ..codec import Event
from .hostctrl import COMMANDS, DATA_COMMANDS, is_code

CR = b"\r"
CRLF = b"\r\n"
#: Longest header or answer line accepted; a controller line is far shorter.
MAX_LINE = 1024
#: What the fake controller calls itself; clients look for "OK: NX Information Server".
SERVER_NAME = "NX Information Server(Ver. swpd-sim)"

_CONNECT_RE = re.compile(r"CONNECT Robot_access(?: Keep-Alive:(-?\d+))?")
#: A command's OK line: "OK: RSTATS" (NX100) or "OK:RSTATS" (the DX200 manual's print).
_OK_RE = re.compile(r"OK:\s*([A-Z0-9_]+)\s*")
#: A refusal in the answer's place (DX200 / YRC1000). Readings differ on the details (brackets
#: round the command, a space before the parenthesis, a final full stop): all are accepted.
_ERROR_RE = re.compile(
    r"ERROR:\s*\[?(?P<command>[A-Z0-9_]+)\]?\s+is not successful\s*\((?P<code>[^)]*)\)\s*\.?\s*",
    re.IGNORECASE)
#: The code an ERROR line stands for when its message is not 4 decimal digits (still a refusal).
UNREADABLE_ERROR_CODE = "9999"
_REQUEST_RE = re.compile(r"HOSTCTRL_REQUEST ([A-Z0-9_]+) (\d+)")


class EserverProtocolError(Exception):
    """The peer broke the Ethernet Server framing; ``str()`` is one line."""


# ======================================================================== events
@dataclass(frozen=True)
class Connected(Event):
    banner: str


@dataclass(frozen=True)
class Refused(Event):
    """An ``NG: ...`` line: the controller refused and will close the connection."""

    text: str


@dataclass(frozen=True)
class CommandAccepted(Event):
    command: str


@dataclass(frozen=True)
class Answer(Event):
    command: str
    text: str


@dataclass(frozen=True)
class ErrorAnswer(Answer):
    """``ERROR:<CMD> is not successful(xxxx)``: ``text`` is the 4-digit code, ``line`` the line."""

    line: str = ""


def parse_error_answer(command: str, line: str) -> ErrorAnswer | None:
    """The DX200 / YRC1000 refusal form as an :class:`ErrorAnswer`, or None for any other line."""
    m = _ERROR_RE.fullmatch(line.strip())
    if m is None:
        return None
    code = m.group("code").strip()
    if not (len(code) == 4 and code.isdigit()) or code == "0000":
        code = UNREADABLE_ERROR_CODE
    return ErrorAnswer(command, code, line.strip())


@dataclass(frozen=True)
class ConnectRequest(Event):
    keep_alive: int | None


@dataclass(frozen=True)
class CommandRequest(Event):
    command: str
    size: int


@dataclass(frozen=True)
class CommandData(Event):
    command: str
    text: str


@dataclass(frozen=True)
class Malformed(Event):
    reason: str


# ======================================================================== encoders
def connect_request(keep_alive: int | None = -1) -> bytes:
    if keep_alive is None:
        return b"CONNECT Robot_access\r\n"
    if not (keep_alive == -1 or 1 <= keep_alive <= 32767):
        raise ValueError(f"keep_alive must be -1 or 1..32767, got {keep_alive}")
    return f"CONNECT Robot_access Keep-Alive:{keep_alive}\r\n".encode("ascii")


def command_request(command: str, data: str = "") -> tuple[bytes, bytes]:
    """(header line, data line) of one command; the data line is empty without data."""
    body = (data + "\r").encode("ascii") if data else b""
    head = f"HOSTCTRL_REQUEST {command} {len(body)}\r\n".encode("ascii")
    return head, body


def banner(keep_alive: int | None) -> bytes:
    tail = "" if keep_alive is None else f" Keep-Alive:{keep_alive}"
    return f"OK: {SERVER_NAME}{tail}\r\n".encode("ascii")


def ok_line(command: str, space: bool = True) -> bytes:
    """The OK line to a command header; ``space=False`` gives the DX200 manual's ``OK:CMD``."""
    return f"OK:{' ' if space else ''}{command}\r\n".encode("ascii")


def error_answer_bytes(command: str, code: str) -> bytes:
    """A DX200 / YRC1000 refusal: ``ERROR:<CMD> is not successful(xxxx).`` ending in CR LF."""
    return f"ERROR:{command} is not successful({code}).\r\n".encode("ascii")


def ng_line(text: str) -> bytes:
    return f"NG: {text}\r\n".encode("ascii", "replace")


def answer_bytes(text: str) -> bytes:
    """An answer line: data answers end in CR; 4-digit status answers in CR LF."""
    return (text + ("\r\n" if is_code(text) else "\r")).encode("ascii")


# ======================================================================== client
class ClientProtocol:
    """The host's side: feed it what the socket read, it says what arrived.

    Usage: ``send = p.connect(keep_alive)``; ``p.receive_data(data)`` -> events; after
    ``Connected``: ``head, body = p.command(cmd, data)``, write ``head``; on
    ``CommandAccepted`` write ``body`` (when not empty); then ``Answer`` arrives.
    Bytes that follow a line in the same read are kept (an answer that arrives together
    with the OK line is not lost).
    """

    def __init__(self) -> None:
        self.state = "new"
        self.command_name: str | None = None
        self._buf = bytearray()

    def connect(self, keep_alive: int | None = -1) -> bytes:
        if self.state != "new":
            raise EserverProtocolError(f"connect in state {self.state}")
        self.state = "await_banner"
        return connect_request(keep_alive)

    def command(self, command: str, data: str = "") -> tuple[bytes, bytes]:
        if self.state != "ready":
            raise EserverProtocolError(f"command {command} in state {self.state}")
        if command not in COMMANDS:
            raise EserverProtocolError(f"unknown command {command!r}")
        if (command in DATA_COMMANDS) != bool(data):
            raise EserverProtocolError(f"{command}: data {'required' if not data else 'not allowed'}")
        self.command_name = command
        self.state = "await_ok"
        return command_request(command, data)

    def _take_line(self, terminator: bytes) -> str | None:
        i = self._buf.find(terminator)
        if i < 0:
            if len(self._buf) > MAX_LINE:
                raise EserverProtocolError(f"line longer than {MAX_LINE} bytes from the controller")
            return None
        raw = bytes(self._buf[:i])
        del self._buf[: i + len(terminator)]
        try:
            return raw.decode("ascii")
        except UnicodeDecodeError:
            raise EserverProtocolError(f"non-ASCII line from the controller: {raw[:40]!r}") from None

    def receive_data(self, data: bytes) -> list[Event]:
        """Events for the bytes just read; raises EserverProtocolError on a framing error."""
        self._buf += data
        events: list[Event] = []
        while True:
            if self.state in ("await_banner", "await_ok"):
                line = self._take_line(CRLF)
                if line is None:
                    return events
                line = line.lstrip("\n")
                if line.startswith("NG"):
                    self.state = "closed"
                    events.append(Refused(line[3:].strip() if line.startswith("NG:") else line))
                    return events
                if self.state == "await_banner":
                    if not line.startswith("OK:"):
                        raise EserverProtocolError(f"unexpected reply to CONNECT: {line[:60]!r}")
                    self.state = "ready"
                    events.append(Connected(line[3:].strip()))
                    continue
                ok = _OK_RE.fullmatch(line)
                if ok is None or ok.group(1) != self.command_name:
                    raise EserverProtocolError(
                        f"expected 'OK: {self.command_name}', got {line[:60]!r}")
                self.state = "await_answer"
                events.append(CommandAccepted(self.command_name))
                continue
            if self.state == "await_answer":
                while self._buf[:1] == b"\n":
                    del self._buf[:1]
                line = self._take_line(CR)
                if line is None:
                    return events
                if line.startswith("NG"):
                    self.state = "closed"
                    events.append(Refused(line[3:].strip()))
                    return events
                self.state = "ready"
                events.append(parse_error_answer(self.command_name, line) or Answer(self.command_name, line))
                continue
            # ready / closed / new: stray bytes (e.g. the LF of "0000\r\n") are dropped
            while self._buf[:1] == b"\n":
                del self._buf[:1]
            if self._buf and self.state == "ready":
                raise EserverProtocolError(f"unexpected bytes from the controller: {bytes(self._buf[:40])!r}")
            return events

    receive = receive_data   # the name it had before the codecs shared one dialect (swpd.codec)


# ======================================================================== server
class ServerProtocol:
    """The controller's side: request lines in, ``ConnectRequest`` / ``CommandRequest`` /
    ``CommandData`` / ``Malformed`` events out. The server answers with :func:`banner`,
    :func:`ok_line`, :func:`answer_bytes`, :func:`ng_line` and closes after an NG."""

    def __init__(self) -> None:
        self.state = "await_connect"
        self.keep_alive: int | None = None
        self._buf = bytearray()
        self._pending: tuple[str, int] | None = None

    def _line(self) -> str | None | Malformed:
        i = self._buf.find(CRLF)
        if i < 0:
            if len(self._buf) > MAX_LINE:
                return Malformed(f"request line longer than {MAX_LINE} bytes")
            return None
        raw = bytes(self._buf[:i])
        del self._buf[: i + 2]
        try:
            return raw.decode("ascii").strip(" \n")
        except UnicodeDecodeError:
            return Malformed("non-ASCII request line")

    def receive_data(self, data: bytes) -> list[Event]:
        """Events for the request bytes just read (a Malformed one closes the session)."""
        self._buf += data
        events: list[Event] = []
        while self.state != "closed":
            if self.state == "await_data":
                cmd, size = self._pending
                if len(self._buf) < size:
                    return events
                raw = bytes(self._buf[:size])
                del self._buf[:size]
                if not raw.endswith(CR):
                    self.state = "closed"
                    events.append(Malformed(f"{cmd}: data line does not end in CR within {size} bytes"))
                    return events
                try:
                    text = raw[:-1].decode("ascii")
                except UnicodeDecodeError:
                    self.state = "closed"
                    events.append(Malformed(f"{cmd}: non-ASCII data"))
                    return events
                self.state = "await_command"
                events.append(CommandData(cmd, text))
                continue
            line = self._line()
            if line is None:
                return events
            if isinstance(line, Malformed):
                self.state = "closed"
                events.append(line)
                return events
            if self.state == "await_connect":
                m = _CONNECT_RE.fullmatch(line)
                if not m:
                    self.state = "closed"
                    events.append(Malformed(f"expected CONNECT Robot_access, got {line[:40]!r}"))
                    return events
                ka = int(m.group(1)) if m.group(1) is not None else None
                if ka is not None and not (ka == -1 or 1 <= ka <= 32767):
                    self.state = "closed"
                    events.append(Malformed(f"Keep-Alive must be -1 or 1..32767, got {ka}"))
                    return events
                self.keep_alive = ka
                self.state = "await_command"
                events.append(ConnectRequest(ka))
                continue
            m = _REQUEST_RE.fullmatch(line)
            if not m:
                self.state = "closed"
                events.append(Malformed(f"expected HOSTCTRL_REQUEST <CMD> <size>, got {line[:40]!r}"))
                return events
            cmd, size = m.group(1), int(m.group(2))
            if cmd not in COMMANDS:
                self.state = "closed"
                events.append(Malformed(f"command {cmd} not supported"))
                return events
            if (cmd in DATA_COMMANDS) != (size > 0) or size > MAX_LINE:
                self.state = "closed"
                events.append(Malformed(f"{cmd}: bad data size {size}"))
                return events
            events.append(CommandRequest(cmd, size))
            if size:
                self._pending = (cmd, size)
                self.state = "await_data"
        return events

    receive = receive_data   # the name it had before the codecs shared one dialect (swpd.codec)

    def close(self) -> None:
        self.state = "closed"
