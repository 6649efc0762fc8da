"""High-Speed Ethernet Server (HSES) wire codec — sans-I/O: bytes in, typed values out.

Layouts are written down with their sources in ``protocols/hses.md``; the golden vectors in
``protocols/vectors/hses.yaml`` pin them. Nothing here opens a socket: the asyncio client
(``hses_client.py``, through :class:`ClientExchange`) and the fake controller
(``swpd/sim/hses_server.py``, through :class:`RequestDecoder`) sit on top; both take a
datagram with ``receive_data`` and act on the events, the dialect of swpd.codec.

Every frame is a 32-byte header (little-endian) and up to 479 data bytes:

====  ======================================================================
0-3   "YERC"
4-5   header size, 0x20
6-7   data size
8     reserved, 3
9     division: 1 robot control, 2 file control
10    ACK: 0 request, 1 reply
11    request id (the reply echoes it)
12-15 block number: 0 in a request, 0x80000000 in a single (last) reply
16-23 "99999999"
24-31 request: command u16, instance u16, attribute u8, service u8, padding u16
      reply:   service + 0x80 u8, status u8, added-status size u8 (words), padding u8,
               added status u16, padding u16
====  ======================================================================

A datagram longer than 32 + data size is accepted: the data part is the header's data size,
the bytes after it are ignored (counted in ``trailing`` and logged at most once per 10 s),
as the independent parsers read it. A datagram shorter than that is refused.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

from ..codec import Event
from ..geometry import Pose
from ..log import RateLimited, get_logger
from .base import Alarm, ControllerError, ControllerRefused, RobotStatus

#: A peer that pads every datagram would otherwise write one log line per frame.
_trailing_log = RateLimited(get_logger("swpd.robot.hses"), "hses datagram longer than its data size; "
                            "trailing bytes ignored", 10.0)

MAGIC = b"YERC"
HEADER_SIZE = 0x20
MAX_DATA = 0x1DF  # 479 bytes: a frame is at most 511 bytes
RESERVED_1 = 3
RESERVED_2 = b"99999999"
DIVISION_ROBOT = 1
DIVISION_FILE = 2
ACK_REQUEST = 0
ACK_REPLY = 1
BLOCK_LAST = 0x80000000

# Commands (robot division)
CMD_ALARM = 0x70
CMD_ALARM_HISTORY = 0x71
CMD_STATUS = 0x72
CMD_POSITION = 0x75
CMD_B_VAR = 0x7A
CMD_I_VAR = 0x7B
CMD_D_VAR = 0x7C
CMD_R_VAR = 0x7D
CMD_P_VAR = 0x7F
CMD_RESET = 0x82
CMD_HOLD_SERVO = 0x83
CMD_SYSTEM_INFO = 0x89
CMD_MOVE_CARTESIAN = 0x8A
CMD_MOVE_PULSE = 0x8B

# Services
GET_ALL = 0x01
SET_ALL = 0x02
GET_SINGLE = 0x0E
SET_SINGLE = 0x10

# 0x82 instances
RESET_ALARM = 1
CANCEL_ERROR = 2
# 0x83 instances and values
HOLD = 1
SERVO = 2
HLOCK = 3
ON = 1
OFF = 2
# 0x8A / 0x8B instances
LINK_ABSOLUTE = 1
STRAIGHT_ABSOLUTE = 2
STRAIGHT_INCREMENT = 3
# speed classes
SPEED_LINK_PERCENT = 0   # 0.01 %
SPEED_V = 1              # 0.1 mm/s
SPEED_VR = 2             # 0.1 deg/s
# coordinate / data types
FRAME_PULSE = 0
FRAME_BASE = 16
FRAME_ROBOT = 17
FRAME_USER = 18
FRAME_TOOL = 19
# 0x75 instances
POSITION_PULSE_R1 = 1
POSITION_CARTESIAN_R1 = 101

# Status bytes (reply byte 25)
STATUS_OK = 0x00
STATUS_NOT_EXECUTABLE = 0x01
STATUS_UNDEFINED_COMMAND = 0x08
STATUS_BAD_ELEMENT = 0x09
STATUS_SEE_ADDED = 0x1F
STATUS_NO_INSTANCE = 0x28

STATUS_NAMES = {
    0x00: "normal reply",
    0x01: "request not executable now (controller state or missing data)",
    0x08: "command not defined",
    0x09: "invalid data element number",
    0x1F: "refused (see added status)",
    0x28: "instance does not exist for this command",
}

# Added-status words (HW1483358 3.4.2 / 160766-1CD 3.4.2), phrased for an operator.
ADDED_STATUS_NAMES = {
    0x1010: "command error",
    0x1011: "wrong number of command operands",
    0x1012: "command operand out of range",
    0x1013: "command operand length error",
    0x2010: "manipulator is moving",
    0x2020: "held by the programming pendant",
    0x2030: "held by the playback panel",
    0x2040: "external hold",
    0x2050: "command hold",
    0x2060: "alarm or error active",
    0x2070: "servo is off",
    0x2080: "wrong mode (play mode needed)",
    0x2100: "command remote is not set",
    0x2110: "data cannot be accessed",
    0x3010: "servo power must be on",
    0x3450: "servo power cannot be turned on",
    0x3370: "wrong control group",
    0xA000: "undefined command",
    0xA001: "instance error",
    0xA002: "attribute error",
    0xA100: "reply data too large (hardware limit)",
    0xA101: "reply data too large (software limit)",
    0xB001: "position variable not defined",
    0xB002: "data use prohibited",
    0xB003: "requested data size wrong",
    0xB004: "data out of range",
    0xB005: "data undefined",
    0xB008: "control group setting error",
    0xB009: "speed setting error",
    0xB00A: "operating speed not set",
    0xB00B: "coordinate system setting error",
    0xB00C: "type setting error",
    0xB00D: "tool number setting error",
    0xB00E: "user frame number setting error",
    0xE49D: "format error: data size 0",
    0xE49E: "format error: frame too large",
    0xE49F: "format error: frame size 0",
    0xE4A1: "format error: block number",
    0xE4A2: "format error: ACK",
    0xE4A3: "format error: processing division",
    0xE4A5: "format error: header size",
    0xE4A6: "format error: identifier",
    0xE4A7: "format error: data size differs from the frame",
}

UM_PER_MM = 1000
UNITS_PER_DEG = 10000


class HsesFormatError(ControllerError, ValueError):
    """A datagram that is not a well-formed HSES frame; ``added_status`` names the fault."""

    def __init__(self, message: str, added_status: int = 0xE4A6):
        super().__init__(message)
        self.added_status = added_status


class HsesRefused(ControllerRefused):
    """The controller answered with a non-zero status; the message names status and added status."""

    def __init__(self, command: int, status: int, added_status: int = 0):
        self.command = command
        self.name = ADDED_STATUS_NAMES.get(added_status) if added_status else None
        if self.name is None:
            self.name = STATUS_NAMES.get(status, "unknown status")
        text = f"HSES 0x{command:02X} refused: {self.name} (status 0x{status:02X}"
        text += f", added status 0x{added_status:04X})" if added_status else ")"
        super().__init__(text, status=status, added_status=added_status)


# ---------------------------------------------------------------------------------------
# Frames


@dataclass(frozen=True)
class Request:
    command: int
    instance: int = 0
    attribute: int = 0
    service: int = GET_ALL
    data: bytes = b""
    request_id: int = 0
    division: int = DIVISION_ROBOT
    trailing: int = 0  # bytes after the data part, ignored


@dataclass(slots=True)
class Reply:  # not frozen: built once per datagram on the hot path, where frozen costs ~2x
    service: int                   # the request's service (the wire carries it + 0x80)
    status: int = STATUS_OK
    added_status: int = 0
    added_status_size: int | None = None  # None: 1 when added_status or status != 0, else 0
    data: bytes = b""
    request_id: int = 0
    division: int = DIVISION_ROBOT
    block: int = BLOCK_LAST
    trailing: int = 0  # bytes after the data part, ignored

    @property
    def ok(self) -> bool:
        return self.status == STATUS_OK


_HEAD = struct.Struct("<4sHHBBBBI8s")  # bytes 0-23
_REQ_SUB = struct.Struct("<HHBBH")     # bytes 24-31 of a request
_REP_SUB = struct.Struct("<BBBBHH")    # bytes 24-31 of a reply


_REQUEST_FRAME = struct.Struct("<4sHHBBBBI8sHHBBH")  # bytes 0-31 of a request


def encode_request(req: Request, request_id: int | None = None) -> bytes:
    """The request frame; ``request_id`` overrides ``req.request_id`` (the transport's id)."""
    if len(req.data) > MAX_DATA:
        raise ValueError(f"HSES data part is {len(req.data)} bytes, at most {MAX_DATA}")
    rid = req.request_id if request_id is None else request_id
    return _REQUEST_FRAME.pack(
        MAGIC, HEADER_SIZE, len(req.data), RESERVED_1, req.division, ACK_REQUEST, rid & 0xFF, 0,
        RESERVED_2, req.command, req.instance, req.attribute, req.service, 0) + req.data


def _check_head(frame: bytes, ack: int) -> tuple[int, int, int, int]:
    """Validate bytes 0-23; returns (data_size, division, request_id, block)."""
    if len(frame) < HEADER_SIZE:
        raise HsesFormatError(f"frame of {len(frame)} bytes is shorter than the 32-byte header",
                              0xE49F if not frame else 0xE4A5)
    magic, hsize, dsize, _res1, division, ack_byte, rid, block, _res2 = _HEAD.unpack_from(frame)
    if magic != MAGIC:
        raise HsesFormatError(f"identifier {magic!r} is not 'YERC'", 0xE4A6)
    if hsize != HEADER_SIZE:
        raise HsesFormatError(f"header size {hsize} is not 32", 0xE4A5)
    if dsize > MAX_DATA:
        raise HsesFormatError(f"data size {dsize} exceeds {MAX_DATA}", 0xE49E)
    if len(frame) < HEADER_SIZE + dsize:
        raise HsesFormatError(
            f"data size {dsize} but only {len(frame) - HEADER_SIZE} bytes follow the header", 0xE4A7)
    if division not in (DIVISION_ROBOT, DIVISION_FILE):
        raise HsesFormatError(f"processing division {division} is not 1 or 2", 0xE4A3)
    if ack_byte != ack:
        raise HsesFormatError(f"ACK byte {ack_byte} where {ack} was expected", 0xE4A2)
    return dsize, division, rid, block


def decode_request(frame: bytes) -> Request:
    """Parse a request frame; HsesFormatError (with the added status to answer) if malformed."""
    dsize, division, rid, block = _check_head(frame, ACK_REQUEST)
    if block != 0:
        raise HsesFormatError(f"request block number {block} is not 0", 0xE4A1)
    command, instance, attribute, service, _pad = _REQ_SUB.unpack_from(frame, 24)
    trailing = _trailing(frame, dsize, f"request 0x{command:02X}")
    return Request(command, instance, attribute, service, bytes(frame[HEADER_SIZE:HEADER_SIZE + dsize]),
                   rid, division, trailing)


def _trailing(frame: bytes, data_size: int, what: str) -> int:
    extra = len(frame) - HEADER_SIZE - data_size
    if extra:
        _trailing_log.note(extra_bytes=extra, data_size=data_size, frame=what)
    return extra


def encode_reply(rep: Reply) -> bytes:
    if len(rep.data) > MAX_DATA:
        raise ValueError(f"HSES data part is {len(rep.data)} bytes, at most {MAX_DATA}")
    size = rep.added_status_size
    if size is None:
        size = 1 if (rep.added_status or rep.status != STATUS_OK) else 0
    head = _HEAD.pack(MAGIC, HEADER_SIZE, len(rep.data), RESERVED_1, rep.division, ACK_REPLY,
                      rep.request_id & 0xFF, rep.block, RESERVED_2)
    sub = _REP_SUB.pack((rep.service + 0x80) & 0xFF, rep.status, size, 0, rep.added_status, 0)
    return head + sub + rep.data


_REPLY_FRAME = struct.Struct("<4sHHBBBBI8sBBBBHH")  # bytes 0-31 of a reply


def decode_reply(frame: bytes) -> Reply:
    if len(frame) < HEADER_SIZE:
        _check_head(frame, ACK_REPLY)  # raises with the precise reason
    (magic, hsize, dsize, _r1, division, ack, rid, block, _r2,
     service, status, size, _p1, added, _p2) = _REPLY_FRAME.unpack_from(frame)
    if (magic != MAGIC or hsize != HEADER_SIZE or ack != ACK_REPLY
            or len(frame) < HEADER_SIZE + dsize or dsize > MAX_DATA
            or division not in (DIVISION_ROBOT, DIVISION_FILE)):
        _check_head(frame, ACK_REPLY)  # the slow path names the fault
    if service < 0x80:
        raise HsesFormatError(f"reply service byte 0x{service:02X} lacks the 0x80 flag", 0xE4A2)
    end = HEADER_SIZE + dsize
    trailing = _trailing(frame, dsize, f"reply to service 0x{service - 0x80:02X}") if len(frame) > end else 0
    return Reply(service - 0x80, status, added if size else 0, size,
                 frame[HEADER_SIZE:end], rid, division, block, trailing)


def peek_request_id(frame: bytes) -> int | None:
    return frame[11] if len(frame) >= 12 else None


# ---------------------------------------------------------------------------------------
# Unit conversions (position µm and 0.0001 deg; V speed 0.1 mm/s)


def mm_to_um(v: float) -> int:
    return int(round(v * UM_PER_MM))


def deg_to_units(v: float) -> int:
    return int(round(v * UNITS_PER_DEG))


def pose_to_units(p: Pose) -> tuple[int, int, int, int, int, int]:
    return (mm_to_um(p.x), mm_to_um(p.y), mm_to_um(p.z),
            deg_to_units(p.rx), deg_to_units(p.ry), deg_to_units(p.rz))


def units_to_pose(v) -> Pose:
    return Pose(v[0] / UM_PER_MM, v[1] / UM_PER_MM, v[2] / UM_PER_MM,
                v[3] / UNITS_PER_DEG, v[4] / UNITS_PER_DEG, v[5] / UNITS_PER_DEG)


def speed_to_units(speed_mm_s: float) -> int:
    """V speed in 0.1 mm/s; ValueError for a speed that cannot be sent."""
    if not (isinstance(speed_mm_s, (int, float)) and math.isfinite(speed_mm_s)) or speed_mm_s <= 0:
        raise ValueError(f"speed must be a positive number of mm/s, got {speed_mm_s!r}")
    units = int(round(speed_mm_s * 10))
    if units < 1:
        raise ValueError(f"speed {speed_mm_s} mm/s is below the 0.1 mm/s resolution")
    return units


# ---------------------------------------------------------------------------------------
# Data parts


def _i32(v: int) -> int:
    """Wrap into int32 range check (the codec refuses what cannot be represented)."""
    if not -(2**31) <= v < 2**31:
        raise ValueError(f"value {v} does not fit a 32-bit field")
    return v


@dataclass(frozen=True)
class StatusData:
    """0x72 data: two u32 words."""

    word1: int
    word2: int

    def encode(self) -> bytes:
        return struct.pack("<II", self.word1, self.word2)

    @classmethod
    def decode(cls, data: bytes) -> "StatusData":
        if len(data) < 8:
            raise HsesFormatError(f"status data is {len(data)} bytes, expected 8", 0xB003)
        return cls(*struct.unpack_from("<II", data))

    @classmethod
    def from_status(cls, s: RobotStatus) -> "StatusData":
        return cls(*s.to_words())

    def to_status(self) -> RobotStatus:
        return status_from_words(self.word1, self.word2)


_STATUS_CACHE: dict[tuple[int, int], RobotStatus] = {}


def status_from_words(word1: int, word2: int) -> RobotStatus:
    """RobotStatus for two 0x72 words; cached (RobotStatus is immutable, few combinations occur)."""
    key = (word1, word2)
    s = _STATUS_CACHE.get(key)
    if s is None:
        if len(_STATUS_CACHE) > 4096:
            _STATUS_CACHE.clear()
        s = _STATUS_CACHE[key] = RobotStatus.from_words(word1, word2)
    return s


def decode_status(data: bytes) -> RobotStatus:
    if len(data) < 8:
        raise HsesFormatError(f"status data is {len(data)} bytes, expected 8", 0xB003)
    return status_from_words(*_STATUS_WORDS.unpack_from(data))


_STATUS_WORDS = struct.Struct("<II")


_ALARM = struct.Struct("<III16s32s")  # 60 bytes


@dataclass(frozen=True)
class AlarmData:
    """0x70 / 0x71 data (attribute 0, all): code, data, type, time char[16], name char[32]."""

    code: int = 0
    data: int = 0
    kind: int = 0
    time: str = ""
    name: str = ""

    def encode(self) -> bytes:
        return _ALARM.pack(self.code, self.data, self.kind,
                           self.time.encode("latin-1", "replace")[:16],
                           self.name.encode("latin-1", "replace")[:32])

    @classmethod
    def decode(cls, data: bytes) -> "AlarmData":
        if len(data) < _ALARM.size:
            raise HsesFormatError(f"alarm data is {len(data)} bytes, expected 60", 0xB003)
        code, d, kind, t, name = _ALARM.unpack_from(data)

        def text(b: bytes) -> str:
            return b.split(b"\0", 1)[0].decode("latin-1").strip()

        return cls(code, d, kind, text(t), text(name))

    @classmethod
    def from_alarm(cls, a: Alarm) -> "AlarmData":
        return cls(a.code, a.data, a.kind, a.time, a.text)

    def to_alarm(self) -> Alarm:
        return Alarm(code=self.code, text=self.name, data=self.data, kind=self.kind, time=self.time)

    @property
    def empty(self) -> bool:
        return self.code == 0


_POSITION = struct.Struct("<13i")  # 52 bytes


@dataclass(frozen=True)
class PositionData:
    """0x75 reply / 0x7F P variable: data type, form, tool, user frame, extended form, 8 axes."""

    data_type: int = FRAME_BASE
    form: int = 0
    tool: int = 0
    user_frame: int = 0
    extended_form: int = 0
    axes: tuple[int, ...] = (0,) * 8

    def encode(self) -> bytes:
        axes = tuple(self.axes) + (0,) * (8 - len(self.axes))
        return _POSITION.pack(self.data_type, self.form, self.tool, self.user_frame,
                              self.extended_form, *(_i32(a) for a in axes[:8]))

    @classmethod
    def decode(cls, data: bytes) -> "PositionData":
        if len(data) < _POSITION.size:
            raise HsesFormatError(f"position data is {len(data)} bytes, expected 52", 0xB003)
        v = _POSITION.unpack_from(data)
        return cls(v[0], v[1], v[2], v[3], v[4], tuple(v[5:13]))

    @property
    def cartesian(self) -> bool:
        return self.data_type in (FRAME_BASE, FRAME_ROBOT, FRAME_USER, FRAME_TOOL)

    @classmethod
    def from_pose(cls, p: Pose, data_type: int = FRAME_BASE, tool: int = 0, form: int = 0):
        return cls(data_type, form, tool, 0, 0, pose_to_units(p) + (0, 0))

    def to_pose(self) -> Pose:
        if not self.cartesian:
            raise ValueError(f"position data type {self.data_type} is not Cartesian")
        return units_to_pose(self.axes)


_CART_MOVE = struct.Struct("<26i")  # 104 bytes


@dataclass(frozen=True)
class CartesianMove:
    """0x8A data (26 i32): groups, speed class and speed, frame, X..Rz, 7th/8th, form, tool..."""

    x: int = 0          # µm
    y: int = 0
    z: int = 0
    rx: int = 0         # 0.0001 deg
    ry: int = 0
    rz: int = 0
    speed_class: int = SPEED_V
    speed: int = 0      # 0.01 % / 0.1 mm/s / 0.1 deg/s by class
    coordinate: int = FRAME_BASE
    robot_group: int = 1
    station_group: int = 0
    axis7: int = 0
    reserve: int = 0
    form: int = 0
    extended_form: int = 0
    tool: int = 0
    user_frame: int = 0
    base_axes: tuple[int, int, int] = (0, 0, 0)
    station_axes: tuple[int, ...] = (0,) * 6

    def encode(self) -> bytes:
        return _CART_MOVE.pack(*(_i32(v) for v in (
            self.robot_group, self.station_group, self.speed_class, self.speed, self.coordinate,
            self.x, self.y, self.z, self.rx, self.ry, self.rz, self.axis7, self.reserve,
            self.form, self.extended_form, self.tool, self.user_frame,
            *self.base_axes, *self.station_axes)))

    @classmethod
    def decode(cls, data: bytes) -> "CartesianMove":
        if len(data) != _CART_MOVE.size:
            raise HsesFormatError(f"0x8A data is {len(data)} bytes, expected 104", 0xB003)
        v = _CART_MOVE.unpack(data)
        return cls(x=v[5], y=v[6], z=v[7], rx=v[8], ry=v[9], rz=v[10], speed_class=v[2],
                   speed=v[3], coordinate=v[4], robot_group=v[0], station_group=v[1],
                   axis7=v[11], reserve=v[12], form=v[13], extended_form=v[14], tool=v[15],
                   user_frame=v[16], base_axes=tuple(v[17:20]), station_axes=tuple(v[20:26]))

    @classmethod
    def from_pose(cls, p: Pose, speed_mm_s: float, coordinate: int = FRAME_BASE, **kw):
        x, y, z, rx, ry, rz = pose_to_units(p)
        return cls(x, y, z, rx, ry, rz, speed_class=SPEED_V, speed=speed_to_units(speed_mm_s),
                   coordinate=coordinate, **kw)

    def pose(self) -> Pose:
        return units_to_pose((self.x, self.y, self.z, self.rx, self.ry, self.rz))


_PULSE_MOVE = struct.Struct("<22i")  # 88 bytes


@dataclass(frozen=True)
class PulseMove:
    """0x8B data (22 i32): groups, speed class and speed, 8 robot axes, tool, 3 base, 6 station."""

    axes: tuple[int, ...] = (0,) * 8
    speed_class: int = SPEED_LINK_PERCENT
    speed: int = 0
    robot_group: int = 1
    station_group: int = 0
    tool: int = 0
    base_axes: tuple[int, int, int] = (0, 0, 0)
    station_axes: tuple[int, ...] = (0,) * 6

    def encode(self) -> bytes:
        axes = tuple(self.axes) + (0,) * (8 - len(self.axes))
        return _PULSE_MOVE.pack(*(_i32(v) for v in (
            self.robot_group, self.station_group, self.speed_class, self.speed, *axes[:8],
            self.tool, *self.base_axes, *self.station_axes)))

    @classmethod
    def decode(cls, data: bytes) -> "PulseMove":
        if len(data) != _PULSE_MOVE.size:
            raise HsesFormatError(f"0x8B data is {len(data)} bytes, expected 88", 0xB003)
        v = _PULSE_MOVE.unpack(data)
        return cls(tuple(v[4:12]), v[2], v[3], v[0], v[1], v[12], tuple(v[13:16]), tuple(v[16:22]))


_SYSINFO = struct.Struct("<24s16s8s")  # 48 bytes


@dataclass(frozen=True)
class SystemInfo:
    """0x89 data: software version char[24], model char[16], parameter version char[8]."""

    software_version: str = ""
    model: str = ""
    parameter_version: str = ""

    def encode(self) -> bytes:
        return _SYSINFO.pack(*(s.encode("latin-1", "replace") for s in (
            self.software_version, self.model, self.parameter_version)))

    @classmethod
    def decode(cls, data: bytes) -> "SystemInfo":
        if len(data) < _SYSINFO.size:
            raise HsesFormatError(f"system information is {len(data)} bytes, expected 48", 0xB003)
        return cls(*(b.split(b"\0", 1)[0].decode("latin-1").strip()
                     for b in _SYSINFO.unpack_from(data)))


# Variable commands: type letter -> (command, struct format, data size on the wire)
VARIABLES = {
    "B": (CMD_B_VAR, "<B", 1),
    "I": (CMD_I_VAR, "<h", 2),
    "D": (CMD_D_VAR, "<i", 4),
    "R": (CMD_R_VAR, "<f", 4),
}
VARIABLE_BY_COMMAND = {cmd: kind for kind, (cmd, _, _) in VARIABLES.items()}


def encode_variable(kind: str, value) -> bytes:
    _, fmt, _ = VARIABLES[kind]
    return struct.pack(fmt, value)


def decode_variable(kind: str, data: bytes):
    _, fmt, size = VARIABLES[kind]
    if len(data) < size:
        raise HsesFormatError(f"{kind} variable data is {len(data)} bytes, expected {size}", 0xB003)
    return struct.unpack_from(fmt, data)[0]


# ---------------------------------------------------------------------------------------
# Request builders (request id filled in by the transport)


_STATUS_REQUEST = Request(CMD_STATUS, 1, 0, GET_ALL)


def status_request() -> Request:
    return _STATUS_REQUEST


def alarm_request(slot: int = 1) -> Request:
    """Active alarm ``slot`` (1 = the latest ... 4)."""
    return Request(CMD_ALARM, slot, 0, GET_ALL)


def alarm_history_request(number: int = 1) -> Request:
    """Alarm history entry (1-100 major, 1001-1100 minor, 2001- user system, 3001- user, 4001- off-line)."""
    return Request(CMD_ALARM_HISTORY, number, 0, GET_ALL)


def position_request(instance: int = POSITION_CARTESIAN_R1) -> Request:
    return Request(CMD_POSITION, instance, 0, GET_ALL)


def reset_request(cancel_error: bool = False) -> Request:
    return Request(CMD_RESET, CANCEL_ERROR if cancel_error else RESET_ALARM, 1, SET_SINGLE,
                   struct.pack("<I", 1))


def switch_request(what: int, on: bool) -> Request:
    """0x83: ``what`` is HOLD, SERVO or HLOCK."""
    return Request(CMD_HOLD_SERVO, what, 1, SET_SINGLE, struct.pack("<I", ON if on else OFF))


def variable_read_request(kind: str, index: int) -> Request:
    if kind == "P":
        return Request(CMD_P_VAR, index, 0, GET_ALL)
    return Request(VARIABLES[kind][0], index, 1, GET_SINGLE)


def variable_write_request(kind: str, index: int, value) -> Request:
    if kind == "P":
        pd = value if isinstance(value, PositionData) else PositionData.from_pose(value)
        return Request(CMD_P_VAR, index, 0, SET_ALL, pd.encode())
    return Request(VARIABLES[kind][0], index, 1, SET_SINGLE, encode_variable(kind, value))


def move_cartesian_request(instance: int, move: CartesianMove) -> Request:
    return Request(CMD_MOVE_CARTESIAN, instance, 1, SET_ALL, move.encode())


def move_pulse_request(instance: int, move: PulseMove) -> Request:
    return Request(CMD_MOVE_PULSE, instance, 1, SET_ALL, move.encode())


def system_info_request(instance: int = 11) -> Request:
    """11-18 robot R1-R8 type, 21-44 station type, 101-108 application."""
    return Request(CMD_SYSTEM_INFO, instance, 0, GET_ALL)


def check_reply(req: Request, rep: Reply) -> Reply:
    """Raise HsesRefused for an error reply; return the reply otherwise."""
    if rep.status != STATUS_OK:
        raise HsesRefused(req.command, rep.status, rep.added_status)
    return rep


# ---------------------------------------------------------------------------------------
# Datagrams in, events out (swpd.codec's dialect): the client's and the server's side


@dataclass(frozen=True)
class ReplyReceived(Event):
    """The reply to the request in flight."""

    reply: Reply


@dataclass(frozen=True)
class DatagramDropped(Event):
    """A datagram that answers nothing in flight (another id or service: late, a second
    copy, a reply to a request given up on) or that is malformed."""

    reason: str


_NOT_IN_FLIGHT = DatagramDropped("not the reply to the request in flight")


@dataclass(frozen=True)
class RequestReceived(Event):
    """A well-formed request (the server's side)."""

    request: Request


@dataclass(frozen=True)
class BadRequest(Event):
    """A request whose layout is wrong; the server answers it with ``added_status``."""

    service: int
    request_id: int
    added_status: int
    reason: str


@dataclass(frozen=True)
class NotARequest(Event):
    """A datagram that is no HSES request at all (too short, not 'YERC', a reply, a service
    byte with no reply service): a controller does not answer it."""

    reason: str


class RequestDecoder:
    """The server's side: one datagram in, one event out (no state between datagrams)."""

    def receive_data(self, frame: bytes) -> list[Event]:
        if len(frame) < HEADER_SIZE or frame[:4] != MAGIC or frame[10] != ACK_REQUEST:
            return [NotARequest("not an HSES request header")]
        if frame[29] >= 0x80:
            return [NotARequest(f"service 0x{frame[29]:02X} has no reply service byte")]
        try:
            req = decode_request(frame)
        except HsesFormatError as exc:
            return [BadRequest(frame[29], frame[11], exc.added_status, str(exc))]
        return [RequestReceived(req)]


@dataclass
class ClientExchange:
    """Request-id bookkeeping for one request in flight (the client's side).

    ``start(req)`` assigns the next id (1..255; 0 is left to clients that never count) and
    returns the frame; ``receive_data(frame)`` gives :class:`ReplyReceived` for the reply that
    answers the request in flight and :class:`DatagramDropped` for anything else (malformed,
    another id, a second copy of an answered reply, a reply to a request given up on). Late
    and duplicate replies are thereby dropped. ``accept(frame)`` is the same as the Reply or
    None (the fast path's form).
    """

    next_id: int = 1
    pending: Request | None = None
    pending_id: int = -1
    dropped: int = 0

    def start(self, req: Request) -> bytes:
        rid = self.next_id
        self.next_id = rid % 255 + 1
        self.pending = req
        self.pending_id = rid
        return encode_request(req, rid)

    def receive_data(self, frame: bytes) -> list[Event]:
        got = self._match(frame)
        return [got] if type(got) is DatagramDropped else [ReplyReceived(got)]

    def accept(self, frame: bytes) -> Reply | None:
        """The reply to the request in flight, or None (the fast path: no event built)."""
        got = self._match(frame)
        return None if type(got) is DatagramDropped else got

    def _match(self, frame: bytes) -> Reply | DatagramDropped:
        req = self.pending
        # cheap rejections first: wrong id or service byte (late replies, second copies)
        if (req is None or len(frame) < HEADER_SIZE or frame[11] != self.pending_id
                or frame[24] != req.service + 0x80):
            self.dropped += 1
            return _NOT_IN_FLIGHT
        try:
            rep = decode_reply(frame)
        except HsesFormatError as exc:
            self.dropped += 1
            return DatagramDropped(f"malformed reply: {exc}")
        self.pending = None
        return rep

    def abandon(self) -> None:
        self.pending = None
