"""Host-control command texts: what RSTATS, RPOSC, IMOV, MOVL ... carry and answer.

The same ASCII texts travel over the TCP Ethernet Server (``swpd.robot.eserver``) and over
the serial data-transmission link (``swpd.robot.bsc``); this module is only about the text,
never the framing. Pure functions, no I/O. Layouts and their sources are in
``protocols/eserver.md`` (section "Command data"):

- RSTATS answer ``D1,D2``: the two status bytes, the same bits as HSES 0x72 (NX100 data
  transmission manual, 5.2 "RSTATS", and protocols/README.md).
- RPOSC request ``coordinate,external`` (0 base, 1 robot; 0 without external axes); answer
  ``X,Y,Z,Rx,Ry,Rz,type,tool`` (mm, deg; type and tool integers). The NX100 manual's example
  separates the fields with ", "; every parser here accepts spaces after commas.
- RALARM answer ``error code, error data, alarm-1 code, alarm-1 data, ... alarm-4 data``.
- IMOV / MOVL request, 17 fields: speed class (0 = V, mm/s), speed, coordinate (0 base),
  X Y Z (mm), Rx Ry Rz (deg), type (form), tool, six external-axis values. The field order
  is the one public clients send to real NX100 / DX200 controllers (see protocols/eserver.md).
- Status answers are four digits: ``0000`` done, anything else the controller's error code.
- The arm configuration: RPOSC's ``type`` (the form: which of the joint solutions reaching
  that pose the arm is in) and ``tool`` are kept from the last read and sent in IMOV / MOVL.
  A linear move cannot change the form, and a MOVL naming another form than the arm's asks
  the controller for a different joint solution of the target — never what a straight
  approach onto a seam means.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

from ..geometry import Pose
from .base import (ARM_FRESH_S, Alarm, Controller, ControllerError, ControllerRefused, MoveOutcomeUnknown,
                   RobotPosition, RobotStatus)

#: Commands that carry a data line (HOSTCTRL_REQUEST size > 0).
DATA_COMMANDS = frozenset({"RPOSC", "SVON", "HOLD", "IMOV", "MOVL", "SAVEV", "LOADV"})
#: Commands without data (size 0): the controller answers right after its OK line.
PLAIN_COMMANDS = frozenset({"RSTATS", "RALARM", "RPOSJ", "RESET", "CANCEL"})
COMMANDS = DATA_COMMANDS | PLAIN_COMMANDS

#: Speed classes of IMOV / MOVL (Data-1).
SPEED_V = 0   # TCP speed, mm/s
SPEED_VR = 1  # orientation speed, deg/s

#: Coordinate numbers (IMOV / MOVL Data-3, RPOSC Data-1).
COORD_BASE = 0
COORD_ROBOT = 1

#: SAVEV / LOADV variable type numbers (Data-1).
VAR_TYPES = {0: "B", 1: "I", 2: "D", 3: "R", 4: "P"}
VAR_NUMBERS = {v: k for k, v in VAR_TYPES.items()}

MOVE_FIELDS = 17
OK_CODE = "0000"


class HostCtrlError(ValueError):
    """A command or answer text that does not have the expected layout (one line)."""


def fmt(value: float, decimals: int) -> str:
    """A fixed-point number as the controller prints it (never ``-0.000``)."""
    if not math.isfinite(value):
        raise HostCtrlError(f"not a finite number: {value!r}")
    text = f"{value:.{decimals}f}"
    if text.lstrip("-").strip("0.") == "":
        text = text.lstrip("-")
    return text


def split_fields(text: str) -> list[str]:
    """Comma-separated fields; spaces around each field are allowed and dropped."""
    text = text.strip("\r\n")
    if not text.strip():
        return []
    return [f.strip() for f in text.split(",")]


def _number(field: str, what: str) -> float:
    try:
        value = float(field)
    except ValueError:
        raise HostCtrlError(f"{what}: expected a number, got {field!r}") from None
    if not math.isfinite(value):
        raise HostCtrlError(f"{what}: expected a finite number, got {field!r}")
    return value


def _integer(field: str, what: str) -> int:
    try:
        return int(field)
    except ValueError:
        raise HostCtrlError(f"{what}: expected an integer, got {field!r}") from None


# ------------------------------------------------------------------ status codes
def is_code(text: str) -> bool:
    t = text.strip()
    return len(t) == 4 and t.isdigit()


def code_answer(code: int | str = 0) -> str:
    """A four-digit status answer: ``0000`` or the error code."""
    if isinstance(code, str):
        if not is_code(code):
            raise HostCtrlError(f"error code must be 4 digits, got {code!r}")
        return code
    return f"{int(code):04d}"


def error_code_for(added_status: int) -> str:
    """The 4-digit ES error code for an HSES added-status word.

    The controller's host-control error codes and the HSES added-status words share their
    digits (2070 servo off <-> 0x2070, 2010 moving <-> 0x2010 ...). Words whose hex digits
    are not all decimal (the HSES-only data errors 0xB0xx) have no ES twin; they become 9999.
    """
    digits = f"{added_status & 0xFFFF:04X}"
    return digits if digits.isdigit() else "9999"


def added_status_for(code: str) -> int:
    """Inverse of :func:`error_code_for`: the 4 digits read as the HSES added-status word."""
    return int(code, 16)


def parse_code(text: str, command: str) -> int:
    """A status answer -> 0 (done) or the error code (as the HSES added-status word)."""
    t = text.strip()
    if not is_code(t):
        raise HostCtrlError(f"{command}: expected a 4-digit status, got {t[:40]!r}")
    return 0 if t == OK_CODE else added_status_for(t)


# ------------------------------------------------------------------ requests
def onoff_data(on: bool) -> str:
    return "1" if on else "0"


def parse_onoff(text: str, command: str) -> bool:
    f = split_fields(text)
    if len(f) != 1 or f[0] not in ("0", "1"):
        raise HostCtrlError(f"{command}: expected 1 or 0, got {text.strip()[:40]!r}")
    return f[0] == "1"


def rposc_data(coordinate: int = COORD_BASE, external: bool = False) -> str:
    return f"{coordinate},{1 if external else 0}"


def parse_rposc_request(text: str) -> tuple[int, bool]:
    f = split_fields(text)
    if len(f) != 2:
        raise HostCtrlError(f"RPOSC: expected 'coordinate,external', got {text.strip()[:40]!r}")
    coord = _integer(f[0], "RPOSC coordinate")
    ext = _integer(f[1], "RPOSC external-axis flag")
    if ext not in (0, 1):
        raise HostCtrlError(f"RPOSC: external-axis flag must be 0 or 1, got {ext}")
    return coord, bool(ext)


@dataclass(frozen=True)
class MoveRequest:
    """An IMOV / MOVL data line, decoded."""

    speed_class: int
    speed: float
    coordinate: int
    pose: Pose          # the increment (IMOV) or the target (MOVL)
    form: int = 0
    tool: int = 0


def move_data(pose: Pose, speed_mm_s: float, coordinate: int = COORD_BASE,
              form: int = 0, tool: int = 0) -> str:
    """The 17-field IMOV / MOVL data line (speed class V, mm/s; 0.1 mm/s resolution)."""
    if not (math.isfinite(speed_mm_s) and speed_mm_s > 0):
        raise HostCtrlError(f"speed must be a positive number of mm/s, got {speed_mm_s!r}")
    fields = [str(SPEED_V), fmt(speed_mm_s, 1), str(coordinate)]
    fields += [fmt(v, 3) for v in (pose.x, pose.y, pose.z)]
    fields += [fmt(v, 4) for v in (pose.rx, pose.ry, pose.rz)]
    fields += [str(form), str(tool)] + ["0"] * 6
    return ",".join(fields)


def parse_move(text: str, command: str) -> MoveRequest:
    """Decode an IMOV / MOVL line: at least the 9 leading fields; external axes ignored."""
    f = split_fields(text)
    if len(f) < 9 or len(f) > 20:
        raise HostCtrlError(f"{command}: expected 9 to 20 fields, got {len(f)}")
    speed_class = _integer(f[0], f"{command} speed class")
    if speed_class not in (SPEED_V, SPEED_VR):
        raise HostCtrlError(f"{command}: speed class must be 0 (V) or 1 (VR), got {speed_class}")
    speed = _number(f[1], f"{command} speed")
    coord = _integer(f[2], f"{command} coordinate")
    values = [_number(v, f"{command} field {i + 4}") for i, v in enumerate(f[3:9])]
    form = _integer(f[9], f"{command} type") if len(f) > 9 else 0
    tool = _integer(f[10], f"{command} tool") if len(f) > 10 else 0
    return MoveRequest(speed_class, speed, coord, Pose(*values), form, tool)


def var_request(kind: str, index: int) -> str:
    return f"{VAR_NUMBERS[kind]},{index}"


def var_write(kind: str, index: int, value) -> str:
    if kind == "P":
        p = value
        body = ",".join([fmt(v, 3) for v in (p.x, p.y, p.z)] + [fmt(v, 4) for v in (p.rx, p.ry, p.rz)])
        return f"{VAR_NUMBERS[kind]},{index},{body}"
    if kind == "R":
        return f"{VAR_NUMBERS[kind]},{index},{float(value)!r}"
    return f"{VAR_NUMBERS[kind]},{index},{int(value)}"


def parse_var_request(text: str, command: str) -> tuple[str, int, list[str]]:
    """``type,number[,value...]`` -> (kind letter, index, value fields)."""
    f = split_fields(text)
    if len(f) < 2:
        raise HostCtrlError(f"{command}: expected 'type,number[,value]', got {text.strip()[:40]!r}")
    t = _integer(f[0], f"{command} variable type")
    if t not in VAR_TYPES:
        raise HostCtrlError(f"{command}: variable type {t} not supported (0 B, 1 I, 2 D, 3 R, 4 P)")
    return VAR_TYPES[t], _integer(f[1], f"{command} variable number"), f[2:]


def var_value(kind: str, fields: list[str], command: str = "LOADV"):
    """The value fields of a LOADV line (or a SAVEV answer) -> int, float or Pose."""
    if kind == "P":
        if len(fields) < 6:
            raise HostCtrlError(f"{command}: a P variable needs 6 values, got {len(fields)}")
        return Pose(*(_number(v, f"{command} P value") for v in fields[:6]))
    if len(fields) != 1:
        raise HostCtrlError(f"{command}: expected one value, got {len(fields)}")
    if kind == "R":
        return _number(fields[0], f"{command} R value")
    return _integer(fields[0], f"{command} {kind} value")


def var_answer(kind: str, value) -> str:
    if kind == "P":
        return ",".join([fmt(v, 3) for v in (value.x, value.y, value.z)]
                        + [fmt(v, 4) for v in (value.rx, value.ry, value.rz)])
    if kind == "R":
        return repr(float(value))
    return str(int(value))


# ------------------------------------------------------------------ answers
def rstats_answer(status: RobotStatus) -> str:
    w1, w2 = status.to_words()
    return f"{w1},{w2}"


def parse_rstats(text: str) -> RobotStatus:
    f = split_fields(text)
    if len(f) != 2:
        raise HostCtrlError(f"RSTATS: expected 'data1,data2', got {text.strip()[:40]!r}")
    w = [_integer(v, "RSTATS data") for v in f]
    if not all(0 <= v <= 255 for v in w):
        raise HostCtrlError(f"RSTATS: status bytes out of range: {w}")
    return RobotStatus.from_words(w[0], w[1])


def rposc_answer(pose: Pose, form: int = 0, tool: int = 0) -> str:
    return ",".join([fmt(v, 3) for v in (pose.x, pose.y, pose.z)]
                    + [fmt(v, 4) for v in (pose.rx, pose.ry, pose.rz)] + [str(form), str(tool)])


@dataclass(frozen=True)
class ArmConfig:
    """The arm configuration an RPOSC answer reports: form (``type``) and tool number."""

    form: int = 0
    tool: int = 0


@dataclass(frozen=True)
class PositionReading:
    pose: Pose
    arm: ArmConfig


def parse_rposc_reading(text: str) -> PositionReading:
    """An RPOSC answer: the pose and the arm configuration (form, tool)."""
    f = split_fields(text)
    if len(f) < 8:
        raise HostCtrlError(f"RPOSC: expected at least 8 fields, got {len(f)}")
    values = [_number(v, "RPOSC value") for v in f[:6]]
    form = _integer(f[6], "RPOSC type")
    tool = _integer(f[7], "RPOSC tool")
    if form < 0 or tool < 0:
        raise HostCtrlError(f"RPOSC: type and tool must not be negative, got {form}, {tool}")
    return PositionReading(Pose(*values), ArmConfig(form, tool))


def parse_rposc(text: str) -> Pose:
    return parse_rposc_reading(text).pose


def position_var_write(index: int, position: RobotPosition) -> str:
    """LOADV data for P``index``: the six values, then the figure, tool and user frame numbers.

    The trailing three fields follow RPOSC's order (type, tool); this layout is not checked
    against the manual (see protocols/eserver.md)."""
    return (var_write("P", index, position.pose)
            + f",{int(position.form)},{int(position.tool)},{int(position.user_frame)}")


def ralarm_answer(alarms: list[Alarm], errors: list[Alarm] = ()) -> str:
    err = errors[0] if errors else Alarm(code=0)
    fields = [err.code, err.data]
    for i in range(4):
        a = alarms[i] if i < len(alarms) else Alarm(code=0)
        fields += [a.code, a.data]
    return ",".join(str(int(v)) for v in fields)


def parse_ralarm(text: str) -> list[Alarm]:
    """The active alarms (code != 0), then the error if one is set (kind 1)."""
    f = [_integer(v, "RALARM value") for v in split_fields(text)]
    if len(f) != 10:
        raise HostCtrlError(f"RALARM: expected 10 fields, got {len(f)}")
    alarms = [Alarm(code=f[i], data=f[i + 1]) for i in range(2, 10, 2) if f[i]]
    if f[0]:
        alarms.append(Alarm(code=f[0], data=f[1], kind=1, text="error"))
    return alarms


class HostControlCommands(Controller):
    """The Controller operations as host-control commands, shared by the two links that
    carry them (Ethernet Server over TCP, data transmission over RS-232C). A subclass
    supplies the transport: ``_answer(command, data="", move=False) -> text`` sends one
    command and returns the answer text (``move`` marks commands that must never be
    repeated blindly), ``_data_command(command, parse, data="")`` for commands that answer
    data; ``link_label`` names the link in messages."""

    link_label = "host control"
    #: The arm configuration of the last position read on this link (None: not read yet),
    #: and when it was read (time.monotonic()).
    arm: ArmConfig | None = None
    arm_read_at: float = float("-inf")

    async def _answer(self, command: str, data: str = "", *, move: bool = False) -> str:  # pragma: no cover
        raise NotImplementedError

    async def _data_command(self, command: str, parse, data: str = ""):  # pragma: no cover - abstract
        raise NotImplementedError

    async def _status_command(self, command: str, data: str = "", *, move: bool = False) -> None:
        """A command answered by a status code: 0000 is done, another code is a refusal."""
        text = await self._answer(command, data, move=move)
        try:
            code = parse_code(text, command)
        except HostCtrlError as exc:
            if move:  # the move may have been taken: never let a caller repeat it blindly
                raise MoveOutcomeUnknown(f"{self.link_label} {command}: unreadable answer {text[:40]!r}") from None
            raise ControllerError(f"{self.link_label}: {exc}") from None
        if code:
            raise ControllerRefused(f"{self.link_label} {command} refused: error {error_code_for(code)}",
                                    status=0x1F, added_status=code)

    async def read_status(self) -> RobotStatus:
        return await self._data_command("RSTATS", parse_rstats)

    async def read_position(self) -> Pose:
        reading = await self._data_command("RPOSC", parse_rposc_reading, rposc_data())
        self.arm, self.arm_read_at = reading.arm, time.monotonic()
        return reading.pose

    async def _arm_for_move(self) -> ArmConfig:
        """The configuration to send with a move: the one just read. Older than ARM_FRESH_S (or
        never read on this link, e.g. right after a failover) it is read again: the robot's own
        program may have changed the form meanwhile."""
        if self.arm is None or time.monotonic() - self.arm_read_at > ARM_FRESH_S:
            await self.read_position()
        return self.arm

    async def read_alarms(self) -> list[Alarm]:
        return await self._data_command("RALARM", parse_ralarm)

    async def servo(self, on: bool) -> None:
        await self._status_command("SVON", onoff_data(on))

    async def hold(self, on: bool) -> None:
        await self._status_command("HOLD", onoff_data(on))

    async def reset_alarm(self) -> None:
        await self._status_command("RESET")
        await self._status_command("CANCEL")

    async def move_increment(self, delta: Pose, speed_mm_s: float) -> None:
        arm = await self._arm_for_move()
        await self._status_command("IMOV", move_data(delta, speed_mm_s, form=arm.form, tool=arm.tool), move=True)

    async def move_absolute(self, target: Pose, speed_mm_s: float) -> None:
        arm = await self._arm_for_move()
        await self._status_command("MOVL", move_data(target, speed_mm_s, form=arm.form, tool=arm.tool), move=True)

    async def read_robot_position(self) -> RobotPosition:
        reading = await self._data_command("RPOSC", parse_rposc_reading, rposc_data())
        self.arm, self.arm_read_at = reading.arm, time.monotonic()
        return RobotPosition(reading.pose, form=reading.arm.form, tool=reading.arm.tool)

    async def write_variable(self, kind: str, index: int, value) -> None:
        await self._status_command("LOADV", var_write(kind, index, value))

    async def write_position_variable(self, index: int, position: RobotPosition) -> None:
        await self._status_command("LOADV", position_var_write(index, position))
